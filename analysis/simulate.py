"""Reproduce the paper's simulation study (supplementary S.III-S.IV, Fig. 4(b)).

For each robot, condition (belief, static, random; with `--conditions`, also adaptive) and
number of trajectories T = 1..max-T:
simulated people (the Gibbs model of method §6) watch the first T demonstrations and draw an
estimate; its IoU with the truth and the team's mean reward in the table-clearing game
(method §7) are averaged over the people.

python -m analysis.simulate [--quick] [--robots ...] [--max-T 10] [--users 100] [--games 5000]
                            [--combine nearest|sum] [--human-params FILE]
                            [--planner-params FILE] [--layouts-from STUDY] [--out DIR]
                            [--conditions belief static random adaptive]
                            [--static-pairs own|shared] [--random traversal|uniform]

Protocol (choices, see the module's functions):
- belief and static: one planned sequence per robot (planner seed 0), watched by every
  simulated person; the planner is greedy (static's own pairs are the best under the prior, in
  order), so the first T of the max-T sequence is the T-sequence.
- static and random are planned as `--static-pairs` and `--random` say (default: the study
  file's defaults, `app.core.planning.baselines`; run.json's `settings` records both): static's
  own T best pairs under the prior, or belief's; random's waypoints a traversal of cells not yet
  covered, or uniform draws.
- random: every simulated person u has their own waypoints (planner seed u). They watch the
  first T trajectories of their own max-T sequence: its first T waypoints are T uniform draws
  (uniform) or exactly the T-sequence's (traversal draws each from those before), so this is
  distributed as a T-sequence, and it costs max-T motions per person instead of
  1 + 2 + ... + max-T. A person whose waypoints the planner cannot reach (a PlanningError)
  is redrawn with seed u + 100000 (then + 200000, ...); `run.json` lists every redraw.
- adaptive (issue 16, `app.core.planning.adaptive`): every simulated person u has their own
  sequence. The first demonstration is belief's; after demonstration i the person's estimate
  is sampled (one Gibbs chain, as every estimate here, from its own stream) and its mask is the
  marks the next demonstration is planned from. As for random, the first T of the max-T
  sequence is the T-sequence (each step depends only on what came before), and the estimate
  that is scored at T is a fresh draw given the same demonstrations: the simulated human's
  estimate depends only on the demonstrations seen, so it is distributed as the marked one.
  `run.json`'s `adaptive` (per robot) and `adaptive.png` say, per T, how often a person was
  shown belief's pair and how many different pairs the people were shown;
  `adaptive_maps.png` shows, for person 0, the map each planner planned the next demonstration
  from (belief's b_t, the person's b_hat) with that demonstration.
- A person is one Gibbs chain (burn-in `--burn-in` sweeps); their estimate drives both the IoU
  and their belief in the game (b(a) = 1 where they think the robot reaches, else 0).
- `--games` games per (robot, condition, T), dealt round-robin to the people; the same random
  layouts (half of the objects reachable) are used for every condition and T of a robot.
  With `--layouts-from STUDY` (a study file) every game is played on that study's table for
  the robot (its `collaboration.objects`, on the cells the study puts them), which is what its
  participants play: the reward then predicts theirs, not the mean over random tables, and
  `analysis.report --prediction` checks the tables match (`run.json`'s `layouts`). The reward
  is the game's own (`GameParams.step_reward`), the one the study's game totals.
- Standard errors are across people (a person's games share one estimate).
- The simulated human's parameters are each robot's (`human_params` in its robot file), or
  those of `--human-params FILE` (a file in `study_config/params/simulated_human.toml`'s
  schema, e.g. one `analysis.fit_belief` wrote); `--combine` overrides how trajectories
  combine (method §6: `nearest`, the default of the shipped file, or the literal `sum`).
- The planner's parameters are each robot's (`planner_params`), or those of
  `--planner-params FILE` (e.g. the `remp.toml` analysis.fit_belief wrote, which a main study
  names as `design.planner_params`); `run.json` records the file and its SHA-256 (`planner`).
- Mixing: for every robot, condition and T, each person's chain is rerun from every start of
  `MIXING_STARTS` (the estimate's own `field` start, all-0, all-1, fair coins) with the same
  burn-in, and at T = 4 also with `LONG_BURN_IN_FACTOR` times the burn-in. `run.json` records
  the mean IoU from each start, the spread of a person's IoU across starts, how many people
  end in the same map from every start, how many distinct maps the people draw, and the
  expected share of cells a further sweep would flip. Chains that agree from opposite starts
  and flip nothing are not stuck: the field has (almost) all its mass on one map.

Outputs in --out: `simulation.csv` (one row per robot, condition, T and person),
`summary.json` (a list of {robot, condition, T, iou_mean, iou_se, reward_mean, reward_se}),
`run.json` (settings, parameters, timings and mixing), `iou.png`, `reward.png` and `mixing.png`
(the mean IoU from each start of the mixing check), and with adaptive `adaptive.png` and
`adaptive_maps.png`.
"""

from __future__ import annotations

import os

