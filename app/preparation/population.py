"""The simulated population a power analysis draws its participants from (issue #30), and the
science check samples per robot (issue #31, `app.preparation.science`).

Per robot and condition of a study, a pool of simulated people (method §6) who watched the
study's own demonstrations: belief's and static's sequence (seed 0) for everyone, and for random
each seed of the study's random pool, planned through the planner's cache as the server
prepares them (`app.preparation`). Each person's estimate is scored as the server scores an
answer in the robot's estimation mode (query points: the points whose cell they believe
reachable; drawing: their map), and they play `games` games on the study's own table with the
simulated human's policy (method §7). A replicate of the study then draws its participants'
outcomes from these pools with replacement, so it costs the statistics, not Gibbs sweeps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from joblib import Parallel, delayed  # type: ignore[import-untyped]

from app.core.belief import iou
from app.core.errors import ConfigError, PlanningError
from app.core.game.batch import play_many
from app.core.game.params import GameParams
from app.core.planning.cache import SequenceCache
from app.core.planning.demonstration import Condition
from app.core.planning.params import PlannerParams
from app.core.planning.provenance import (
    ResolvedPlannerParams,
    resolve_planner_params,
    resolve_study_path,
)
from app.core.robots.model import Robot, load_robot
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.core.robots.truth import query_points, reachability
from app.core.simulated_human.estimate import SimulatedHuman
from app.core.simulated_human.evidence import path_distances, unary_energy
from app.core.simulated_human.params import human_params_for
from app.core.simulated_human.science import (
    ConditionSample,
    iou_spread,
    near_deterministic,
)
from app.preparation.prepare import checked_view, collaboration_objects
from app.study.study_file import StudyConfig

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int_]

SIMULATED_CONDITIONS: tuple[Condition, ...] = ("belief", "static", "random")
"""The conditions a pool can hold: adaptive's demonstrations depend on each person's estimates
as they are given, which a pool of finished estimates cannot replay."""


@dataclass(frozen=True)
class CellPool:
    """The simulated people of one robot x condition.

    Attributes:
        robot_id, condition: the cell.
        mode: the robot's estimation mode in the study.
        seeds: the sequence seed each person watched (0 but for random), (P,).
        iou: each person's estimate scored as the server scores it, (P,).
        rewards: each person's total reward in each of their games on the study's table, (P, G).
        distinct_answers: how many different answers (selected points, or maps) the people
            gave.
    """

    robot_id: str
    condition: str
    mode: str
    seeds: IntArray
    iou: FloatArray
    rewards: FloatArray
    distinct_answers: int

    def people_of_seed(self, seed: int) -> IntArray:
        """The people who watched sequence `seed`."""
        return np.flatnonzero(self.seeds == seed)

    def sample(self) -> ConditionSample:
        """The people's IoU and rewards, as the science check judges them."""
        return ConditionSample(condition=self.condition, iou=self.iou, rewards=self.rewards)

    def spread(self) -> dict[str, float | int | bool]:
        """How much the people differ: the check that a pool is not (nearly) one person."""
        sd, most = iou_spread(self.iou)
        return {
            "people": len(self.iou),
            "iou_mean": float(self.iou.mean()),
            "iou_sd": sd,
            "distinct_iou_values": len(np.unique(self.iou)),
            "distinct_answers": self.distinct_answers,
            "most_common_iou_share": most,
            "reward_mean": float(self.rewards.mean()),
            "reward_sd": float(np.std(self.rewards, ddof=1)) if self.rewards.size > 1 else 0.0,
            "reward_sd_of_person_means": float(np.std(self.rewards.mean(axis=1), ddof=1))
            if len(self.rewards) > 1
            else 0.0,
            "near_deterministic": near_deterministic(self.iou),
        }


@dataclass(frozen=True)
class Pool:
    """Every robot x condition of a study, and where its demonstrations came from.

    Attributes:
        robots: robot ids in the study's order.
        conditions: the study's conditions.
        cells: by (robot, condition).
        ready_seeds: per robot, the random pool's seeds that could be planned (the server
            assigns only those).
        failed_seeds: per robot, the seeds the planner could not plan.
        planner: per robot, the planner parameter file and its SHA-256.
    """

    robots: tuple[str, ...]
    conditions: tuple[Condition, ...]
    cells: Mapping[tuple[str, str], CellPool]
    ready_seeds: Mapping[str, tuple[int, ...]]
    failed_seeds: Mapping[str, tuple[int, ...]]
    planner: Mapping[str, Mapping[str, str]]


