"""Sequence planners (Algorithms 2-4), the baselines, and the cache."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from app.core.errors import PlanningError
from app.core.planning import cache as cache_module
from app.core.planning.baselines import Baselines
from app.core.planning.cache import SequenceCache, sequence_key
from app.core.planning.params import PlannerParams, load_planner_params
from app.core.planning.sequence import (
    DemonstrationSequence,
    candidate_pairs,
    covered_cells,
    plan_exhaustive,
    plan_greedy,
    plan_random,
    plan_sequence,
    plan_until_converged,
    prior_scores,
)
from app.core.robots.model import load_robot
from app.core.robots.truth import reachability


def _small(robot_id: str = "robot_b", **update: object) -> PlannerParams:
    """Few candidates and coarse trajectories: the algorithms' logic, at a fraction of the cost."""
    return load_planner_params(robot_id).model_copy(update={"n_candidates": 3, "N": 25, **update})


SHARED = Baselines(static_pairs="shared")
UNIFORM = Baselines(random="uniform")


def test_seeds_reproduce_and_differ() -> None:
    robot = load_robot("robot_b")
    shipped = load_planner_params("robot_b")
    a = plan_sequence(robot, "random", 3, seed=4, params=shipped)
    b = plan_sequence(robot, "random", 3, seed=4, params=shipped)
    c = plan_sequence(robot, "random", 3, seed=5, params=shipped)
    for x, y in zip(a.demos, b.demos, strict=True):
        np.testing.assert_array_equal(x.q, y.q)
    assert not np.allclose(a.demos[0].target, c.demos[0].target)
    p = _small()
    s1 = plan_sequence(robot, "belief", 2, seed=1, params=p)
    s2 = plan_sequence(robot, "belief", 2, seed=1, params=p)
    np.testing.assert_array_equal(s1.demos[1].q, s2.demos[1].q)
    assert s1.iou == s2.iou


def test_random_baseline_stays_inside_the_reachable_workspace() -> None:
    robot = load_robot("robot_a")
    truth = reachability(robot).reachable
    seq = plan_sequence(robot, "random", 4, seed=0, params=load_planner_params("robot_a"))
    for k, d in enumerate(seq.demos):
        assert robot.chain.within_limits(d.q).all()
        rc, inside = robot.grid.cell_index(d.ee_path)
        assert inside.all()
        # every configuration within limits is reachable by definition; the cell test can only
        # differ on the boundary, where a cell centre lies just outside the region
        assert truth[rc[:, 0], rc[:, 1]].mean() > 0.97
        rt, _ = robot.grid.cell_index(d.target[None])
        assert truth[rt[0, 0], rt[0, 1]]
        if k:  # each move starts where the previous one ended
            np.testing.assert_array_equal(d.start, seq.demos[k - 1].q[-1])
        assert d.params["alpha_used"] == 0.0


def test_shared_static_uses_the_belief_pairs_with_a_frozen_belief() -> None:
    robot = load_robot("robot_b")
    p = _small()
    belief = plan_sequence(robot, "belief", 2, seed=0, params=p)
    static = plan_sequence(robot, "static", 2, seed=0, params=p, baselines=SHARED)
    reused = plan_sequence(
        robot, "static", 2, seed=0, params=p, belief_sequence=belief, baselines=SHARED
    )
    for b, s, r in zip(belief.demos, static.demos, reused.demos, strict=True):
        np.testing.assert_array_equal(b.start, s.start)
        np.testing.assert_array_equal(b.target, s.target)
        np.testing.assert_array_equal(s.q, r.q)
        assert s.condition == "static"
    # the second static trajectory ignores the first; the belief one does not
    assert not np.allclose(belief.demos[1].q, static.demos[1].q)
    assert static.baseline == {"static_pairs": "shared"} and belief.baseline == {}


def _candidate(pairs: list[tuple[np.ndarray, np.ndarray]], target: np.ndarray) -> int:
    return next(i for i, (_, t) in enumerate(pairs) if np.array_equal(t, target))