# One BLAS thread per process, set before numpy loads OpenBLAS: the planner's many tiny
# L-BFGS-B / SLSQP steps ran several times slower when OpenBLAS spread them over the shared
# cores (docs/benchmarks.md).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import csv
import json
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from analysis._cli import add_config_dir_argument, config_dir_of_study, run_cli
from app.core.belief import iou
from app.core.errors import ConfigError, PlanningError
from app.core.game.batch import play_many
from app.core.game.layout import random_layouts
from app.core.game.params import GameParams
from app.core.game.policies import BoltzmannHuman, UniformRobot
from app.core.game.runner import expected_return
from app.core.game.state import Layout
from app.core.planning.adaptive import (
    AdaptiveInputs,
    belief_from_marks,
    candidate_of,
    marks_from_mask,
    plan_adaptive_step,
)
from app.core.planning.baselines import (
    DEFAULT_BASELINES,
    RANDOM_WAYPOINTS,
    STATIC_PAIRS,
    Baselines,
    RandomWaypoints,
    StaticPairs,
)
from app.core.planning.cache import SequenceCache
from app.core.planning.demonstration import CONDITIONS, Condition
from app.core.planning.params import PlannerParams
from app.core.planning.provenance import ResolvedPlannerParams, resolve_planner_params
from app.core.planning.remp import PLANNER_VERSION
from app.core.planning.sequence import belief_model, plan_sequence
from app.core.robots.model import Robot, load_robot
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.core.robots.truth import reachability
from app.core.simulated_human.estimate import DEFAULT_BURN_IN, SimulatedHuman
from app.core.simulated_human.evidence import path_distances, unary_energy
from app.core.simulated_human.field import conditional_probability
from app.core.simulated_human.gibbs import InitKind
from app.core.simulated_human.params import (
    CombineRule,
    HumanParams,
    human_params_for,
    human_params_from,
)
from app.preparation.prepare import checked_view, collaboration_objects
from app.settings import Settings as AppSettings
from app.study.study_file import load_study_config

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
TaskT = TypeVar("TaskT")
ResultT = TypeVar("ResultT")

DEFAULT_ROBOTS = ("robot_a", "robot_b", "pr2")
SIMULATED: tuple[Condition, ...] = (*CONDITIONS, "adaptive")
"""Every condition `--conditions` may name, in the order of their random streams (a run's
numbers for a condition do not depend on which others it simulates)."""
ADAPTIVE_STREAM = 50
"""Key of the random streams of the estimates that drive the adaptive planner."""
QUICK_ROBOTS = ("robot_a", "robot_b")
"""--quick leaves the PR2 out unless asked: its motions take seconds each to optimise."""
QUICK_CANDIDATES = 3
"""--quick lets the belief planner choose among this many (start, target) pairs."""
STUDY_SEED = 0
"""Planner seed of the belief and static sequences."""
RANDOM_RETRY_STRIDE = 100_000
"""A random-condition person whose waypoints cannot be planned gets seed + this, and so on."""
MAX_RETRIES = 5
MIXING_STARTS: tuple[InitKind, ...] = ("field", "zeros", "ones", "random")
"""Starts of the mixing check's chains; `field` is the one the estimates use."""
MIXING_LONG_T = 4
"""T at which the mixing check also runs long chains (the study's T)."""
LONG_BURN_IN_FACTOR = 10


@dataclass(frozen=True)
class Settings:
    """One run's settings (what `run.json` records)."""

    robots: tuple[str, ...]
    max_t: int
    users: int
    games: int
    burn_in: int
    seed: int
    quick: bool
    jobs: int = 1
    cache_dir: Path | None = None
    candidates: int | None = None
    combine: CombineRule | None = None
    human_params: Path | None = None
    planner_params: Path | None = None
    layouts_from: Path | None = None
    conditions: tuple[Condition, ...] = CONDITIONS
    static_pairs: StaticPairs = DEFAULT_BASELINES.static_pairs
    random: RandomWaypoints = DEFAULT_BASELINES.random
    config_dir: Path = DEFAULT_CONFIG_DIR
    """The folder of the robots and their parameter files (`--config-dir`)."""

    def __post_init__(self) -> None:
        for name in ("max_t", "users", "games", "jobs"):
            if getattr(self, name) < 1:
                flag = "max-T" if name == "max_t" else name
                raise ConfigError(f"--{flag} must be at least 1")
        if self.burn_in < 0:
            raise ConfigError("--burn-in must be >= 0")
        if not self.robots:
            raise ConfigError("--robots names no robot")
        if not self.conditions:
            raise ConfigError("--conditions names no condition")
        unknown = [c for c in self.conditions if c not in SIMULATED]
        if unknown:
            raise ConfigError(
                f"--conditions: unknown {', '.join(unknown)}; choose from {' '.join(SIMULATED)}"
            )
        if self.static_pairs not in STATIC_PAIRS:
            raise ConfigError(f"--static-pairs: choose {' or '.join(STATIC_PAIRS)}")
        if self.random not in RANDOM_WAYPOINTS:
            raise ConfigError(f"--random: choose {' or '.join(RANDOM_WAYPOINTS)}")
        if self.candidates is not None and self.candidates < self.max_t:
            raise ConfigError(
                f"--candidates {self.candidates} is fewer than --max-T {self.max_t}: greedy "
                "selection needs a candidate pair per trajectory"
            )


@dataclass(frozen=True)
class Row:
    """One simulated person's outcome (a row of `simulation.csv`)."""

    robot: str
    condition: Condition
    T: int
    user: int
    iou: float
    reward_mean: float
    n_games: int


def _rng(seed: int, *keys: int) -> np.random.Generator:
    # independent, order-free streams per (robot, condition, T, purpose)
    return np.random.default_rng([seed, *keys])


@dataclass(frozen=True)
class PlanTask:
    """One sequence to plan (or read from the cache)."""

    robot_id: str
    condition: Condition
    T: int
    seed: int
    cache_dir: Path | None
    params: PlannerParams
    """The robot's planner parameters in this run (`run_params`)."""
    baselines: Baselines = DEFAULT_BASELINES
    """How static and random are planned in this run."""
    config_dir: Path = DEFAULT_CONFIG_DIR
    """Where the robot's file is."""


@dataclass(frozen=True)
class PlanResult:
    """The hand paths of a planned sequence; `seed` is the one that could be planned.

    `candidates`: for belief, the candidate pair (`candidate_pairs(robot, params, seed)`) of
    each demonstration; empty for the other conditions.
    """

    task: PlanTask
    seed: int
    paths: tuple[FloatArray, ...]
    seconds: float
    candidates: tuple[int, ...] = ()