def study_conditions(config: StudyConfig, source: str) -> tuple[Condition, ...]:
    """The study's conditions, checked: a main study with belief and one baseline.

    Raises:
        ConfigError: a pre-study, the adaptive condition, or no belief or no baseline.
    """
    if config.kind != "main":
        raise ConfigError(f"--study {source}: a {config.kind} study has no conditions to compare")
    conditions = tuple(config.design.conditions)
    other = [c for c in conditions if c not in SIMULATED_CONDITIONS]
    if other:
        raise ConfigError(
            f"--study {source}: design.conditions has {', '.join(other)}, which a power "
            f"analysis cannot simulate (it simulates {', '.join(SIMULATED_CONDITIONS)})"
        )
    if "belief" not in conditions or len(conditions) < 2:
        raise ConfigError(
            f"--study {source}: design.conditions must hold belief and a baseline (static or "
            f"random), not {', '.join(conditions)}"
        )
    return conditions


def study_planner(config: StudyConfig, robots: Sequence[Robot]) -> ResolvedPlannerParams:
    """The planner parameters the server prepares the study with (`prepare_study`)."""
    named = config.design.planner_params
    return resolve_planner_params(
        robots,
        resolve_study_path(named, config.source_path) if named else None,
        setting=f"{config.source_path or 'study config'}: field 'design.planner_params'",
    )


def _plan(
    robot_id: str,
    config_dir: Path,
    cache_dir: Path,
    condition: Condition,
    T: int,
    seed: int,
    params: PlannerParams,
) -> tuple[FloatArray, ...] | None:
    """The hand paths of one sequence, through the cache; None when it cannot be planned."""
    robot = load_robot(robot_id, config_dir)
    try:
        seq = SequenceCache(cache_dir).get(robot, condition, T, seed, params)
    except PlanningError:
        if condition != "random":
            raise
        return None
    if len(seq.demos) != T:
        raise ConfigError(
            f"the planner gave {len(seq.demos)} demonstrations for {robot_id} {condition} seed "
            f"{seed}, the study needs design.demonstrations = {T}"
        )
    return tuple(d.ee_path for d in seq.demos)


def point_cells(robot: Robot) -> tuple[IntArray, BoolArray]:
    """The grid cell (flat index) of each query point and whether the robot reaches it."""
    pts = query_points(robot)
    xy = np.array([(q.x, q.y) for q in pts], dtype=np.float64)
    rc, inside = robot.grid.cell_index(xy)
    if not inside.all():
        raise ConfigError(f"{robot.id}: a query point lies off the robot's grid")
    flat = np.ravel_multi_index((rc[:, 0], rc[:, 1]), robot.grid.shape)
    return np.asarray(flat, dtype=np.int_), np.array([q.reachable for q in pts])


def score(
    mode: str, mask: BoolArray, truth: BoolArray, points: tuple[IntArray, BoolArray]
) -> float:
    """An estimate's IoU as the server scores the answer (`app.study.pages.marking`): in
    query-point mode the person selects the points whose cell they believe reachable, and the
    IoU is over the points with their true reachability; in drawing mode over the cells."""
    if mode == "query_points":
        cells, reachable = points
        return iou(mask.ravel()[cells], reachable)
    return iou(mask, truth)


def _answer_key(mode: str, mask: BoolArray, points: tuple[IntArray, BoolArray]) -> bytes:
    picked = mask.ravel()[points[0]] if mode == "query_points" else mask.ravel()
    return np.packbits(picked).tobytes()


def _rng(seed: int, *keys: int) -> np.random.Generator:
    return np.random.default_rng([seed, *keys])


