"""The statistics equal scipy's on a fixed data set; Holm's correction equals a hand computation;
degenerate groups give a reason, not a NaN or a warning."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from app.results.stats import holm, kruskal_wallis, pairwise_mann_whitney, pearson, summarise

# Estimate IoUs of 8 / 7 / 6 participants, with ties, like a small study's cells.
GROUPS = {
    "belief": [0.62, 0.71, 0.55, 0.80, 0.66, 0.71, 0.59, 0.74],
    "static": [0.31, 0.42, 0.28, 0.35, 0.47, 0.31, 0.39],
    "random": [0.44, 0.58, 0.51, 0.36, 0.62, 0.49],
}
REWARD = [2, 2, 0, 2, 2, 2, 0, 2, 0, 2, 0, 0, 2, 0, 0, 2, 2, 0, 2, 0, 2]


def test_summary_is_mean_sample_sd_and_se() -> None:
    s = summarise(GROUPS["belief"])
    x = np.array(GROUPS["belief"])
    assert s.n == 8
    assert s.mean == pytest.approx(x.mean())
    assert s.sd == pytest.approx(x.std(ddof=1))
    assert s.se == pytest.approx(x.std(ddof=1) / math.sqrt(8))
    one = summarise([3.0])
    assert (one.n, one.mean, one.sd, one.se) == (1, 3.0, None, None)
    assert summarise([]).mean is None


def test_kruskal_wallis_equals_scipy() -> None:
    res = kruskal_wallis(GROUPS)
    ref = stats.kruskal(*GROUPS.values())
    assert res.statistic == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert res.df == 2
    assert dict(res.n) == {"belief": 8, "static": 7, "random": 6}
    assert res.p is not None and res.p < 0.001


def test_pairwise_mann_whitney_equals_scipy_with_holm() -> None:
    pairs = pairwise_mann_whitney(GROUPS)
    assert [(p.a, p.b) for p in pairs] == [
        ("belief", "static"),
        ("belief", "random"),
        ("static", "random"),
    ]
    raw = []
    for p in pairs:
        ref = stats.mannwhitneyu(GROUPS[p.a], GROUPS[p.b], alternative="two-sided")
        assert p.statistic == pytest.approx(ref.statistic)
        assert p.p == pytest.approx(ref.pvalue, rel=1e-12)
        assert (p.n_a, p.n_b) == (len(GROUPS[p.a]), len(GROUPS[p.b]))
        raw.append(ref.pvalue)
    assert [p.p_holm for p in pairs] == pytest.approx(holm(raw))


def test_holm_equals_a_hand_computation() -> None:
    # Sorted: .005 (x4 = .02), .01 (x3 = .03), .03 (x2 = .06), .04 (x1 = .04 -> kept at .06).
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    # Capped at 1, and the running maximum keeps the order.
    assert holm([0.5, 0.6]) == pytest.approx([1.0, 1.0])
    assert holm([0.2]) == pytest.approx([0.2])
    assert holm([]) == []


def test_pearson_equals_scipy() -> None:
    iou = [v for g in GROUPS.values() for v in g]
    res = pearson(iou, REWARD)
    ref = stats.pearsonr(iou, REWARD)
    assert res.n == 21
    assert res.r == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)


def test_degenerate_data_give_a_reason_instead_of_a_number() -> None:
    assert kruskal_wallis({"belief": [1.0, 2.0], "static": []}).note
    same = kruskal_wallis({"a": [2.0, 2.0], "b": [2.0, 2.0]})
    assert same.statistic is None and "same" in same.note
    pairs = pairwise_mann_whitney({"a": [1.0, 2.0], "b": [], "c": [3.0, 4.0]})
    assert [p.p is None for p in pairs] == [True, False, True]
    assert pairs[1].p_holm == pytest.approx(pairs[1].p)  # only one test to correct for
    flat = pearson([0.1, 0.2, 0.3], [2.0, 2.0, 2.0])
    assert flat.r is None and "constant" in flat.note
    assert pearson([0.1, 0.2], [0.0, 2.0]).note
    with pytest.raises(ValueError, match="differ in length"):
        pearson([0.1], [1.0, 2.0])
