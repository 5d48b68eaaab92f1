"""The science check's verdict: a deterministic simulated human and a belief condition that does
not beat a baseline are flagged, with figures; a spread-out, clearly better belief passes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from app.core.simulated_human.science import (
    ConditionSample,
    ScienceVerdict,
    judge,
    near_deterministic,
)


def _people(condition: str, ious: np.ndarray, reward: float, seed: int) -> ConditionSample:
    rng = np.random.default_rng(seed)
    rewards = np.clip(reward + rng.normal(0, 0.5, (len(ious), 50)), 0, 2)
    return ConditionSample(condition, np.asarray(ious, dtype=np.float64), rewards)


def _spread(mean: float, n: int = 30, seed: int = 0) -> np.ndarray:
    return np.clip(np.random.default_rng(seed).normal(mean, 0.1, n), 0, 1)


def test_near_deterministic_is_the_power_analysis_rule() -> None:
    assert near_deterministic(np.full(20, 0.5))
    assert near_deterministic(np.array([0.5] * 17 + [0.2, 0.3, 0.9]))  # 85 % the same
    assert near_deterministic(np.linspace(0.50, 0.52, 20))  # SD under 0.02
    assert not near_deterministic(_spread(0.5))


def test_a_deterministic_human_drawing_one_map_is_flagged_with_its_figures() -> None:
    # the UR5: every person draws the same map, belief 0.511 vs static 0.495
    samples = [
        _people("belief", np.full(20, 0.511), 1.55, 1),
        _people("static", np.full(20, 0.495), 1.55, 2),
        _people("random", _spread(0.3, 20), 0.9, 3),
    ]
    v = judge("ur5", 4, samples)
    assert v.deterministic and not v.belief_beats and not v.ok
    assert [c.near_deterministic for c in v.conditions] == [True, True, False]
    iou_static = next(c for c in v.comparisons if (c.measure, c.baseline) == ("iou", "static"))
    assert not iou_static.beats and iou_static.difference == pytest.approx(0.016)
    text = "\n".join(v.warnings())
    assert "robot ur5: the simulated human is (nearly) deterministic" in text
    assert "100 % of 20 people give the same IoU" in text
    assert "python -m analysis.fit_belief" in text
    assert "belief does not beat static" in text and "0.511 vs 0.495" in text


def test_belief_within_the_noise_of_a_baseline_does_not_beat_it() -> None:
    samples = [
        _people("belief", _spread(0.55, seed=1), 1.5, 1),
        _people("static", _spread(0.52, seed=2), 1.5, 2),
        _people("random", _spread(0.30, seed=3), 0.8, 3),
    ]
    v = judge("x", 4, samples)
    assert not v.deterministic
    beats = {(c.measure, c.baseline): c.beats for c in v.comparisons}
    assert beats == {
        ("iou", "static"): False,
        ("iou", "random"): True,
        ("reward", "static"): False,
        ("reward", "random"): True,
    }
    static = next(c for c in v.comparisons if (c.measure, c.baseline) == ("iou", "static"))
    assert static.margin > 0.03  # the noise of 30 people with SD 0.1, not the floor


def test_spread_out_people_and_a_clearly_better_belief_pass() -> None:
    samples = [
        _people("belief", _spread(0.7, seed=1), 1.6, 1),
        _people("static", _spread(0.5, seed=2), 1.0, 2),
        _people("random", _spread(0.35, seed=3), 0.8, 3),
    ]
    v = judge("x", 4, samples, seconds=1.5)
    assert v.ok and v.warnings() == ()
    back = ScienceVerdict.from_json(json.loads(json.dumps(v.to_json())))
    assert back == v


def test_a_check_without_a_baseline_is_refused() -> None:
    with pytest.raises(ValueError, match="belief and a baseline"):
        judge("x", 4, [_people("belief", _spread(0.5), 1.0, 1)])
