"""Choosing a robot's game table for the question the study asks (method §7).

The study's second hypothesis is that teams in the belief condition score more. A table only
tests it where the conditions' estimates disagree: on objects that people who watched belief
demonstrations judge right and the others wrong. Given simulated people's estimates per
condition, this picks the table (half of the objects reachable, each on an eligible cell, all
at least `min_distance` apart) that maximises the smaller of the favoured condition's predicted
reward gaps to the other conditions.

A person's expected team reward on a table depends only on how many of its reachable objects
they believe reachable (a) and how many of its unreachable ones (b): the human's policy reads
only their beliefs at the objects and the robot takes a uniform reachable object. So the exact
expectation `outcome_values()[a, b]` is computed once by recursion over the game (the rules of
`app.core.game.runner.expected_return`), and a table's prediction is a lookup per person.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from app.core.game.params import GameParams
from app.core.game.policies import BoltzmannHuman, UniformRobot
from app.core.game.runner import expected_return
from app.core.game.state import Layout

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int_]

MAX_COMBINATIONS = 200
"""Of each kind (reachable, unreachable), at most this many sets of objects are enumerated:
the candidate pool shrinks with the number of objects so that the tables stay enumerable."""


class TableChoiceError(ValueError):
    """No table satisfies the constraints (the message says which)."""


def outcome_values(params: GameParams) -> FloatArray:
    """E[return] of a game of `params.n_objects` objects, half reachable, for a person who
    believes a of the reachable and b of the unreachable objects reachable (binary estimate).

    Returns:
        shape (h + 1, h + 1), h = n_objects / 2, indexed [a, b].
    """
    h = params.n_objects // 2
    truth = np.array([[True] * h + [False] * h])
    layout = Layout.on_map([(0, k) for k in range(2 * h)], truth)
    robot = UniformRobot()
    out = np.zeros((h + 1, h + 1))
    for a in range(h + 1):
        for b in range(h + 1):
            believed = [k < a for k in range(h)] + [k < b for k in range(h)]
            human = BoltzmannHuman(
                belief={(0, k): float(v) for k, v in enumerate(believed)}, params=params
            )
            out[a, b] = expected_return(layout, human.probabilities, robot.probabilities, params)
    return out


@dataclass(frozen=True)
class TablePrediction:
    """A table and what the simulated people of each condition are predicted to score on it.

    Attributes:
        cells: the objects' cells as flat indices of the robot's grid, reachable ones first, (n,).
        reward: per condition, the mean over its simulated people of their expected reward.
        reward_sd: per condition, the spread (sd) of that expected reward across people.
        gaps: per other condition, the favoured condition's reward minus that condition's.
        best: the expected reward of a person who knows the robot's reach.
    """

    cells: tuple[int, ...]
    reward: Mapping[str, float]
    reward_sd: Mapping[str, float]
    gaps: Mapping[str, float]
    best: float

    @property
    def objective(self) -> float:
        """The smallest of the gaps: what the choice maximises."""
        return min(self.gaps.values())


def predict(
    cells: npt.ArrayLike,
    truth: BoolArray,
    estimates: Mapping[str, BoolArray],
    params: GameParams,
    favoured: str = "belief",
) -> TablePrediction:
    """The prediction for one table.

    Args:
        cells: the objects' flat cell indices (n,), half of them reachable.
        truth: the robot's reachable cells (rows, cols).
        estimates: per condition, each simulated person's estimate (people, rows, cols).
        params: the game.
        favoured: the condition whose gaps to the others are reported.
    """
    flat = np.asarray(cells, dtype=np.int_).ravel()
    reach = truth.ravel()[flat]
    h = params.n_objects // 2
    if len(flat) != params.n_objects or int(reach.sum()) != h:
        raise TableChoiceError(
            f"a table needs {params.n_objects} objects, {h} of them reachable; got {len(flat)} "
            f"with {int(reach.sum())} reachable"
        )
    order = np.concatenate([flat[reach], flat[~reach]])
    values = outcome_values(params)
    reward, sd = {}, {}
    for condition, est in estimates.items():
        e = est.reshape(len(est), -1)
        a = e[:, order[:h]].sum(axis=1)
        b = e[:, order[h:]].sum(axis=1)
        per_person = values[a, b]
        reward[condition] = float(per_person.mean())
        sd[condition] = float(per_person.std(ddof=1)) if len(per_person) > 1 else 0.0
    gaps = {c: reward[favoured] - r for c, r in reward.items() if c != favoured}
    return TablePrediction(tuple(int(c) for c in order), reward, sd, gaps, float(values[h, 0]))


def _pool(score: FloatArray, eligible: IntArray, size: int) -> IntArray:
    """The `size` eligible cells of highest score (ties: the lower index), best first."""
    order = np.lexsort((eligible, -score[eligible]))
    return eligible[order[:size]]


def _pool_size(h: int, available: int) -> int:
    size = h
    while size < available and math.comb(size + 1, h) <= MAX_COMBINATIONS:
        size += 1
    return size


def choose_table(
    truth: BoolArray,
    estimates: Mapping[str, BoolArray],
    eligible: BoolArray,
    centres: FloatArray,
    params: GameParams,
    *,
    min_distance: float,
    favoured: str = "belief",
) -> TablePrediction:
    """The table that maximises the favoured condition's smallest predicted reward gap.

    Args:
        truth: the robot's reachable cells (rows, cols).
        estimates: per condition (the favoured one and at least one other), each simulated
            person's binary estimate (people, rows, cols).
        eligible: cells an object may stand on (rows, cols): on the table, in the camera's
            view, not covered by the robot at rest.
        centres: the cells' centres on the plane (rows, cols, 2), m.
        params: the game (its `n_objects`).
        min_distance: smallest distance between two objects' centres (m).
        favoured: the condition the hypothesis favours.

    Raises:
        TableChoiceError: too few eligible cells of a kind, or none far enough apart.
    """
    if favoured not in estimates or len(estimates) < 2:
        raise TableChoiceError(f"need estimates of {favoured!r} and at least one other condition")
    h = params.n_objects // 2
    flat_truth = truth.ravel()
    ok = eligible.ravel()
    rate = {c: e.reshape(len(e), -1).mean(axis=0) for c, e in estimates.items()}
    others = np.stack([r for c, r in rate.items() if c != favoured])
    mine = rate[favoured]
    # Reachable objects: the favoured believe them reachable, the others do not; unreachable
    # objects the other way round. The worst-placed other condition decides.
    score_reach = mine - others.max(axis=0)
    score_out = others.min(axis=0) - mine
    pools = []
    for kind, score in ((flat_truth, score_reach), (~flat_truth, score_out)):
        cells = np.flatnonzero(ok & kind)
        if len(cells) < h:
            what = "reachable" if kind is flat_truth else "unreachable"
            raise TableChoiceError(
                f"{h} {what} objects need as many eligible {what} cells; there are {len(cells)}"
            )
        pools.append(_pool(score, cells, _pool_size(h, len(cells))))
    xy = centres.reshape(-1, 2)
    sets = [np.array(list(itertools.combinations(p, h)), dtype=np.int_) for p in pools]

    def spread(s: IntArray) -> BoolArray:
        if h < 2:
            return np.ones(len(s), dtype=bool)
        pts = xy[s]  # (sets, h, 2)
        d = np.linalg.norm(pts[:, :, None] - pts[:, None, :], axis=-1)
        iu = np.triu_indices(h, 1)
        return np.asarray(d[:, iu[0], iu[1]].min(axis=1) >= min_distance, dtype=bool)

    sets = [s[spread(s)] for s in sets]
    if any(len(s) == 0 for s in sets):
        raise TableChoiceError(
            f"no {h} eligible cells of a kind lie {min_distance:.3f} m apart; lower min_distance"
        )
    reach_sets, out_sets = sets
    # Objects of the two kinds must be apart too: (reach sets, out sets) pairs that are not.
    gap = np.linalg.norm(xy[reach_sets][:, None, :, None] - xy[out_sets][None, :, None, :], axis=-1)
    apart = gap.min(axis=(2, 3)) >= min_distance
    if not apart.any():
        raise TableChoiceError(
            f"no table's objects all lie {min_distance:.3f} m apart; lower min_distance"
        )
    values = outcome_values(params)
    mean = {}
    for c, e in estimates.items():
        flat = e.reshape(len(e), -1).astype(np.int_)
        a = flat[:, reach_sets].sum(axis=2)  # (people, reach sets)
        b = flat[:, out_sets].sum(axis=2)  # (people, out sets)
        mean[c] = values[a[:, :, None], b[:, None, :]].mean(axis=0)  # (reach sets, out sets)
    objective = np.min([mean[favoured] - m for c, m in mean.items() if c != favoured], axis=0)
    objective = np.where(apart, objective, -np.inf)
    i, j = np.unravel_index(int(np.argmax(objective)), objective.shape)
    cells = np.concatenate([reach_sets[i], out_sets[j]])
    return predict(cells, truth, estimates, params, favoured)