def test_static_shows_the_best_pairs_under_the_prior_once_each() -> None:
    robot = load_robot("robot_b")
    # six candidates: enough for belief's updated belief to rank them otherwise than the prior
    p = _small(n_candidates=6)
    pairs = candidate_pairs(robot, p, seed=0)
    scores = prior_scores(robot, p, pairs)
    assert [s.mismatch for s in scores] == sorted(s.mismatch for s in scores)
    static = plan_sequence(robot, "static", 4, seed=0, params=p)
    chosen = [_candidate(pairs, d.target) for d in static.demos]
    assert chosen == [s.candidate for s in scores[:4]]
    assert len(set(chosen)) == 4
    for k, (d, s) in enumerate(zip(static.demos, scores, strict=False)):
        # each is the pair's trajectory against the prior, whatever was shown before it
        np.testing.assert_array_equal(d.q, s.demo.q)
        np.testing.assert_array_equal(d.start, pairs[s.candidate][0])
        assert (d.index, d.condition) == (k, "static")
    assert static.baseline == {"static_pairs": "own"}
    # a shorter sequence is the longer one's start (what analysis.simulate relies on)
    two = plan_sequence(robot, "static", 2, seed=0, params=p)
    assert [_candidate(pairs, d.target) for d in two.demos] == chosen[:2]
    # belief's first step plans against the prior too, so it starts with static's best pair;
    # later, its updated belief prefers pairs that show something new
    belief = plan_sequence(robot, "belief", 4, seed=0, params=p)
    believed = [_candidate(pairs, d.target) for d in belief.demos]
    assert believed[0] == chosen[0]
    assert believed != chosen
    with pytest.raises(PlanningError, match="candidate pairs"):
        plan_sequence(robot, "static", 7, seed=0, params=p)


def test_traversal_goes_where_the_hand_has_not_been() -> None:
    robot = load_robot("robot_a")
    p = load_planner_params("robot_a")
    truth = reachability(robot).reachable
    demos = plan_random(robot, p, 6, seed=3, waypoints="traversal")
    for k, d in enumerate(demos):
        covered = covered_cells(robot, p, [e.ee_path for e in demos[:k]])
        assert not (covered | ~truth).all()  # some reachable cell is still uncovered
        (rc,), _ = robot.grid.cell_index(d.target[None])
        assert truth[rc[0], rc[1]] and not covered[rc[0], rc[1]], k
        if k:
            np.testing.assert_array_equal(d.start, demos[k - 1].q[-1])
        assert d.params["alpha_used"] == 0.0
    again = plan_random(robot, p, 6, seed=3, waypoints="traversal")
    for x, y in zip(demos, again, strict=True):
        np.testing.assert_array_equal(x.q, y.q)
    other = plan_random(robot, p, 2, seed=4, waypoints="traversal")
    assert not np.allclose(other[0].target, demos[0].target)
    # covered: the cells the hand crossed and, at gamma = 0.5, their four neighbours
    (rc,), _ = robot.grid.cell_index(demos[0].target[None])
    one = covered_cells(robot, p, [demos[0].target[None]])
    r, c = int(rc[0]), int(rc[1])
    assert one[r, c] and one.sum() <= 5 and not one[r + 1, c + 1]


def test_traversal_falls_back_to_every_cell_once_all_are_covered() -> None:
    robot = load_robot("robot_b")
    # a huge reach: the first path covers the whole workspace
    p = load_planner_params("robot_b").model_copy(update={"gamma": 1e-6, "N": 25})
    demos = plan_random(robot, p, 2, seed=0, waypoints="traversal")
    assert covered_cells(robot, p, [demos[0].ee_path]).all()
    assert len(demos) == 2 and demos[1].constraints_ok


def test_uniform_random_is_drawn_as_before() -> None:
    robot = load_robot("robot_b")
    p = _small()
    seq = plan_sequence(robot, "random", 3, seed=2, params=p, baselines=UNIFORM)
    rng = np.random.default_rng(2)
    cells = robot.grid.centres()[reachability(robot).reachable]
    picks = rng.choice(len(cells), size=3, replace=False)
    np.testing.assert_array_equal([d.target for d in seq.demos], cells[picks])
    assert seq.baseline == {"random": "uniform"}


def test_greedy_mismatch_decreases_and_exhaustive_is_no_worse() -> None:
    robot = load_robot("robot_b")
    p = _small()
    candidates = candidate_pairs(robot, p, seed=0)
    greedy = plan_sequence(robot, "belief", 2, seed=0, params=p)
    assert greedy.mismatch[1] < greedy.mismatch[0]
    exhaustive = plan_exhaustive(robot, p, candidates, 2)
    ex_params = p.model_copy(update={"selection": "exhaustive"})
    ex_seq = plan_sequence(robot, "belief", 2, seed=0, params=ex_params)
    assert len(exhaustive) == 2
    assert ex_seq.mismatch[-1] <= greedy.mismatch[-1] + 1e-9