def run_params(planner: ResolvedPlannerParams, candidates: int | None) -> dict[str, PlannerParams]:
    """Each robot's planner parameters in this run: those resolved from `--planner-params` (or
    each robot's file), with `--candidates` candidate pairs if given."""
    update = {} if candidates is None else {"n_candidates": candidates}
    return {rid: p.params.model_copy(update=update) for rid, p in planner.robots.items()}


def plan_task(task: PlanTask) -> PlanResult:
    """Plan one sequence; a random one whose waypoints cannot be planned is redrawn."""
    t0 = time.perf_counter()
    robot = load_robot(task.robot_id, task.config_dir)
    params = task.params
    seed = task.seed
    for attempt in range(MAX_RETRIES + 1):
        try:
            if task.cache_dir is None:
                seq = plan_sequence(
                    robot,
                    task.condition,
                    task.T,
                    seed=seed,
                    params=params,
                    baselines=task.baselines,
                )
            else:
                seq = SequenceCache(task.cache_dir).get(
                    robot, task.condition, task.T, seed, params, task.baselines
                )
            break
        except PlanningError:
            if task.condition != "random" or attempt == MAX_RETRIES:
                raise
            seed += RANDOM_RETRY_STRIDE
    if len(seq.demos) != task.T:
        raise PlanningError(
            f"{robot.id} {task.condition}: asked for {task.T} trajectories, got {len(seq.demos)}"
        )
    paths = tuple(d.ee_path for d in seq.demos)
    chosen: tuple[int, ...] = ()
    if task.condition == "belief":
        chosen = tuple(candidate_of(robot, params, seed, d) for d in seq.demos)
    return PlanResult(
        task=task, seed=seed, paths=paths, seconds=time.perf_counter() - t0, candidates=chosen
    )


@dataclass(frozen=True)
class AdaptiveTask:
    """One simulated person's adaptive sequence (the planner's seed is belief's, `STUDY_SEED`).

    Attributes:
        robot_id, robot_index: the robot, and its place in `--robots` (a key of the streams).
        user: the person.
        T: the sequence's length.
        seed: the run's `--seed` (of the estimates).
        first: the hand path of belief's first demonstration, which is adaptive's first.
        first_candidate: its candidate pair.
        human: the simulated human's parameters.
        burn_in: Gibbs sweeps of every estimate.
        params: as in `PlanTask`.
    """

    robot_id: str
    robot_index: int
    user: int
    T: int
    seed: int
    first: FloatArray
    first_candidate: int
    human: HumanParams
    burn_in: int
    params: PlannerParams
    config_dir: Path = DEFAULT_CONFIG_DIR


@dataclass(frozen=True)
class AdaptiveResult:
    """One person's adaptive sequence.

    Attributes:
        task: what was planned.
        paths: the hand paths of the T demonstrations.
        candidates: the candidate pair of each demonstration.
        marks_iou: IoU with the truth of the estimate marked after demonstration i, from which
            demonstration i + 1 was planned (T - 1 entries).
        predicted_mismatch: the planner's predicted sum |b - f| after demonstration i + 1.
        seconds: wall time.
        marks: the estimates marked after demonstrations 0 .. T - 2 (rows, cols).
    """

    task: AdaptiveTask
    paths: tuple[FloatArray, ...]
    candidates: tuple[int, ...]
    marks_iou: tuple[float, ...]
    predicted_mismatch: tuple[float, ...]
    seconds: float
    marks: tuple[BoolArray, ...] = ()


def adapt_task(task: AdaptiveTask) -> AdaptiveResult:
    """The person watches demonstration i, marks the estimate the simulated human samples after
    it (one Gibbs chain, as every estimate of the simulation), and demonstration i + 1 is the
    adaptive planner's step from that mask, as in the study."""
    t0 = time.perf_counter()
    robot = load_robot(task.robot_id, task.config_dir)
    params = task.params
    human = SimulatedHuman(robot.grid, task.human)
    truth = reachability(robot).reachable
    paths, shown = [task.first], [task.first_candidate]
    marks, marks_iou, predicted = [], [], []
    for i in range(task.T - 1):
        rng = _rng(task.seed, task.robot_index, ADAPTIVE_STREAM, task.user, i)
        estimate = human.after(paths, rng=rng, n_users=1, burn_in=task.burn_in)[0]
        inputs = AdaptiveInputs(
            robot_id=robot.id,
            index=i + 1,
            seed=STUDY_SEED,
            exclude=tuple(shown),
            marks=marks_from_mask(robot.grid, estimate),
            params=params,
            params_sha256=None,  # `--candidates` may have changed them: no file's table as is
            code_version=PLANNER_VERSION,
        )
        step = plan_adaptive_step(robot, inputs)
        paths.append(step.demo.ee_path)
        shown.append(step.candidate)
        marks.append(estimate)
        marks_iou.append(iou(estimate, truth))
        predicted.append(step.predicted_mismatch)
    return AdaptiveResult(
        task=task,
        paths=tuple(paths),
        candidates=tuple(shown),
        marks_iou=tuple(marks_iou),
        predicted_mismatch=tuple(predicted),
        seconds=time.perf_counter() - t0,
        marks=tuple(marks),
    )


def adapt_tasks(
    settings: Settings, params: Mapping[str, PlannerParams], results: Sequence[PlanResult]
) -> list[AdaptiveTask]:
    """One adaptive sequence per person and robot, each starting with belief's first."""
    if "adaptive" not in settings.conditions:
        return []
    tasks = []
    for ri, robot_id in enumerate(settings.robots):
        belief = next(
            r for r in results if r.task.robot_id == robot_id and r.task.condition == "belief"
        )
        human = human_params(load_robot(robot_id, settings.config_dir), settings)
        tasks += [
            AdaptiveTask(
                robot_id,
                ri,
                u,
                settings.max_t,
                settings.seed,
                belief.paths[0],
                belief.candidates[0],
                human,
                settings.burn_in,
                params[robot_id],
                settings.config_dir,
            )
            for u in range(settings.users)
        ]
    return tasks


