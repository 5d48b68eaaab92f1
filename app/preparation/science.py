"""The science check of each robot of a study (issue #31): does belief beat the baselines with
this robot's planner and simulated-human parameters, and do the simulated people differ?

`check_robot` simulates the robot's belief, static and random conditions as the power analysis
does (`app.preparation.population.build_pool`, on the study's own demonstrations, estimation
mode and table; random on the first `CheckSettings.random_seeds` seeds of the study's pool)
and judges them (`app.core.simulated_human.science.judge`). The verdict is kept in the cache
folder per robot and a fingerprint of everything it depends on, so it is computed once.

The server runs it in the background (`ScienceCheck.start`): cached verdicts are logged at
start-up, missing ones are computed in one spawned process (the participant pages never wait
for it, nor share its interpreter lock; it ends with the server) and logged when done; the
dashboard's overview shows `ScienceCheck.status`. `python -m analysis.new_robot` runs it
after the scaffold.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing
import os
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Literal

from app.core.game.params import GameParams
from app.core.planning.cache import sequence_key
from app.core.robots.model import Robot, load_robot
from app.core.simulated_human.estimate import DEFAULT_BURN_IN
from app.core.simulated_human.params import human_params_for
from app.core.simulated_human.science import ScienceVerdict, judge
from app.preparation.population import SIMULATED_CONDITIONS, build_pool, study_planner
from app.preparation.processes import leave_with_parent
from app.study.study_file import StudyConfig

logger = logging.getLogger(__name__)

SCIENCE_FOLDER = "science"
CHECK_VERSION = 1
"""Part of every fingerprint: a change to what the check computes re-runs it."""


@dataclass(frozen=True)
class CheckSettings:
    """How big the check's simulation is (small: it must take under a minute on 2 cores).

    Attributes:
        people: simulated people per condition (random: spread evenly over its seeds).
        games: games each person plays on the study's table.
        random_seeds: the first seeds of the study's random pool that random's people watch.
        seed: the estimates' and games' seed.
        burn_in: Gibbs sweeps before an estimate is taken.
    """

    people: int = 20
    games: int = 50
    random_seeds: int = 4
    seed: int = 0
    burn_in: int = DEFAULT_BURN_IN


def checkable(config: StudyConfig) -> bool:
    """A main study's robots can be checked (a pre-study shows designed trajectories only)."""
    return config.kind == "main"


def fingerprint(
    config: StudyConfig, robot: Robot, settings: CheckSettings = CheckSettings()
) -> str:
    """A digest of everything the robot's verdict depends on: its sequences' keys (robot file,
    URDF, planner parameters, T, baselines, planner version), its simulated-human parameters,
    its place in the study (estimation mode, table), the game and the check's settings."""
    params = study_planner(config, [robot]).params(robot.id)
    T = config.design.demonstrations
    seeds = range(min(settings.random_seeds, config.design.random_pool_size))
    keys = [sequence_key(robot, c, T, 0, params, config.planning) for c in ("belief", "static")]
    keys += [sequence_key(robot, "random", T, s, params, config.planning) for s in seeds]
    identity = {
        "version": CHECK_VERSION,
        "sequences": keys,
        "human": human_params_for(robot).model_dump(mode="json"),
        "study_robot": config.robot(robot.id).model_dump(mode="json"),
        "game": GameParams().model_dump(mode="json"),
        "settings": asdict(settings),
    }
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def verdict_path(cache_dir: Path, robot_id: str, digest: str) -> Path:
    """Where the verdict of `robot_id` with fingerprint `digest` is kept."""
    return cache_dir / SCIENCE_FOLDER / f"{robot_id}-{digest[:16]}.json"


