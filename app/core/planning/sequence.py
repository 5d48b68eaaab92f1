"""Demonstration sequences for the three conditions (method §4-5, main paper Algorithms 2-4).

- belief: Algorithm 4 picks, step by step (greedy) or over whole orderings (exhaustive, where
  small), the (start, target) pairs whose REMP trajectories leave the least mismatch
  sum_x |b_T(x) - f(x)|; each trajectory is optimised against the belief so far (Algorithm 2).
  Algorithm 3 adds trajectories until the mismatch stops improving by more than epsilon.
- static (`Baselines.static_pairs`): `own`, the paper's, is Algorithm 4 with the belief frozen
  at the prior: every candidate pair is scored by the mismatch its trajectory, optimised against
  the prior, leaves from the prior; that score does not change with t, so static shows the T
  best pairs in that order. `shared`: belief's pairs, each optimised against the prior.
- random (`Baselines.random`): T waypoints of the reachable workspace, `traversal` each drawn
  among the cells the hand paths so far have not covered, `uniform` all drawn uniformly; the
  hand moves to them one by one, each move a smooth, limit-respecting motion (the optimiser
  with alpha = 0).
"""

from __future__ import annotations

import itertools
import math
import weakref
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from app.core.belief import BeliefModel, estimate, iou, mismatch, squared_distance_to_path
from app.core.errors import PlanningError
from app.core.planning.baselines import DEFAULT_BASELINES, Baselines, RandomWaypoints
from app.core.planning.demonstration import Condition, Demonstration
from app.core.planning.params import PlannerParams
from app.core.planning.remp import PLANNER_VERSION, plan_trajectory
from app.core.planning.targets import farthest_points, start_set, target_set
from app.core.robots.model import Robot
from app.core.robots.truth import reachability

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Pair = tuple[FloatArray, FloatArray]
"""(start configuration (n,), target plane point (2,))."""