def test_exhaustive_refuses_large_searches() -> None:
    robot = load_robot("robot_b")
    p = _small(exhaustive_max_solves=5)
    with pytest.raises(PlanningError, match="exhaustive_max_solves"):
        plan_exhaustive(robot, p, candidate_pairs(robot, p, seed=0), 2)


def test_algorithm_3_stop_rule() -> None:
    robot = load_robot("robot_b")
    all_of_them = plan_until_converged(robot, params=_small(stop_epsilon=0.0))
    assert len(all_of_them.demos) == 3
    one = plan_until_converged(robot, params=_small(stop_epsilon=1e9))
    assert len(one.demos) == 1


def test_too_few_candidates_for_the_length() -> None:
    robot = load_robot("robot_b")
    p = _small()
    with pytest.raises(PlanningError, match="candidate pairs"):
        plan_greedy(robot, p, candidate_pairs(robot, p, seed=0), 4)
    with pytest.raises(PlanningError, match="at least 1"):
        plan_sequence(robot, "belief", 0, params=p)
    with pytest.raises(PlanningError, match="unknown condition"):
        plan_sequence(robot, "wild", 1, params=p)  # type: ignore[arg-type]


def test_demonstrations_carry_what_a_viewer_and_an_analysis_need() -> None:
    robot = load_robot("robot_a")
    seq = plan_sequence(robot, "random", 2, seed=0, params=load_planner_params("robot_a"))
    d = seq.demos[1]
    assert (d.robot_id, d.condition, d.index) == ("robot_a", "random", 1)
    assert d.joint_names == robot.chain.joint_names
    assert d.code_version and d.params and d.solve_seconds > 0 and d.constraints_ok
    again = DemonstrationSequence.from_dict(json.loads(json.dumps(seq.to_dict())))
    np.testing.assert_array_equal(again.demos[1].q, d.q)
    assert again.demos[1].joint_names == d.joint_names


def test_cache_plans_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = load_robot("robot_b")
    cache = SequenceCache(tmp_path)
    p = _small()
    first = cache.get(robot, "random", 2, seed=7, params=p)
    assert cache.contains(robot, "random", 2, seed=7, params=p)

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("re-planned a cached sequence")

    monkeypatch.setattr(cache_module, "plan_sequence", refuse)
    second = cache.get(robot, "random", 2, seed=7, params=p)
    np.testing.assert_array_equal(first.demos[1].q, second.demos[1].q)
    # a different parameter set is a different key
    assert not cache.contains(robot, "random", 2, seed=7, params=_small(duration=9.0))


def test_the_cache_keeps_the_baselines_variants_apart(tmp_path: Path) -> None:
    robot = load_robot("robot_b")
    p = _small()
    own, shared = Baselines(), SHARED
    key = {
        (c, b): sequence_key(robot, c, 2, 0, p, b)
        for c in ("belief", "static", "random")
        for b in (own, shared, UNIFORM)
    }
    # each condition's key has its own setting only
    assert key["static", own] != key["static", shared]
    assert key["static", own] == key["static", UNIFORM]
    assert key["random", own] != key["random", UNIFORM]
    assert key["random", own] == key["random", shared]
    assert len({key["belief", b] for b in (own, shared, UNIFORM)}) == 1
    cache = SequenceCache(tmp_path)
    first = cache.get(robot, "static", 2, 0, p, shared)
    assert not cache.contains(robot, "static", 2, 0, p, own)
    assert cache.contains(robot, "belief", 2, 0, p)  # shared static was planned from it
    second = cache.get(robot, "static", 2, 0, p, own)
    assert cache.path(robot, "static", 2, 0, p, own) != cache.path(robot, "static", 2, 0, p, shared)
    assert (first.baseline, second.baseline) == (
        {"static_pairs": "shared"},
        {"static_pairs": "own"},
    )
    assert cache.get(robot, "static", 2, 0, p, shared).baseline == {"static_pairs": "shared"}


def test_cache_replans_a_corrupt_file(tmp_path: Path) -> None:
    robot = load_robot("robot_b")
    cache = SequenceCache(tmp_path)
    p = _small()
    cache.get(robot, "random", 1, seed=0, params=p)
    path = cache.path(robot, "random", 1, 0, p)
    path.write_text("{not json")
    again = cache.get(robot, "random", 1, seed=0, params=p)
    assert len(again.demos) == 1
    assert json.loads(gzip.decompress(path.read_bytes()))["robot_id"] == "robot_b"