def build_pool(
    config: StudyConfig,
    *,
    people: int,
    games: int,
    seed: int,
    cache_dir: Path,
    burn_in: int,
    jobs: int,
    config_dir: Path = DEFAULT_CONFIG_DIR,
    conditions: Sequence[Condition] | None = None,
    robot_ids: Sequence[str] | None = None,
    random_seeds: int | None = None,
) -> Pool:
    """Plan the study's sequences (through the cache, on `jobs` local processes) and sample
    `people` simulated people per robot x condition (random: at least one per seed of its
    pool, the same number for each), each playing `games` games on the study's table.

    `conditions` (default: the study's, checked by `study_conditions`), `robot_ids` (default:
    the study's robots) and `random_seeds` (default: the whole random pool; else its first
    seeds, those the server prepares first) narrow it, as the science check does."""
    source = str(config.source_path or "study")
    conditions = tuple(conditions) if conditions else study_conditions(config, source)
    T = config.design.demonstrations
    places = [i for i, r in enumerate(config.robots) if robot_ids is None or r.id in robot_ids]
    chosen = [config.robots[i] for i in places]
    robots = [load_robot(r.id, config_dir) for r in chosen]
    for robot in robots:  # refused as the server refuses it, before any planning
        checked_view(robot)
    planner = study_planner(config, robots)
    pool_size = config.design.random_pool_size
    seeds = range(min(pool_size, random_seeds) if random_seeds else pool_size)
    tasks = [
        (r.id, c, s) for r in robots for c in conditions for s in (seeds if c == "random" else [0])
    ]
    planned = Parallel(n_jobs=jobs)(
        delayed(_plan)(rid, config_dir, cache_dir, c, T, s, planner.params(rid))
        for rid, c, s in tasks
    )
    paths: dict[tuple[str, str, int], tuple[FloatArray, ...] | None] = dict(
        zip(tasks, planned, strict=True)
    )

    def shown(robot: Robot, condition: str, seed: int) -> FloatArray:
        """The distances from every cell to each demonstration of a planned sequence."""
        hand = paths[(robot.id, condition, seed)]
        assert hand is not None  # only random seeds fail, and those are left out
        return path_distances(robot.grid, hand)

    game = GameParams()
    cells: dict[tuple[str, str], CellPool] = {}
    ready: dict[str, tuple[int, ...]] = {}
    failed: dict[str, tuple[int, ...]] = {}
    for ri, robot, rcfg in zip(places, robots, chosen, strict=True):
        truth = reachability(robot).reachable
        field = f"{source}: robots.{ri}.collaboration"
        objects = collaboration_objects(robot, truth, rcfg, field)
        if not objects:
            raise ConfigError(f"{field}: {robot.id} has no collaboration table in this study")
        table = np.ravel_multi_index(
            tuple(zip(*(o.cell for o in objects), strict=True)), truth.shape
        )
        reach = truth.ravel()[table]
        human = SimulatedHuman(robot.grid, human_params_for(robot))
        points = point_cells(robot)
        mode = rcfg.estimation
        ok = tuple(s for s in seeds if paths.get((robot.id, "random", s)) is not None)
        ready[robot.id] = ok
        failed[robot.id] = tuple(
            s for s in seeds if (robot.id, "random", s) in paths and s not in ok
        )
        for ci, condition in enumerate(conditions):
            if condition == "random":
                if not ok:
                    raise ConfigError(
                        f"{robot.id}: no sequence of the random pool could be planned"
                    )
                per_seed = max(1, math.ceil(people / len(ok)))
                person_seeds = np.repeat(np.array(ok, dtype=np.int_), per_seed)
                unary_of = {s: unary_energy(shown(robot, "random", s), human.params) for s in ok}
                unary = np.stack([unary_of[int(s)] for s in person_seeds])
                n_users = None
            else:
                person_seeds = np.zeros(people, dtype=np.int_)
                unary = unary_energy(shown(robot, condition, 0), human.params)
                n_users = people
            rng = _rng(seed, ri, ci)
            est = human.estimates(unary, rng=rng, n_users=n_users, burn_in=burn_in)
            ious = np.array([score(mode, e, truth, points) for e in est])
            P = len(est)
            belief = est.reshape(P, -1)[:, table].astype(np.float64)
            played = play_many(
                np.tile(reach, (P * games, 1)), np.repeat(belief, games, axis=0), game, rng
            )
            keys = {_answer_key(mode, e, points) for e in est}
            cells[(robot.id, condition)] = CellPool(
                robot_id=robot.id,
                condition=condition,
                mode=mode,
                seeds=person_seeds,
                iou=ious,
                rewards=played.reshape(P, games),
                distinct_answers=len(keys),
            )
    return Pool(
        robots=tuple(r.id for r in robots),
        conditions=conditions,
        cells=cells,
        ready_seeds=ready,
        failed_seeds=failed,
        planner={rid: {"file": p.file, "sha256": p.sha256} for rid, p in planner.robots.items()},
    )
