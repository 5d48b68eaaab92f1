"""Choosing a game table for the hypothesis: the exact outcome table, and the best table."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.core.game.params import GameParams
from app.core.game.policies import BoltzmannHuman, UniformRobot
from app.core.game.runner import expected_return
from app.core.game.state import Layout
from app.core.game.tables import TableChoiceError, choose_table, outcome_values, predict

GAME = GameParams()


def test_the_outcome_table_is_the_exact_expected_return_of_any_layout() -> None:
    values = outcome_values(GAME)
    assert values.shape == (3, 3)
    # A team that knows the reach scores its best; believing everything reachable is worst
    # of the believed-reachable rows.
    assert values[2, 0] == values.max()
    rng = np.random.default_rng(4)
    truth = np.zeros((3, 4), dtype=bool)
    truth[0, :2] = True
    cells = [(0, 0), (0, 1), (2, 3), (1, 2)]
    layout = Layout.on_map(cells, truth)
    for _ in range(5):
        believed = rng.random(4) < 0.5
        human = BoltzmannHuman(
            belief=dict(zip(cells, believed.astype(float), strict=True)), params=GAME
        )
        exact = expected_return(layout, human.probabilities, UniformRobot().probabilities, GAME)
        a, b = int(believed[:2].sum()), int(believed[2:].sum())
        assert values[a, b] == pytest.approx(exact)


def _world() -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """A 6 x 6 grid, the left half reachable; belief's people know it, static's believe the
    bottom rows reachable too and the top left unreachable, random's are noisy."""
    truth = np.zeros((6, 6), dtype=bool)
    truth[:, :3] = True
    yy, xx = np.mgrid[0:6, 0:6]
    centres = np.stack([xx * 0.1, yy * 0.1], axis=-1).astype(np.float64)
    rng = np.random.default_rng(1)
    static = truth.copy()
    static[:2, :] = True
    static[4:, :3] = False
    est = {
        "belief": np.repeat(truth[None], 8, axis=0),
        "static": np.repeat(static[None], 8, axis=0),
        "random": rng.random((8, 6, 6)) < 0.5,
    }
    return truth, centres, est


def test_the_choice_is_the_best_table_over_every_table() -> None:
    truth, centres, est = _world()
    eligible = np.ones_like(truth)
    eligible[0, 5] = False
    best = choose_table(truth, est, eligible, centres, GAME, min_distance=0.15)
    flat = truth.ravel()
    reach = [int(c) for c in np.flatnonzero(flat) if eligible.ravel()[c]]
    out = [int(c) for c in np.flatnonzero(~flat) if eligible.ravel()[c]]
    xy = centres.reshape(-1, 2)

    def apart(cells: tuple[int, ...]) -> bool:
        return all(
            np.linalg.norm(xy[i] - xy[j]) >= 0.15 for i, j in itertools.combinations(cells, 2)
        )

    brute = max(
        predict(r + o, truth, est, GAME).objective
        for r in itertools.combinations(reach, 2)
        for o in itertools.combinations(out, 2)
        if apart(r + o)
    )
    assert best.objective == pytest.approx(brute)
    assert best.objective > 0
    assert apart(best.cells)
    assert all(eligible.ravel()[c] for c in best.cells)
    assert sorted(flat[list(best.cells)]) == [False, False, True, True]
    # Static's people are wrong exactly in the bottom left and the top right: the table uses
    # those cells.
    assert best.reward["belief"] == pytest.approx(outcome_values(GAME)[2, 0])
    assert best.gaps["static"] > 0.5


def test_too_few_eligible_cells_or_too_far_apart_is_refused() -> None:
    truth, centres, est = _world()
    few = np.zeros_like(truth)
    few[0, 0] = few[3, 3] = few[4, 4] = True
    with pytest.raises(TableChoiceError, match="2 reachable objects need"):
        choose_table(truth, est, few, centres, GAME, min_distance=0.1)
    with pytest.raises(TableChoiceError, match="apart"):
        choose_table(truth, est, np.ones_like(truth), centres, GAME, min_distance=2.0)
    with pytest.raises(TableChoiceError, match="at least one other"):
        choose_table(
            truth, {"belief": est["belief"]}, np.ones_like(truth), centres, GAME, min_distance=0.1
        )