@dataclass(frozen=True)
class DemonstrationSequence:
    """The demonstrations one participant (or simulated user) watches, in order.

    Attributes:
        robot_id, condition, seed: what was planned.
        demos: the trajectories.
        mismatch: sum |b_t - f| after each trajectory, under the planner's belief model.
        iou: IoU of the belief model's estimate with the truth after each trajectory.
        params: the planner parameters.
        code_version: the planner's version.
        baseline: how a static or random sequence was planned (`Baselines.identity`); empty
            for the other conditions and for sequences stored before the setting existed.
    """

    robot_id: str
    condition: Condition
    seed: int
    demos: tuple[Demonstration, ...]
    mismatch: tuple[float, ...]
    iou: tuple[float, ...]
    params: dict[str, Any]
    code_version: str
    baseline: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {
            "robot_id": self.robot_id,
            "condition": self.condition,
            "seed": self.seed,
            "demos": [d.to_dict() for d in self.demos],
            "mismatch": list(self.mismatch),
            "iou": list(self.iou),
            "params": self.params,
            "code_version": self.code_version,
            "baseline": dict(self.baseline),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DemonstrationSequence:
        """Inverse of `to_dict`."""
        return cls(
            robot_id=data["robot_id"],
            condition=data["condition"],
            seed=int(data["seed"]),
            demos=tuple(Demonstration.from_dict(d) for d in data["demos"]),
            mismatch=tuple(data["mismatch"]),
            iou=tuple(data["iou"]),
            params=data["params"],
            code_version=data["code_version"],
            baseline=dict(data.get("baseline", {})),
        )


def belief_model(params: PlannerParams) -> BeliefModel:
    """The belief model the planner assumes."""
    return BeliefModel(gamma=params.gamma, prior=params.prior, rule=params.belief_rule)


def scored_sequence(
    robot: Robot,
    condition: Condition,
    seed: int,
    params: PlannerParams,
    demos: list[Demonstration],
    baselines: Baselines = DEFAULT_BASELINES,
) -> DemonstrationSequence:
    """Wrap planned demonstrations with the planner belief model's mismatch and IoU per step."""
    truth = reachability(robot).reachable
    beliefs = belief_model(params).trajectory(robot.grid, [d.ee_path for d in demos])
    return DemonstrationSequence(
        robot_id=robot.id,
        condition=condition,
        seed=seed,
        demos=tuple(demos),
        mismatch=tuple(mismatch(b, truth) for b in beliefs),
        iou=tuple(iou(estimate(b), truth) for b in beliefs),
        params=params.model_dump(),
        code_version=PLANNER_VERSION,
        baseline=baselines.identity(condition),
    )


_PAIRS: weakref.WeakKeyDictionary[Robot, dict[tuple[str, int], list[Pair]]] = (
    weakref.WeakKeyDictionary()
)


def candidate_pairs(robot: Robot, params: PlannerParams, seed: int) -> list[Pair]:
    """The (start, target) pairs Algorithm 4 chooses among: spread-out targets from G.

    Computed once per robot object, parameters and seed (a third to a half of an adaptive
    step's time otherwise; the arrays are read-only, the list a fresh copy)."""
    known = _PAIRS.setdefault(robot, {})
    key = (params.model_dump_json(), seed)
    if key not in known:
        pairs = _candidate_pairs(robot, params, seed)
        for start, target in pairs:
            start.setflags(write=False)
            target.setflags(write=False)
        known[key] = pairs
    return list(known[key])


def _candidate_pairs(robot: Robot, params: PlannerParams, seed: int) -> list[Pair]:
    rng = np.random.default_rng(seed)
    starts = start_set(robot, params, seed)
    targets = farthest_points(target_set(robot, params, starts), params.n_candidates, rng)
    picks = rng.integers(len(starts), size=len(targets))
    return [(starts[i], t) for i, t in zip(picks, targets, strict=True)]


def plan_given_pairs(
    robot: Robot, params: PlannerParams, pairs: list[Pair], condition: Condition
) -> list[Demonstration]:
    """Algorithm 2: one REMP trajectory per pair, the belief updated after each.

    With condition `static` the belief stays at the prior throughout.
    """
    model = belief_model(params)
    b = model.initial(robot.grid)
    demos: list[Demonstration] = []
    for k, (start, target) in enumerate(pairs):
        d = plan_trajectory(
            robot,
            params,
            start=start,
            target=target,
            belief=None if condition == "static" else b,
            condition=condition,
            index=k,
        )
        demos.append(d)
        b = model.update(b, robot.grid, d.ee_path)
    return demos


@dataclass(frozen=True)
class GreedyStep:
    """One step of Algorithm 4, greedy.

    Attributes:
        mismatch: sum |b' - f| after the chosen trajectory, b' the updated belief.
        candidate: index of the chosen pair in the candidate list.
        demo: its trajectory.
        belief: b', the belief after it.
    """

    mismatch: float
    candidate: int
    demo: Demonstration
    belief: FloatArray


def greedy_step(
    robot: Robot,
    params: PlannerParams,
    belief: FloatArray,
    candidates: list[Pair],
    remaining: list[int],
    *,
    index: int,
    condition: Condition = "belief",
) -> GreedyStep:
    """Of the `remaining` candidates, the one whose trajectory, planned against `belief`,
    leaves the least mismatch once the belief model has watched it (ties: the first)."""
    model = belief_model(params)
    truth = reachability(robot).reachable
    best: GreedyStep | None = None
    for i in remaining:
        start, target = candidates[i]
        d = plan_trajectory(
            robot,
            params,
            start=start,
            target=target,
            belief=belief,
            condition=condition,
            index=index,
        )
        nb = model.update(belief, robot.grid, d.ee_path)
        score = mismatch(nb, truth)
        if best is None or score < best.mismatch:
            best = GreedyStep(score, i, d, nb)
    if best is None:
        raise PlanningError(f"{robot.id}: no candidate pair left to choose from")
    return best


def plan_greedy(
    robot: Robot, params: PlannerParams, candidates: list[Pair], T: int | None
) -> list[Demonstration]:
    """Algorithm 4, greedy: each step keeps the candidate that leaves the least mismatch.

    With T None, Algorithm 3's rule decides the length: after the first trajectory, stop once
    the best next one improves the mismatch by less than `params.stop_epsilon` (at most
    len(candidates) trajectories).
    """
    b = belief_model(params).initial(robot.grid)
    current = mismatch(b, reachability(robot).reachable)
    remaining = list(range(len(candidates)))
    demos: list[Demonstration] = []
    steps = len(candidates) if T is None else T
    if steps > len(candidates):
        raise PlanningError(
            f"{robot.id}: T = {T} trajectories need at least as many candidate pairs; "
            f"n_candidates is {len(candidates)}"
        )
    for k in range(steps):
        step = greedy_step(robot, params, b, candidates, remaining, index=k)
        if T is None and demos and current - step.mismatch < params.stop_epsilon:
            break
        demos.append(step.demo)
        remaining.remove(step.candidate)
        b, current = step.belief, step.mismatch
    return demos


def plan_exhaustive(
    robot: Robot, params: PlannerParams, candidates: list[Pair], T: int
) -> list[Demonstration]:
    """Algorithm 4, exhaustive: the ordered choice of T distinct candidates with least mismatch.

    Trajectories depend on the belief so far, so orderings share prefixes; each prefix is
    solved once. Refused when that needs more than `params.exhaustive_max_solves` solves.
    """
    K = len(candidates)
    solves = sum(int(np.prod(range(K - t + 1, K + 1))) for t in range(1, T + 1))
    if T > K or solves > params.exhaustive_max_solves:
        raise PlanningError(
            f"{robot.id}: exhaustive search over {K} candidates for T = {T} needs {solves} "
            f"solves (limit exhaustive_max_solves = {params.exhaustive_max_solves}); use "
            "selection = 'greedy' or fewer candidates"
        )
    model = belief_model(params)
    truth = reachability(robot).reachable
    memo: dict[tuple[int, ...], tuple[list[Demonstration], FloatArray]] = {
        (): ([], model.initial(robot.grid))
    }

    def extend(prefix: tuple[int, ...]) -> tuple[list[Demonstration], FloatArray]:
        if prefix not in memo:
            demos, b = extend(prefix[:-1])
            start, target = candidates[prefix[-1]]
            d = plan_trajectory(
                robot,
                params,
                start=start,
                target=target,
                belief=b,
                condition="belief",
                index=len(prefix) - 1,
            )
            memo[prefix] = ([*demos, d], model.update(b, robot.grid, d.ee_path))
        return memo[prefix]

    best = min(
        itertools.permutations(range(K), T), key=lambda order: mismatch(extend(order)[1], truth)
    )
    return extend(best)[0]


@dataclass(frozen=True)
class PriorScore:
    """A candidate pair as the paper's static sees it (Algorithm 4 with the belief frozen).

    Attributes:
        candidate: index of the pair in the candidate list.
        mismatch: sum |b' - f|, b' the prior updated with the trajectory alone.
        demo: the pair's trajectory, optimised against the prior.
    """

    candidate: int
    mismatch: float
    demo: Demonstration


def prior_scores(robot: Robot, params: PlannerParams, candidates: list[Pair]) -> list[PriorScore]:
    """Every candidate scored against the prior, best (least mismatch) first; ties keep the
    candidates' order."""
    model = belief_model(params)
    prior = model.initial(robot.grid)
    truth = reachability(robot).reachable
    scores = []
    for i, (start, target) in enumerate(candidates):
        d = plan_trajectory(
            robot, params, start=start, target=target, belief=None, condition="static"
        )
        scores.append(PriorScore(i, mismatch(model.update(prior, robot.grid, d.ee_path), truth), d))
    return sorted(scores, key=lambda s: (s.mismatch, s.candidate))


def plan_static(
    robot: Robot, params: PlannerParams, candidates: list[Pair], T: int
) -> list[Demonstration]:
    """The paper's static: with b_t frozen at b_0 a pair's score never changes with t, so the
    greedy steps of Algorithm 4 take the T best pairs under the prior, in that order."""
    if len(candidates) < T:
        raise PlanningError(
            f"{robot.id}: T = {T} trajectories need at least as many candidate pairs; "
            f"n_candidates is {len(candidates)}"
        )
    best = prior_scores(robot, params, candidates)[:T]
    return [replace(s.demo, index=k) for k, s in enumerate(best)]


def covered_cells(robot: Robot, params: PlannerParams, paths: list[FloatArray]) -> BoolArray:
    """The cells a traversal counts as reached: those the planner's belief model, from any
    prior, believes reachable after watching `paths` alone, i.e. whose centre lies closer than
    sqrt(ln 2 / gamma) cells (1.18 at gamma = 0.5: the cell the hand crossed and its four
    neighbours) to a hand path, where exp(-gamma d^2) > 1/2."""
    radius2 = math.log(2.0) / params.gamma
    covered = np.zeros(robot.grid.shape, dtype=bool)
    for path in paths:
        covered |= squared_distance_to_path(robot.grid, path) < radius2
    return covered


def plan_random(
    robot: Robot,
    params: PlannerParams,
    T: int,
    seed: int,
    waypoints: RandomWaypoints = "uniform",
) -> list[Demonstration]:
    """The random baseline: the hand visits T reachable cells in turn.

    `uniform`: the T cells drawn uniformly at once. `traversal` (the paper's "unreached
    waypoints"): each next cell drawn uniformly among the reachable cells not yet covered
    (`covered_cells`) by the hand paths so far; among all reachable cells once none is left.
    """
    rng = np.random.default_rng(seed)
    truth = reachability(robot)
    cells = robot.grid.centres()[truth.reachable]
    picks: list[int] = []
    if waypoints == "uniform":
        picks = [int(i) for i in rng.choice(len(cells), size=T, replace=len(cells) < T)]
    demos: list[Demonstration] = []
    start = robot.neutral
    for k in range(T):
        if waypoints == "traversal":
            covered = covered_cells(robot, params, [d.ee_path for d in demos])[truth.reachable]
            pool = np.flatnonzero(~covered) if not covered.all() else np.arange(len(cells))
            picks.append(int(pool[rng.integers(len(pool))]))
        d = plan_trajectory(
            robot,
            params,
            start=start,
            target=cells[picks[k]],
            belief=None,
            condition="random",
            index=k,
            expressive=False,
        )
        demos.append(d)
        start = d.q[-1]
    return demos


def plan_sequence(
    robot: Robot,
    condition: Condition,
    T: int,
    *,
    params: PlannerParams,
    seed: int = 0,
    belief_sequence: DemonstrationSequence | None = None,
    baselines: Baselines = DEFAULT_BASELINES,
) -> DemonstrationSequence:
    """The T demonstrations of `condition` for `robot`; deterministic for a given seed.

    `baselines` says how static and random are planned (`app.core.planning.baselines`). With
    `static_pairs = "shared"` static takes belief's (start, target) pairs: pass the belief
    sequence of the same robot, T and seed if it is at hand, to save planning it again (it is
    not used otherwise).
    """
    if T < 1:
        raise PlanningError(f"T must be at least 1, got {T}")
    shared = baselines.static_pairs == "shared"
    if condition == "random":
        demos = plan_random(robot, params, T, seed, baselines.random)
    elif condition == "static" and not shared:
        demos = plan_static(robot, params, candidate_pairs(robot, params, seed), T)
    elif condition == "static" and belief_sequence is not None:
        if (
            belief_sequence.robot_id,
            belief_sequence.condition,
            len(belief_sequence.demos),
            belief_sequence.seed,
        ) != (robot.id, "belief", T, seed):
            raise PlanningError(
                "belief_sequence must be the belief sequence of this robot, T, seed"
            )
        pairs = [(d.start, d.target) for d in belief_sequence.demos]
        demos = plan_given_pairs(robot, params, pairs, "static")
    elif condition in ("belief", "static"):
        candidates = candidate_pairs(robot, params, seed)
        if params.selection == "exhaustive":
            chosen = plan_exhaustive(robot, params, candidates, T)
        else:
            chosen = plan_greedy(robot, params, candidates, T)
        if condition == "belief":
            demos = chosen
        else:
            pairs = [(d.start, d.target) for d in chosen]
            demos = plan_given_pairs(robot, params, pairs, "static")
    else:
        raise PlanningError(f"unknown condition {condition!r}; choose belief, static or random")
    return scored_sequence(robot, condition, seed, params, demos, baselines)


def plan_until_converged(
    robot: Robot, *, params: PlannerParams, seed: int = 0
) -> DemonstrationSequence:
    """Algorithm 3: belief trajectories until the mismatch stops improving by epsilon."""
    demos = plan_greedy(robot, params, candidate_pairs(robot, params, seed), None)
    return scored_sequence(robot, "belief", seed, params, demos)