def plan_tasks(settings: Settings, params: Mapping[str, PlannerParams]) -> list[PlanTask]:
    """belief and static (planner seed 0) and one random sequence per person, per robot, for
    the conditions simulated (belief's also for adaptive, whose first demonstration it is)."""
    wanted = set(settings.conditions)
    baselines = Baselines(static_pairs=settings.static_pairs, random=settings.random)
    tasks = []
    for robot_id in settings.robots:
        conditions: list[tuple[Condition, int]] = []
        if wanted & {"belief", "adaptive"}:
            conditions.append(("belief", STUDY_SEED))
        if "static" in wanted:
            conditions.append(("static", STUDY_SEED))
        if "random" in wanted:
            conditions += [("random", u) for u in range(settings.users)]
        tasks += [
            PlanTask(
                robot_id,
                c,
                settings.max_t,
                seed,
                settings.cache_dir,
                params[robot_id],
                baselines,
                settings.config_dir,
            )
            for c, seed in conditions
        ]
    return tasks


def run_all(
    work: Callable[[TaskT], ResultT],
    tasks: Sequence[TaskT],
    jobs: int,
    progress: Any,
    describe: Callable[[TaskT], str],
) -> list[ResultT]:
    """`work` on every task, in order, on `jobs` processes."""
    if not tasks:  # e.g. the adaptive tasks of a run without the adaptive condition
        return []
    if jobs == 1:
        results = []
        for t in tasks:
            progress.set_postfix_str(describe(t))
            results.append(work(t))
            progress.update(1)
        return results
    done: dict[int, ResultT] = {}
    progress.set_postfix_str(f"{describe(tasks[0]).split()[0]} on {jobs} processes")
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(work, t): i for i, t in enumerate(tasks)}
        for f in as_completed(futures):
            done[futures[f]] = f.result()
            progress.update(1)
    return [done[i] for i in range(len(tasks))]


def plan_all(
    settings: Settings, params: Mapping[str, PlannerParams], progress: Any
) -> list[PlanResult]:
    """Every sequence of the run, in `plan_tasks` order, on `settings.jobs` processes."""
    return run_all(
        plan_task,
        plan_tasks(settings, params),
        settings.jobs,
        progress,
        lambda t: f"planning {t.robot_id} {t.condition} (seed {t.seed})",
    )


def adapt_all(
    settings: Settings,
    params: Mapping[str, PlannerParams],
    results: Sequence[PlanResult],
    progress: Any,
) -> list[AdaptiveResult]:
    """Every person's adaptive sequence, in `adapt_tasks` order, on `settings.jobs` processes."""
    return run_all(
        adapt_task,
        adapt_tasks(settings, params, results),
        settings.jobs,
        progress,
        lambda t: f"adapting {t.robot_id} (person {t.user})",
    )


def distances_by_condition(
    robot: Robot,
    results: Sequence[PlanResult],
    adaptive: Sequence[AdaptiveResult],
    conditions: Sequence[Condition],
) -> dict[Condition, FloatArray]:
    """Distances (m) from the cells to each demonstration's hand path, per condition.

    Returns:
        belief and static: shape (max_T, rows, cols); random and adaptive (one sequence per
        person): (users, max_T, rows, cols).
    """
    mine = [r for r in results if r.task.robot_id == robot.id]
    out: dict[Condition, FloatArray] = {}
    for condition in conditions:
        if condition == "adaptive":
            paths = [a.paths for a in adaptive if a.task.robot_id == robot.id]
        else:
            paths = [r.paths for r in mine if r.task.condition == condition]
        d = [path_distances(robot.grid, p) for p in paths]
        out[condition] = np.stack(d) if condition in ("random", "adaptive") else d[0]
    return out


def human_params(robot: Robot, settings: Settings) -> HumanParams:
    """The simulated human's parameters for `robot` under the run's settings."""
    if settings.human_params is None:
        params = human_params_for(robot)
    else:
        params = human_params_from(robot.id, settings.human_params)
    if settings.combine is not None:
        params = params.model_copy(update={"combine": settings.combine})
    return params


def study_layouts(robots: Sequence[Robot], path: Path) -> dict[str, npt.NDArray[np.int_]]:
    """Each robot's table in the study file `path`: its objects' cells as flat indices (n,).

    Raises:
        ConfigError: the study has no such robot, or no collaboration table for it.
    """
    config = load_study_config(path)
    ids = [r.id for r in config.robots]
    out = {}
    for robot in robots:
        if robot.id not in ids:
            raise ConfigError(
                f"--layouts-from {path}: the study has no robot {robot.id} (its robots: "
                f"{', '.join(ids)}); leave it out of --robots"
            )
        k = ids.index(robot.id)
        field = f"{path}: robots.{k}.collaboration"
        objects = collaboration_objects(
            robot, reachability(robot).reachable, config.robots[k], field
        )
        if not objects:
            raise ConfigError(f"{field}: {robot.id} has no collaboration table in this study")
        rows, cols = zip(*(o.cell for o in objects), strict=True)
        out[robot.id] = np.ravel_multi_index((rows, cols), robot.grid.shape)
    return out


def unary_after(human: SimulatedHuman, distances: FloatArray, T: int) -> FloatArray:
    """U(x) after the first T demonstrations.

    Args:
        human: the simulated-human model.
        distances: (max_T, rows, cols) shared by everyone, or (users, max_T, rows, cols).
        T: how many trajectories they watched.

    Returns:
        (rows, cols) or (users, rows, cols).
    """
    return unary_energy(distances[..., :T, :, :], human.params)


