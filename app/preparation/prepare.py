"""Everything a participant's request needs, computed before the server accepts anyone, and
the random pool behind it.

For each robot of the study: the true workspace and query points, the collaboration layout
checked against the truth, the robot's model (its meshes, written once), and every
demonstration sequence a participant can be assigned, each demonstration recorded into a small
file on disk. The belief and static sequences (belief's also for the adaptive condition, whose
first demonstration and fallbacks are belief's), a pre-study's designed trajectories and the
first random sequence of each robot are prepared before `prepare_study` returns; the rest of
the random pool is planned in the background by worker processes, and a participant is only
ever assigned a sequence that is ready (`PreparedStudy.ready_seeds`). A random seed the planner
cannot plan (a `PlanningError`) is left out of the pool and reported (`PreparedStudy.status`),
as the power analysis's pool leaves it out; any other sequence that cannot be planned stops
the preparation. Planning goes through the planner's on-disk caches and recordings are named
by a hash of their content, so a restart with an unchanged study only reads files. Nothing here
runs inside a request.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Mapping
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import cast

import numpy as np
import numpy.typing as npt
import yourdfpy
from tqdm import tqdm

from app.core.errors import ConfigError, PlanningError
from app.core.game.state import Layout
from app.core.planning.adaptive import candidate_of
from app.core.planning.cache import SequenceCache
from app.core.planning.demonstration import Condition, Demonstration
from app.core.planning.designed import DesignedCache, DesignedTrajectory, designed_key
from app.core.planning.provenance import (
    resolve_planner_params,
    resolve_study_path,
)
from app.core.planning.sequence import candidate_pairs
from app.core.recordings import (
    Recorder,
    RobotViewerConfig,
    read_motion,
    recording_duration,
    screen_up,
    viewer_style,
)
from app.core.recordings.render import FullConfiguration, load_model_urdf
from app.core.recordings.visibility import TableView, check_view
from app.core.robots.model import Robot, load_robot
from app.core.robots.outline import arm_outline
from app.core.robots.truth import query_points, reachability
from app.study.prepared import (
    Background,
    GameObject,
    Inputs,
    Key,
    PlaneView,
    PreparedDemonstration,
    PreparedRobot,
    PreparedStudy,
    SequenceStore,
    Skipped,
)
from app.study.study_file import StudyConfig, StudyRobotConfig

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)


def still_name(model: str) -> str:
    """File name (as served) of the still of the robot whose model file is `model`."""
    return _digest(model, "still") + ".json"


def plane_view(recordings_dir: Path, still: str) -> PlaneView:
    """The `PlaneView` of the still `still` (stored as that name plus `.gz`)."""
    body = read_motion((recordings_dir / f"{still}.gz").read_bytes())
    H = body["plane"]["homography"]
    return PlaneView(
        still=still,
        homography=tuple((float(r[0]), float(r[1]), float(r[2])) for r in H),
        aspect=float(body["camera"]["aspect"]),
    )


def collaboration_objects(
    robot: Robot, truth: BoolArray, cfg: StudyRobotConfig, field: str
) -> tuple[GameObject, ...]:
    """The configured objects on their cells, checked: on the grid, distinct, half reachable.

    Empty for a robot without a collaboration layout (a pre-study's).
    """
    if cfg.collaboration is None:
        return ()
    xy = np.array([(o.x, o.y) for o in cfg.collaboration.objects], dtype=np.float64)
    cells, inside = robot.grid.cell_index(xy)
    out: list[GameObject] = []
    for k, (rc, ok) in enumerate(zip(cells, inside, strict=True)):
        if not ok:
            raise ConfigError(
                f"{field}.objects.{k}: ({xy[k, 0]}, {xy[k, 1]}) is off {robot.id}'s grid "
                f"(x {robot.grid.extent[0]:.3f}..{robot.grid.extent[1]:.3f}, "
                f"y {robot.grid.extent[2]:.3f}..{robot.grid.extent[3]:.3f})"
            )
        r, c = int(rc[0]), int(rc[1])
        centre = robot.grid.centres()[r, c]
        out.append(
            GameObject(
                id=f"o{k + 1}",
                x=float(centre[0]),
                y=float(centre[1]),
                cell=(r, c),
                reachable=bool(truth[r, c]),
            )
        )
    if len({o.cell for o in out}) != len(out):
        raise ConfigError(f"{field}.objects: two objects fall on the same grid cell")
    n_reach = sum(o.reachable for o in out)
    if 2 * n_reach != len(out):
        which = ", ".join(f"{o.id}={'reachable' if o.reachable else 'not'}" for o in out)
        raise ConfigError(
            f"{field}.objects: exactly half of the objects must be reachable by {robot.id}, "
            f"but {n_reach} of {len(out)} are ({which})"
        )
    return tuple(out)


def checked_view(
    robot: Robot, loaded: tuple[yourdfpy.URDF, FullConfiguration] | None = None
) -> TableView:
    """`robot`'s table as the participant sees it, refused when its camera or table hides the
    hand, the table or a query point (`app.core.recordings.visibility.check_view` says what is
    held and how it is refused); `loaded`: the robot's URDF with its meshes, when already
    loaded (`load_model_urdf`).

    Raises:
        ConfigError: naming the viewer file, the robot and what is hidden.
    """
    view = TableView.of(robot, loaded=loaded)
    check_view(view)
    return view


def _digest(*parts: object) -> str:
    blob = json.dumps(parts, sort_keys=True, default=float).encode()
    return hashlib.sha256(blob).hexdigest()[:32]


def model_name(robot: Robot, renderer_version: str) -> str:
    """File name of `robot`'s model: a hash of the robot, its URDF and the renderer."""
    return (
        _digest(
            robot.config.model_dump(mode="json", exclude={"source_path"}),
            hashlib.sha256(robot.urdf_path.read_bytes()).hexdigest(),
            renderer_version,
        )
        + ".glb"
    )


def recording_name(robot: Robot, demo: Demonstration, renderer_version: str) -> str:
    """File name (as served) of `demo`'s recording; stored as that name plus `.gz`.

    An adaptive demonstration is planned again from the database to check it, so its name
    leaves out the one field that is not the plan's (the optimiser's wall time)."""
    data = demo.to_dict()
    if demo.condition == "adaptive":
        del data["solve_seconds"]
    return _digest(robot.id, data, renderer_version) + ".json"


@dataclass(frozen=True)
class Job:
    """One sequence to prepare: belief (with static, prepared beside it; with the study's
    `planning.static_pairs = "shared"` planned from belief's pairs), one random seed, or a
    pre-study's designed trajectories."""

    robot_id: str
    kind: str
    seed: int = 0


Result = dict[Key, tuple["PreparedDemonstration", ...]]


@cache
def _robot(robot_id: str, config_dir: Path) -> Robot:
    return load_robot(robot_id, config_dir)


def worker_robot(inputs: Inputs, robot_id: str) -> Robot:
    """A robot as a worker process holds it: loaded once per process."""
    return _robot(robot_id, inputs.config_dir)


def warm_worker(inputs: Inputs, robot_ids: tuple[str, ...]) -> None:
    """Load the robots, their parameters, candidate pairs (belief's, seed 0) and recorders, so
    an adaptive planner process's first job pays none of it."""
    for rid in robot_ids:
        candidate_pairs(worker_robot(inputs, rid), inputs.params.params(rid), 0)
        _style(rid, inputs.config_dir)
        _recorder(rid, inputs.config_dir)


@cache
def _style(robot_id: str, config_dir: Path) -> RobotViewerConfig:
    return viewer_style(_robot(robot_id, config_dir))


@cache
def _recorder(robot_id: str, config_dir: Path) -> Recorder:
    return Recorder(_robot(robot_id, config_dir))


def _write(path: Path, data: bytes) -> None:
    # write then rename: a reader (or a second server on the same cache) never sees half a file
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def record(
    inputs: Inputs,
    robot: Robot,
    demo: Demonstration,
    k: int,
    design_id: str | None = None,
    candidate: int | None = None,
) -> PreparedDemonstration:
    """Record `demo` (unless already on disk) and describe it as shown."""
    name = recording_name(robot, demo, inputs.renderer_version)
    path = inputs.recordings_dir / f"{name}.gz"
    if not path.is_file():
        rec = _recorder(robot.id, inputs.config_dir)
        _write(path, rec.render(demo, model=model_name(robot, inputs.renderer_version)))
    return PreparedDemonstration(
        index=k,
        recording=name,
        duration_s=recording_duration(demo, _style(robot.id, inputs.config_dir)),
        target=(float(demo.target[0]), float(demo.target[1])),
        hand_path=tuple((round(float(x), 5), round(float(y), 5)) for x, y in demo.ee_path),
        design_id=design_id,
        candidate=candidate,
    )


def _designed_path(inputs: Inputs, robot: Robot, spec: DesignedTrajectory) -> Path:
    key = designed_key(robot, inputs.params.params(robot.id), spec)
    return DesignedCache(inputs.cache_dir).root / robot.id / f"{spec.id}-{key[:20]}.json"


def _planned(inputs: Inputs, job: Job) -> bool:
    """Whether the job's plans are already in the planner's caches."""
    robot = _robot(job.robot_id, inputs.config_dir)
    seqs = SequenceCache(inputs.cache_dir)
    params = inputs.params.params(job.robot_id)
    how = inputs.baselines
    if job.kind == "belief":
        return seqs.contains(robot, "belief", inputs.T, 0, params) and seqs.contains(
            robot, "static", inputs.T, 0, params, how
        )
    if job.kind == "random":
        return seqs.contains(robot, "random", inputs.T, job.seed, params, how)
    if job.kind == "static":
        return seqs.contains(robot, "static", inputs.T, 0, params, how)
    return all(_designed_path(inputs, robot, s).is_file() for s in inputs.designed[job.robot_id])


def run_job(inputs: Inputs, job: Job) -> Result:
    """Plan (through the caches) and record one job's sequences. Runs in a worker process,
    or in the server's own when everything is cached."""
    robot = _robot(job.robot_id, inputs.config_dir)
    out: Result = {}
    if job.kind == "designed":
        designed = DesignedCache(inputs.cache_dir)
        field = inputs.fields[job.robot_id]
        out[("designed", 0)] = tuple(
            record(
                inputs,
                robot,
                designed.get(
                    robot,
                    spec,
                    index=k,
                    params=inputs.params.params(robot.id),
                    field=f"{field}.designed.{k}",
                ),
                k,
                design_id=spec.id,
            )
            for k, spec in enumerate(inputs.designed[job.robot_id])
        )
        return out
    seqs = SequenceCache(inputs.cache_dir)
    params = inputs.params.params(job.robot_id)
    conditions: tuple[Condition, ...] = (
        ("belief", "static") if job.kind == "belief" else (cast(Condition, job.kind),)
    )
    for cond in conditions:
        seed = job.seed if cond == "random" else 0
        seq = seqs.get(robot, cond, inputs.T, seed, params, inputs.baselines)
        if len(seq.demos) != inputs.T:
            raise ConfigError(
                f"the planner gave {len(seq.demos)} demonstrations for {robot.id} "
                f"{cond} seed {seed}, the study needs design.demonstrations = {inputs.T}"
            )
        candidates: list[int | None] = [None] * len(seq.demos)
        if cond == "belief" and inputs.adaptive:
            candidates = [candidate_of(robot, params, 0, d) for d in seq.demos]
        out[(cond, seed)] = tuple(
            record(inputs, robot, demo, k, candidate=c)
            for k, (demo, c) in enumerate(zip(seq.demos, candidates, strict=True))
        )
    return out


def _jobs(config: StudyConfig, robots: list[Robot]) -> tuple[list[Job], list[Job]]:
    """(before opening, in the background). The longest plans first, so two workers finish the
    first batch together: robots with more joints first, belief (the slowest) before random."""
    first: list[Job] = []
    rest: list[Job] = []
    by_size = sorted(robots, key=lambda r: -r.n_joints)
    if config.kind != "main":
        return [Job(r.id, "designed") for r in by_size if config.robot(r.id).designed], []
    conds = config.design.conditions
    for r in by_size:
        if "belief" in conds or "adaptive" in conds:
            first.append(Job(r.id, "belief"))
        elif "static" in conds:
            first.append(Job(r.id, "static"))
    if "random" in conds:
        first += [Job(r.id, "random", 0) for r in by_size]
        rest = [
            Job(r.id, "random", s)
            for s in range(1, config.design.random_pool_size)
            for r in by_size
        ]
    return first, rest


def _pool(workers: int) -> ProcessPoolExecutor:
    # One BLAS thread per worker (inherited from the environment): planning runs many tiny
    # dense steps, which OpenBLAS's threads slow down on a small shared machine. Spawned, not
    # forked, since the server process may already run threads.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _store(robots: Mapping[str, PreparedRobot], job: Job, result: Result) -> None:
    store = robots[job.robot_id].sequences
    assert isinstance(store, SequenceStore)
    for key, seq in result.items():
        store.add(key, seq)


def _outcome(fut: Future[Result], job: Job, skipped: list[Skipped]) -> Result:
    """The job's sequences; none for a random seed the planner cannot plan, which is left out
    of the pool (appended to `skipped`, logged): a participant is assigned another seed.

    Raises:
        PlanningError: a belief, static or designed job cannot be planned (the study cannot
            run without it).
    """
    try:
        return fut.result()
    except PlanningError as exc:
        if job.kind != "random":
            raise
        reason = f"{type(exc).__name__}: {exc}"
        logger.warning(
            "random seed %d of %s cannot be planned and is left out of the pool: %s",
            job.seed,
            job.robot_id,
            reason,
        )
        skipped.append(Skipped(robot_id=job.robot_id, seed=job.seed, reason=reason))
        return {}


def _claim(inputs: Inputs, job: Job) -> Path | None:
    """Take the job for this process (a file holding our pid), unless another live process
    (a second server process on the same cache) has it; the claim file, or None."""
    folder = inputs.cache_dir / "claims"
    folder.mkdir(parents=True, exist_ok=True)
    ident = _digest(
        job.robot_id,
        job.kind,
        job.seed,
        inputs.T,
        inputs.renderer_version,
        inputs.baselines.model_dump(),
    )
    path = folder / f"{job.robot_id}-{job.kind}-{job.seed}-{ident[:12]}.pid"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            if _alive(path):
                return None
            path.unlink(missing_ok=True)  # its process is gone: take it over
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(str(os.getpid()))
        return path
    return None


def _alive(claim: Path) -> bool:
    try:
        pid = int(claim.read_text() or "0")
    except (OSError, ValueError):
        return True  # being written right now
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _background(
    pool: Executor,
    inputs: Inputs,
    jobs: list[Job],
    robots: Mapping[str, PreparedRobot],
    state: Background,
    workers: int,
    show_progress: bool,
) -> None:
    """Feed the pool a few jobs at a time (so stopping the server waits for at most those).
    A job another server process has claimed is not planned twice: it is read from the cache
    once that process has stored it (a seed it could not plan is taken over once its claim is
    gone, and left out here too). A seed that cannot be planned is left out
    (`state.skipped`); the pool goes on."""
    start = time.perf_counter()
    pending: dict[Future[Result], tuple[Job, Path]] = {}
    waiting: list[Job] = []
    queue = list(jobs)
    try:
        while queue or pending or waiting:
            while queue and len(pending) < 2 * workers:
                job = queue.pop(0)
                claim = None if _planned(inputs, job) else _claim(inputs, job)
                if claim is not None:
                    pending[pool.submit(run_job, inputs, job)] = (job, claim)
                elif _planned(inputs, job):
                    _store(robots, job, run_job(inputs, job))
                else:
                    waiting.append(job)
            if pending:
                finished, _ = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
                for fut in finished:
                    job, claim = pending.pop(fut)
                    _store(robots, job, _outcome(fut, job, state.skipped))
                    claim.unlink(missing_ok=True)
            elif waiting:
                time.sleep(1.0)
            still: list[Job] = []
            for job in waiting:
                if _planned(inputs, job):
                    _store(robots, job, run_job(inputs, job))
                else:
                    # retried: if the claiming process died, this one takes the job over
                    (queue if not queue else still).append(job)
            waiting = still
    except Exception as exc:  # kept for /healthz: the pool stops, the server keeps serving
        state.error = f"{type(exc).__name__}: {exc}"
        logger.exception("preparing the random pool stopped")
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        for _, claim in pending.values():
            claim.unlink(missing_ok=True)
        state.seconds = time.perf_counter() - start
        state.done = True
    if show_progress and state.error is None:
        n = len(state.skipped)
        left = f", {n} seed{'' if n == 1 else 's'} left out" if n else ""
        sys.stderr.write(
            f"random pool ready ({len(jobs)} sequences in {state.seconds:.0f} s{left})\n"
        )


def _first_random(
    pool: Executor,
    inputs: Inputs,
    robots: Mapping[str, PreparedRobot],
    later: list[Job],
    skipped: list[Skipped],
    pool_size: int,
) -> None:
    """A robot whose first random seed was left out takes its next seeds off `later` and
    plans them now, one by one, until one is ready: the server opens with a random sequence
    of every robot to assign.

    Raises:
        ConfigError: none of the robot's seeds can be planned.
    """
    for rid, robot in robots.items():
        if robot.ready_seeds() or not any(k.robot_id == rid for k in skipped):
            continue
        for job in [j for j in later if j.robot_id == rid and j.kind == "random"]:
            later.remove(job)
            _store(robots, job, _outcome(pool.submit(run_job, inputs, job), job, skipped))
            if robot.ready_seeds():
                break
        else:
            first = next(k for k in skipped if k.robot_id == rid)
            raise ConfigError(
                f"{inputs.fields[rid]}': none of the {pool_size} seeds of {rid}'s random pool "
                f"(design.random_pool_size) can be planned; seed {first.seed}: {first.reason}"
            )


def _check_views(
    robots: list[Robot], cache_dir: Path, renderer_version: str
) -> dict[str, tuple[yourdfpy.URDF, FullConfiguration]]:
    """Refuse (`checked_view`) a robot whose camera or table hides what the participant must
    see, before any worker starts; the meshes loaded for it, kept for its recorder.

    A robot whose check passed once is not checked again: its model's name covers everything
    the check reads (robot, URDF, viewer file, this code), so a restart with unchanged robots
    loads no mesh.
    """
    out = {}
    for robot in robots:
        model = model_name(robot, renderer_version)
        seen = cache_dir / "views" / f"{Path(model).stem}.seen"
        if seen.is_file():
            continue
        out[robot.id] = load_model_urdf(robot)
        checked_view(robot, out[robot.id])
        seen.parent.mkdir(parents=True, exist_ok=True)
        _write(seen, b"")
    return out


def prepare_study(
    config: StudyConfig,
    *,
    config_dir: Path,
    cache_dir: Path,
    renderer_version: str,
    show_progress: bool = True,
    workers: int = 0,
    background: bool = True,
) -> PreparedStudy:
    """Prepare the study: return once every robot has its belief and static sequences (or its
    designed trajectories) and one random sequence; the rest of the random pool follows in
    the background (or before returning, without `background`).

    Args:
        config: the study.
        config_dir: the study_config/ folder the robots are read from.
        cache_dir: the planner's cache; recordings and models go to `cache_dir/recordings`.
        renderer_version: part of each recording's name, so a new renderer re-records.
        show_progress: print a progress bar while the first sequences are prepared.
        workers: worker processes that plan and record; 0: one per CPU core. Processes start
            only when something is not cached yet.
        background: prepare the rest of the random pool after returning.

    A random seed that cannot be planned is left out of the pool (`PreparedStudy.skipped`
    before returning, `Background.skipped` behind it); a robot whose first seed is left out
    has its next one planned before returning.

    Raises:
        ConfigError: a robot the study names does not exist, its camera or table hides what
            the participant must see (`checked_view`), its layout does not fit, or none of a
            robot's random seeds can be planned.
        PlanningError: a belief, static or designed sequence cannot be planned.
    """
    recordings_dir = cache_dir / "recordings"
    recordings_dir.mkdir(parents=True, exist_ok=True)
    loaded: list[Robot] = []
    fields: dict[str, str] = {}
    for i, rcfg in enumerate(config.robots):
        field = f"{config.source_path or 'study config'}: field 'robots.{i}"
        try:
            loaded.append(load_robot(rcfg.id, config_dir))
        except ConfigError as exc:
            raise ConfigError(f"{field}.id': {exc}") from exc
        fields[rcfg.id] = field
    named = config.design.planner_params
    params = resolve_planner_params(
        loaded,
        resolve_study_path(named, config.source_path) if named else None,
        setting=f"{config.source_path or 'study config'}: field 'design.planner_params'",
    )
    inputs = Inputs(
        config_dir=config_dir,
        cache_dir=cache_dir,
        recordings_dir=recordings_dir,
        renderer_version=renderer_version,
        T=config.design.demonstrations,
        designed={r.id: tuple(r.designed) for r in config.robots},
        fields=fields,
        params=params,
        adaptive="adaptive" in config.design.conditions,
        baselines=config.planning,
    )
    meshes = _check_views(loaded, cache_dir, renderer_version)
    first, rest = _jobs(config, loaded)
    if not background:
        first, rest = first + rest, []
    # What is cached is read below: a restart starts no worker for it. What is not goes to
    # the workers first, so they plan while this process works out the rest.
    todo = [j for j in first if not _planned(inputs, j)]
    later = [j for j in rest if not _planned(inputs, j)]
    n = workers or os.cpu_count() or 1
    pool = _pool(n) if todo or later else None
    futures = {pool.submit(run_job, inputs, job): job for job in todo} if pool else {}
    state: Background | None = None
    skipped: list[Skipped] = []
    try:
        robots: dict[str, PreparedRobot] = {}
        for robot, rcfg in zip(loaded, config.robots, strict=True):
            field = fields[robot.id]
            truth = reachability(robot).reachable
            objects = collaboration_objects(robot, truth, rcfg, f"{field}.collaboration'")
            layout = Layout.on_map([o.cell for o in objects], truth) if objects else None
            model = model_name(robot, renderer_version)
            still = still_name(model)
            if not all((recordings_dir / f).is_file() for f in (model, f"{still}.gz")):
                recorder = Recorder(robot, loaded=meshes.pop(robot.id, None))
                _write(recordings_dir / model, recorder.model())
                _write(recordings_dir / f"{still}.gz", recorder.still(model=model))
            robots[robot.id] = PreparedRobot(
                robot=robot,
                config=rcfg,
                truth=truth,
                query_points=query_points(robot),
                objects=objects,
                layout=layout,
                arm=arm_outline(robot),
                view_up=screen_up(viewer_style(robot)),
                sequences=SequenceStore(),
                model=model,
                view=plane_view(recordings_dir, still),
                planner_params=params.of(robot.id),
            )
        for job in first + rest:
            if job not in todo and job not in later:
                _store(robots, job, run_job(inputs, job))
        with tqdm(
            total=len(todo), desc="planning and recording", unit="seq", disable=not show_progress
        ) as bar:
            for fut, job in futures.items():
                _store(robots, job, _outcome(fut, job, skipped))
                bar.update(1)
        if pool is not None:
            _first_random(pool, inputs, robots, later, skipped, config.design.random_pool_size)
    except BaseException:
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    if pool is not None and later:
        state = Background()
        state.thread = threading.Thread(
            target=_background,
            args=(pool, inputs, later, robots, state, n, show_progress),
            name="prepare-random-pool",
            daemon=True,
        )
        state.thread.start()
    elif pool is not None:
        pool.shutdown(wait=True)
    return PreparedStudy(
        config=config,
        robots=robots,
        recordings_dir=recordings_dir,
        background=state,
        inputs=inputs,
        skipped=tuple(skipped),
    )