def read_verdict(path: Path) -> ScienceVerdict | None:
    """The verdict kept at `path`, or None when there is none (or it cannot be read)."""
    try:
        return ScienceVerdict.from_json(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write(path: Path, verdict: ScienceVerdict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        json.dump(verdict.to_json(), fh, indent=1)
    os.replace(tmp, path)


def run_check(
    config: StudyConfig,
    robot_id: str,
    *,
    config_dir: Path,
    cache_dir: Path,
    settings: CheckSettings = CheckSettings(),
    jobs: int = 1,
) -> ScienceVerdict:
    """Simulate and judge one robot (its sequences planned through the cache, on `jobs`
    processes), without looking for a kept verdict.

    Raises:
        ConfigError: the robot or its table is invalid, or no random sequence can be planned.
    """
    start = time.perf_counter()
    pool = build_pool(
        config,
        people=settings.people,
        games=settings.games,
        seed=settings.seed,
        cache_dir=cache_dir,
        burn_in=settings.burn_in,
        jobs=jobs,
        config_dir=config_dir,
        conditions=SIMULATED_CONDITIONS,
        robot_ids=[robot_id],
        random_seeds=settings.random_seeds,
    )
    samples = [pool.cells[(robot_id, c)].sample() for c in SIMULATED_CONDITIONS]
    T = config.design.demonstrations
    return judge(robot_id, T, samples, seconds=time.perf_counter() - start)


def check_robot(
    config: StudyConfig,
    robot_id: str,
    *,
    config_dir: Path,
    cache_dir: Path,
    settings: CheckSettings = CheckSettings(),
    jobs: int = 1,
) -> tuple[ScienceVerdict, bool]:
    """The robot's verdict, and whether it was read from the cache (else computed and kept)."""
    robot = load_robot(robot_id, config_dir)
    path = verdict_path(cache_dir, robot_id, fingerprint(config, robot, settings))
    kept = read_verdict(path)
    if kept is not None:
        return kept, True
    verdict = run_check(
        config, robot_id, config_dir=config_dir, cache_dir=cache_dir, settings=settings, jobs=jobs
    )
    _write(path, verdict)
    return verdict, False


def _check_process(
    out: Connection,
    config: StudyConfig,
    robot_ids: list[str],
    config_dir: Path,
    cache_dir: Path,
    settings: CheckSettings,
    parent: int,
) -> None:
    """The background check: each robot's verdict (kept in the cache), or why it failed, sent
    to the server process as it is done."""
    leave_with_parent(parent)
    for rid in robot_ids:
        try:
            verdict, _ = check_robot(
                config, rid, config_dir=config_dir, cache_dir=cache_dir, settings=settings
            )
        except Exception as exc:  # reported for this robot; the others are still checked
            out.send((rid, None, f"{type(exc).__name__}: {exc}"))
        else:
            out.send((rid, verdict.to_json(), None))
    out.close()


State = Literal["checking", "done", "error"]


@dataclass(frozen=True)
class RobotScience:
    """One robot's check as the dashboard shows it: still checking, its verdict, or why it
    failed."""

    robot_id: str
    state: State
    verdict: ScienceVerdict | None = None
    error: str | None = None


@dataclass
class ScienceCheck:
    """The science check of a running study's robots: where each verdict is kept, and the
    background work computing those that are not."""

    config: StudyConfig
    config_dir: Path
    cache_dir: Path
    paths: dict[str, Path]
    settings: CheckSettings = CheckSettings()
    errors: dict[str, str] = field(default_factory=dict)
    done: bool = False
    thread: threading.Thread | None = None

    @classmethod
    def for_study(
        cls,
        config: StudyConfig,
        robots: dict[str, Robot],
        *,
        config_dir: Path,
        cache_dir: Path,
        settings: CheckSettings = CheckSettings(),
    ) -> ScienceCheck:
        paths = {
            rid: verdict_path(cache_dir, rid, fingerprint(config, robot, settings))
            for rid, robot in robots.items()
        }
        return cls(config, config_dir, cache_dir, paths, settings)

    def start(self) -> None:
        """Log the kept verdicts; compute the others in the background, logging each."""
        missing = []
        for rid, path in self.paths.items():
            verdict = read_verdict(path)
            if verdict is None:
                missing.append(rid)
            else:
                log_verdict(verdict)
        if not missing:
            self.done = True
            return
        self.thread = threading.Thread(
            target=self._run, args=(missing,), name="science-check", daemon=True
        )
        self.thread.start()

    def _run(self, robot_ids: list[str]) -> None:
        claims = {rid: c for rid in robot_ids if (c := self._claim(rid)) is not None}
        # Robots another server process on this cache claimed are read once it keeps them.
        if not claims:
            self.done = True
            return
        # Spawned (the server process already runs threads) and daemonic: a stopping server
        # ends it instead of waiting for it. One BLAS thread, as the planner's processes.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        context = multiprocessing.get_context("spawn")
        receive, send = context.Pipe(duplex=False)
        args = (send, self.config, list(claims), self.config_dir, self.cache_dir, self.settings)
        process = context.Process(
            target=_check_process, args=(*args, os.getpid()), name="science-check", daemon=True
        )
        try:
            process.start()
            send.close()
            while True:
                try:
                    rid, verdict, error = receive.recv()
                except EOFError:
                    break
                claims.pop(rid).unlink(missing_ok=True)
                if error is not None:
                    self.errors[rid] = error
                    logger.warning("robot %s: the science check failed: %s", rid, error)
                else:
                    log_verdict(ScienceVerdict.from_json(verdict))
            process.join()
        except Exception as exc:  # shown on the dashboard; the study serves on
            logger.warning("the science check stopped: %s", exc)
        finally:
            for rid, claim in claims.items():  # the process ended before it sent them
                self.errors.setdefault(rid, f"the check's process ended ({process.exitcode})")
                claim.unlink(missing_ok=True)
            self.done = True

    def _claim(self, robot_id: str) -> Path | None:
        """This process's claim on checking `robot_id` (a file holding its pid), unless a live
        process holds it."""
        path = self.paths[robot_id].with_suffix(".pid")
        path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                try:
                    os.kill(int(path.read_text() or "0"), 0)
                    return None
                except (ProcessLookupError, ValueError):
                    path.unlink(missing_ok=True)  # its process is gone: take it over
                    continue
                except (PermissionError, OSError):
                    return None
            with os.fdopen(fd, "w") as fh:
                fh.write(str(os.getpid()))
            return path
        return None

    def status(self) -> tuple[RobotScience, ...]:
        """Each robot's check, in study order (a verdict another process kept is read too)."""
        out = []
        for rid, path in self.paths.items():
            verdict = read_verdict(path)
            if verdict is not None:
                out.append(RobotScience(rid, "done", verdict))
            elif rid in self.errors:
                out.append(RobotScience(rid, "error", error=self.errors[rid]))
            else:
                out.append(RobotScience(rid, "checking"))
        return tuple(out)


def log_verdict(verdict: ScienceVerdict) -> None:
    """One warning per problem of the verdict, or one line saying it passed."""
    warnings = verdict.warnings()
    for line in warnings:
        logger.warning("%s", line)
    if not warnings:
        b = verdict.condition("belief")
        logger.info(
            "robot %s: the science check passed (IoU at T = %d: belief %.3f, %s)",
            verdict.robot_id,
            verdict.T,
            b.iou_mean,
            ", ".join(f"{c.condition} {c.iou_mean:.3f}" for c in verdict.conditions[1:]),
        )