def evaluate(
    truth: BoolArray,
    human: SimulatedHuman,
    unary: FloatArray,
    layouts: npt.NDArray[np.int_],
    settings: Settings,
    game: GameParams,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.int_]]:
    """IoU and mean reward of each simulated person after watching the demonstrations.

    Args:
        truth: the robot's reachable cells, (rows, cols).
        human: the simulated-human model.
        unary: from `unary_after`, (rows, cols) or (users, rows, cols).
        layouts: object cells of every game as flat indices, (games, n_objects).
        settings: users and burn-in.
        game: game parameters.
        rng: randomness of the estimates and the games.

    Returns:
        IoU (users,), mean reward (users,), games played (users,).
    """
    U = settings.users
    est = human.estimates(
        unary, rng=rng, n_users=U if unary.ndim == 2 else None, burn_in=settings.burn_in
    )
    ious = np.array([iou(e, truth) for e in est])
    player = np.arange(len(layouts)) % U
    flat_est = est.reshape(U, -1)
    belief = flat_est[player[:, None], layouts].astype(np.float64)
    returns = play_many(truth.ravel()[layouts], belief, game, rng)
    n = np.bincount(player, minlength=U)
    sums = np.bincount(player, weights=returns, minlength=U)
    return ious, sums / np.maximum(n, 1), n


def mixing(
    truth: BoolArray,
    human: SimulatedHuman,
    unary: FloatArray,
    settings: Settings,
    rng: np.random.Generator,
    burn_in: int,
) -> dict[str, Any]:
    """Every person's chain rerun from each of `MIXING_STARTS`; how much the start matters.

    Args:
        truth: the robot's reachable cells, (rows, cols).
        human: the simulated-human model.
        unary: from `unary_after`, (rows, cols) or (users, rows, cols).
        settings: users.
        rng: randomness of the chains.
        burn_in: sweeps of every chain.

    Returns:
        a JSON-ready record: `iou_mean` per start; the standard deviation of IoU across
        people (mean over starts), against which to judge the spread; over people, the mean
        and largest spread (max - min) of a person's IoU across starts; the share of people
        whose map is the same from every start; distinct maps among the people (the `field`
        start); the mean over
        cells of min(p, 1 - p) for the exact conditional p at the `field` chains' last state
        (the expected share of cells a further sweep flips).
    """
    U = settings.users
    n = U if unary.ndim == 2 else None
    ests = np.stack(
        [
            human.estimates(unary, rng=rng, n_users=n, burn_in=burn_in, init=start)
            for start in MIXING_STARTS
        ]
    )  # (starts, users, rows, cols)
    ious = np.array([[iou(e, truth) for e in per_start] for per_start in ests])
    spread = ious.max(axis=0) - ious.min(axis=0)
    same = (ests == ests[:1]).all(axis=(0, 2, 3))
    field = ests[0]
    p = conditional_probability(field, unary, human.params.sigma_N)
    return {
        "burn_in": burn_in,
        "iou_mean": {s: float(v) for s, v in zip(MIXING_STARTS, ious.mean(axis=1), strict=True)},
        "iou_sd_across_people": float(ious.std(axis=1, ddof=1).mean()) if U > 1 else 0.0,
        "iou_spread_mean": float(spread.mean()),
        "iou_spread_max": float(spread.max()),
        "same_map_from_every_start": float(same.mean()),
        "distinct_maps": len(np.unique(field.reshape(U, -1), axis=0)),
        "flip_share": float(np.minimum(p, 1.0 - p).mean()),
    }


def _se(x: FloatArray) -> float:
    return float(np.std(x, ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def summarise(rows: Sequence[Row]) -> list[dict[str, Any]]:
    """The `summary.json` records: means and standard errors across people."""
    groups: dict[tuple[str, str, int], list[Row]] = {}
    for r in rows:
        groups.setdefault((r.robot, r.condition, r.T), []).append(r)
    out = []
    for (robot, condition, T), rs in groups.items():
        ious = np.array([r.iou for r in rs])
        rewards = np.array([r.reward_mean for r in rs])
        weights = np.array([r.n_games for r in rs], dtype=np.float64)
        out.append(
            {
                "robot": robot,
                "condition": condition,
                "T": T,
                "iou_mean": float(ious.mean()),
                "iou_se": _se(ious),
                "reward_mean": float(np.average(rewards, weights=weights)),
                "reward_se": _se(rewards),
            }
        )
    return out


def layouts_record(
    robot: Robot,
    tables: dict[str, npt.NDArray[np.int_]],
    study: Path | None,
    game: GameParams,
) -> dict[str, Any]:
    """What `run.json` says of a robot's games: random tables, or the study file's table."""
    if study is None or robot.id not in tables:
        return {"source": "random", "n_objects": game.n_objects}
    rows, cols = np.unravel_index(tables[robot.id], robot.grid.shape)
    return {
        "source": "study",
        "file": str(study.resolve()),
        "n_objects": len(tables[robot.id]),
        "cells": [[int(r), int(c)] for r, c in zip(rows, cols, strict=True)],
    }


def perfect_estimate_reward(game: GameParams) -> float:
    """Expected return of the noisily rational human who knows the truth (the ceiling)."""
    half = game.n_objects // 2
    objects = [(0, c) for c in range(game.n_objects)]
    reach = np.array([[c < half for c in range(game.n_objects)]])
    layout = Layout.on_map(objects, reach)
    human = BoltzmannHuman.from_map(reach, layout, game)
    return expected_return(layout, human.probabilities, UniformRobot().probabilities, game)


COLOURS = {"belief": "#1f77b4", "static": "#7f7f7f", "random": "#ff7f0e", "adaptive": "#2ca02c"}


def plot(
    summary: Sequence[dict[str, Any]],
    key: str,
    ylabel: str,
    path: Path,
    robot_names: dict[str, str],
    reference: float | None = None,
    reference_label: str = "",
) -> None:
    """One panel per robot, one line per condition (mean ± 1 standard error) against T."""
    robots = list(dict.fromkeys(s["robot"] for s in summary))
    fig, axes = plt.subplots(1, len(robots), figsize=(4.2 * len(robots), 3.6), squeeze=False)
    for ax, robot in zip(axes[0], robots, strict=True):
        for condition in SIMULATED:
            pts = sorted(
                (s for s in summary if s["robot"] == robot and s["condition"] == condition),
                key=lambda s: s["T"],
            )
            if not pts:
                continue
            T = np.array([s["T"] for s in pts])
            m = np.array([s[f"{key}_mean"] for s in pts])
            se = np.nan_to_num(np.array([s[f"{key}_se"] for s in pts]))
            ax.plot(T, m, "-o", ms=3.5, color=COLOURS[condition], label=condition)
            ax.fill_between(T, m - se, m + se, color=COLOURS[condition], alpha=0.2, lw=0)
        if reference is not None:
            ax.axhline(reference, color="k", ls="--", lw=0.8, label=reference_label)
        ax.set_title(robot_names.get(robot, robot))
        ax.set_xlabel("number of trajectories T")
        ax.set_xticks(sorted({s["T"] for s in summary}))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


START_STYLES = {"field": "-", "zeros": ":", "ones": "--", "random": "-."}


def plot_mixing(timings: dict[str, Any], path: Path, robot_names: dict[str, str]) -> None:
    """One panel per robot: mean IoU against T from each start of the mixing check."""
    robots = list(timings)
    fig, axes = plt.subplots(1, len(robots), figsize=(4.2 * len(robots), 3.6), squeeze=False)
    for ax, robot in zip(axes[0], robots, strict=True):
        for condition, by_t in timings[robot]["mixing"].items():
            T = sorted(int(t) for t in by_t)
            for start in MIXING_STARTS:
                m = [by_t[str(t)]["iou_mean"][start] for t in T]
                first = condition == next(iter(timings[robot]["mixing"]))
                label = f"{condition}, from {start}" if first else None
                ax.plot(T, m, START_STYLES[start], color=COLOURS[condition], lw=1.2, label=label)
        ax.set_title(robot_names.get(robot, robot))
        ax.set_xlabel("number of trajectories T")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("mean IoU, by the chains' start")
    axes[0][-1].legend(fontsize=7, loc="best", title="colour: condition", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def adaptive_record(belief: PlanResult, adapted: Sequence[AdaptiveResult]) -> dict[str, Any]:
    """What `run.json` says of a robot's adaptive sequences, per demonstration T >= 2: how
    often a person was shown belief's pair, how many different pairs the people were shown,
    the IoU of the estimates they were planned from, and the planner's predicted mismatch."""
    by_t: dict[str, Any] = {}
    for k in range(1, len(belief.candidates)):
        chosen = [a.candidates[k] for a in adapted]
        counts = {str(c): chosen.count(c) for c in sorted(set(chosen))}
        by_t[str(k + 1)] = {
            "belief_pair": belief.candidates[k],
            "same_pair_as_belief": float(np.mean([c == belief.candidates[k] for c in chosen])),
            "distinct_pairs": len(counts),
            "pair_counts": counts,
            "marks_iou_mean": float(np.mean([a.marks_iou[k - 1] for a in adapted])),
            "predicted_mismatch_mean": float(
                np.mean([a.predicted_mismatch[k - 1] for a in adapted])
            ),
        }
    return {
        "belief_pairs": list(belief.candidates),
        "seconds_per_person": float(np.mean([a.seconds for a in adapted])),
        "by_T": by_t,
    }


def plot_adaptive(timings: dict[str, Any], path: Path, robot_names: dict[str, str]) -> None:
    """Per robot: the share of people the adaptive planner showed belief's pair at T, and how
    many different pairs it showed them (of the candidates not yet shown)."""
    robots = [r for r in timings if "adaptive" in timings[r]]
    fig, axes = plt.subplots(
        2, len(robots), figsize=(4.2 * len(robots), 5.6), squeeze=False, sharex="col"
    )
    for k, robot in enumerate(robots):
        by_t = timings[robot]["adaptive"]["by_T"]
        T = sorted(int(t) for t in by_t)
        same = [by_t[str(t)]["same_pair_as_belief"] for t in T]
        distinct = [by_t[str(t)]["distinct_pairs"] for t in T]
        axes[0][k].plot(T, same, "-o", ms=3.5, color=COLOURS["adaptive"])
        axes[0][k].set_ylim(-0.05, 1.05)
        axes[0][k].set_title(robot_names.get(robot, robot))
        axes[1][k].plot(T, distinct, "-o", ms=3.5, color=COLOURS["adaptive"])
        axes[1][k].set_ylim(0, max(distinct) + 1)
        axes[1][k].set_xlabel("demonstration T")
        for ax in axes[:, k]:
            ax.set_xticks(T)
            ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("share of people shown\nbelief's pair at T")
    axes[1][0].set_ylabel("different pairs shown\nat T (over people)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


MAP_STEPS = 3
"""Steps `adaptive_maps.png` shows."""


def plot_adaptive_maps(
    robots: Sequence[Robot],
    settings: Settings,
    params: Mapping[str, PlannerParams],
    results: Sequence[PlanResult],
    adaptive: Sequence[AdaptiveResult],
    path: Path,
) -> None:
    """What each planner plans demonstration k + 1 from, for person 0 of every robot: belief's
    population b_k (the model's b_0 = 0.5 floor) and this person's b_hat from their marks (no
    floor), each with the demonstration planned from it and the true region's outline."""
    steps = min(MAP_STEPS, settings.max_t - 1)
    fig, axes = plt.subplots(
        len(robots),
        2 * steps,
        figsize=(2.3 * 2 * steps, 2.6 * len(robots)),
        squeeze=False,
        layout="constrained",
    )
    image = None
    for row, robot in zip(axes, robots, strict=True):
        g = robot.grid
        planner = params[robot.id]
        truth = reachability(robot).reachable
        belief = next(
            r for r in results if r.task.robot_id == robot.id and r.task.condition == "belief"
        )
        person = next(a for a in adaptive if a.task.robot_id == robot.id and a.task.user == 0)
        for k in range(1, steps + 1):
            panels = [
                (
                    belief_model(planner).after(g, belief.paths[:k]),
                    belief.paths,
                    COLOURS["belief"],
                    f"belief: b_{k}, demo {k + 1}",
                ),
                (
                    belief_from_marks(g, marks_from_mask(g, person.marks[k - 1]), planner.gamma),
                    person.paths,
                    COLOURS["adaptive"],
                    f"person 0: b_hat, IoU {person.marks_iou[k - 1]:.2f}, demo {k + 1}",
                ),
            ]
            for ax, (b, paths, colour, title) in zip(row[2 * k - 2 : 2 * k], panels, strict=True):
                image = ax.imshow(b, origin="lower", extent=g.extent, vmin=0, vmax=1, cmap="Greys")
                ax.contour(
                    truth.astype(float),
                    levels=[0.5],
                    origin="lower",
                    extent=g.extent,
                    colors="#d35400",
                    linewidths=1.0,
                )
                for p in paths[:k]:
                    ax.plot(p[:, 0], p[:, 1], color=colour, lw=0.8, alpha=0.6)
                ax.plot(paths[k][:, 0], paths[k][:, 1], color=colour, lw=2.2)
                ax.set_title(title, fontsize=7)
                ax.set_aspect("equal")
                ax.set_xticks([])
                ax.set_yticks([])
        row[0].set_ylabel(robot.config.name, fontsize=9)
    assert image is not None
    fig.colorbar(image, ax=axes, shrink=0.6, label="belief planned from (orange: truth)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_csv(rows: Sequence[Row], path: Path) -> None:
    """The tidy per-person table."""
    fields = list(Row.__dataclass_fields__)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow(asdict(r))


def simulate(settings: Settings, out: Path) -> list[dict[str, Any]]:
    """Run the study and write every output; returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    game = GameParams()
    robots = [load_robot(r, settings.config_dir) for r in settings.robots]
    if settings.layouts_from is not None:  # the study's robots, refused as the server would
        for robot in robots:
            checked_view(robot)
    planner = resolve_planner_params(robots, settings.planner_params, setting="--planner-params")
    params = run_params(planner, settings.candidates)
    conditions = [c for c in SIMULATED if c in settings.conditions]
    n_plans = len(plan_tasks(settings, params))
    n_plans += len(robots) * settings.users * ("adaptive" in conditions)
    steps = n_plans + len(robots) * len(conditions) * settings.max_t
    rows: list[Row] = []
    timings: dict[str, Any] = {}
    tables = {} if settings.layouts_from is None else study_layouts(robots, settings.layouts_from)
    started = time.perf_counter()
    with tqdm(total=steps, desc="simulate", unit="step") as progress:
        results = plan_all(settings, params, progress)
        adaptive = adapt_all(settings, params, results, progress)
        planned = time.perf_counter()
        for ri, robot in enumerate(robots):
            truth = reachability(robot).reachable
            human = SimulatedHuman(robot.grid, human_params(robot, settings))
            distances = distances_by_condition(robot, results, adaptive, conditions)
            if robot.id in tables:
                layouts = np.tile(tables[robot.id], (settings.games, 1))
            else:
                layouts = random_layouts(
                    truth, game.n_objects, settings.games, _rng(settings.seed, ri, 99)
                )
            t0 = time.perf_counter()
            mix: dict[str, dict[str, Any]] = {}
            for condition in conditions:
                ci = SIMULATED.index(condition)
                mix[condition] = {}
                for T in range(1, settings.max_t + 1):
                    progress.set_postfix_str(f"{robot.id}: {condition}, T = {T}")
                    unary = unary_after(human, distances[condition], T)
                    ious, rewards, n = evaluate(
                        truth,
                        human,
                        unary,
                        layouts,
                        settings,
                        game,
                        _rng(settings.seed, ri, ci, T),
                    )
                    check = mixing(
                        truth,
                        human,
                        unary,
                        settings,
                        _rng(settings.seed, ri, ci, T, 7),
                        settings.burn_in,
                    )
                    if T == MIXING_LONG_T:
                        check["long"] = mixing(
                            truth,
                            human,
                            unary,
                            settings,
                            _rng(settings.seed, ri, ci, T, 8),
                            LONG_BURN_IN_FACTOR * max(settings.burn_in, 1),
                        )
                    mix[condition][str(T)] = check
                    rows.extend(
                        Row(robot.id, condition, T, u, float(ious[u]), float(rewards[u]), int(n[u]))
                        for u in range(settings.users)
                    )
                    progress.update(1)
            mine = [r for r in results if r.task.robot_id == robot.id]
            adapted = [a for a in adaptive if a.task.robot_id == robot.id]
            seconds = {c: sum(r.seconds for r in mine if r.task.condition == c) for c in conditions}
            if adapted:
                seconds["adaptive"] = sum(a.seconds for a in adapted)
            timings[robot.id] = {
                "planning_seconds": seconds,
                "evaluation_seconds": time.perf_counter() - t0,
                "mixing": mix,
                "retried_random_seeds": {
                    str(r.task.seed): r.seed for r in mine if r.seed != r.task.seed
                },
            }
            if adapted:
                belief = next(r for r in mine if r.task.condition == "belief")
                timings[robot.id]["adaptive"] = adaptive_record(belief, adapted)
    summary = summarise(rows)
    write_csv(rows, out / "simulation.csv")
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    names = {r.id: r.config.name for r in robots}
    plot(summary, "iou", "IoU of estimate and truth", out / "iou.png", names, 1.0, "perfect")
    sizes = {len(t) for t in tables.values()}
    n_objects = sizes.pop() if len(sizes) == 1 else game.n_objects
    ceiling = perfect_estimate_reward(game.model_copy(update={"n_objects": n_objects}))
    plot_mixing(timings, out / "mixing.png", names)
    if adaptive:
        plot_adaptive(timings, out / "adaptive.png", names)
        plot_adaptive_maps(robots, settings, params, results, adaptive, out / "adaptive_maps.png")
    plot(
        summary,
        "reward",
        "mean team reward",
        out / "reward.png",
        names,
        ceiling,
        f"perfect estimate ({ceiling:.2f})",
    )
    run = {
        "settings": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(settings).items()
        },
        "game": game.model_dump(),
        "human": {r.id: human_params(r, settings).model_dump() for r in robots},
        "layouts": {r.id: layouts_record(r, tables, settings.layouts_from, game) for r in robots},
        "planner": {rid: {"file": p.file, "sha256": p.sha256} for rid, p in planner.robots.items()},
        "seconds": {"total": time.perf_counter() - started, "planning": planned - started},
        "robots": timings,
    }
    (out / "run.json").write_text(json.dumps(run, indent=1))
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a smoke run in under a minute: robot_a and robot_b, max-T 2, 5 users, 200 games, "
        f"{QUICK_CANDIDATES} candidate pairs (any option given explicitly wins)",
    )
    parser.add_argument("--robots", nargs="+", help=f"default: {' '.join(DEFAULT_ROBOTS)}")
    parser.add_argument("--max-T", dest="max_T", type=int, help="default 10")
    parser.add_argument("--users", type=int, help="simulated people per condition, default 100")
    parser.add_argument("--games", type=int, help="games per robot, condition and T, default 5000")
    parser.add_argument(
        "--burn-in", type=int, help=f"Gibbs sweeps per estimate, default {DEFAULT_BURN_IN}"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of estimates and games")
    parser.add_argument("--out", type=Path, default=Path("simulation_out"))
    parser.add_argument(
        "--jobs", type=int, default=1, help="processes that plan sequences in parallel"
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        help="planned-sequence cache (default: the app's cache_dir setting)",
    )
    parser.add_argument("--no-cache", action="store_true", help="plan everything afresh")
    parser.add_argument(
        "--combine",
        choices=["nearest", "sum"],
        help="how the simulated human combines trajectories (default: the parameter file's)",
    )
    parser.add_argument(
        "--human-params",
        type=Path,
        help="simulated-human parameter file, one table per robot (default: each robot's)",
    )
    parser.add_argument(
        "--planner-params",
        type=Path,
        help="planner parameter file, one table per robot, e.g. the remp.toml analysis."
        "fit_belief wrote or the study's design.planner_params (default: each robot's)",
    )
    parser.add_argument(
        "--layouts-from",
        type=Path,
        metavar="STUDY",
        help="play every game on this study file's table for the robot (its collaboration "
        "objects), as its participants do (default: random tables, half reachable)",
    )
    parser.add_argument(
        "--conditions",
        nargs="+",
        choices=SIMULATED,
        default=list(CONDITIONS),
        help="conditions to simulate (default: the paper's three); adaptive plans each "
        "person's next demonstration from the estimate they draw after each one",
    )
    parser.add_argument(
        "--static-pairs",
        choices=STATIC_PAIRS,
        default=DEFAULT_BASELINES.static_pairs,
        help="static's pairs: own (its T best under the prior, the paper's) or shared "
        f"(belief's); default {DEFAULT_BASELINES.static_pairs}",
    )
    parser.add_argument(
        "--random",
        choices=RANDOM_WAYPOINTS,
        default=DEFAULT_BASELINES.random,
        help="random's waypoints: traversal (each among the cells not yet covered) or uniform; "
        f"default {DEFAULT_BASELINES.random}",
    )
    parser.add_argument(
        "--candidates",
        type=int,
        help="candidate (start, target) pairs of the belief planner (default: its config; "
        f"--quick: {QUICK_CANDIDATES} or max-T if larger)",
    )
    add_config_dir_argument(parser)
    args = parser.parse_args()
    q = args.quick

    def pick(value: Any, full: Any, quick: Any) -> Any:
        return value if value is not None else (quick if q else full)

    settings = Settings(
        robots=tuple(pick(args.robots, DEFAULT_ROBOTS, QUICK_ROBOTS)),
        max_t=pick(args.max_T, 10, 2),
        users=pick(args.users, 100, 5),
        games=pick(args.games, 5000, 200),
        burn_in=pick(args.burn_in, DEFAULT_BURN_IN, DEFAULT_BURN_IN),
        seed=args.seed,
        quick=q,
        jobs=args.jobs,
        cache_dir=None if args.no_cache else (args.cache_dir or AppSettings().cache_dir),
        candidates=args.candidates,
        combine=args.combine,
        human_params=args.human_params,
        planner_params=args.planner_params,
        layouts_from=args.layouts_from,
        conditions=tuple(dict.fromkeys(args.conditions)),
        static_pairs=args.static_pairs,
        random=args.random,
        config_dir=config_dir_of_study(args, args.layouts_from),
    )
    if q and settings.candidates is None:
        settings = replace(settings, candidates=max(QUICK_CANDIDATES, settings.max_t))
    summary = simulate(settings, args.out)
    for T in sorted({min(4, settings.max_t), settings.max_t}):
        print(f"T = {T}:")
        for s in summary:
            if s["T"] == T:
                print(
                    f"  {s['robot']:8s} {s['condition']:8s} "
                    f"IoU {s['iou_mean']:.3f} ± {s['iou_se']:.3f}  "
                    f"reward {s['reward_mean']:+.3f} ± {s['reward_se']:.3f}"
                )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_cli(main)
