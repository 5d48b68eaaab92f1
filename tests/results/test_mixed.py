"""The "all robots" mixed model: it equals statsmodels' fits of the same model, finds a
condition effect under large between-person differences, keeps its false-positive rate where
pooling observations would not, and says why when it cannot be fitted."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import statsmodels.formula.api as smf
from scipy import stats

from app.results.mixed import Observed, _fit, mixed_tests

CONDITIONS = ("belief", "static", "random")
ROBOTS = ("robot_a", "robot_b", "pr2")


def _study(rng: np.random.Generator, n: int, effect: float, person_sd: float) -> list[Observed]:
    """n people x 3 robots, each robot under another condition (a Latin square by person)."""
    out = []
    for i in range(n):
        person = rng.normal(0, person_sd)
        for k, robot in enumerate(ROBOTS):
            cond = CONDITIONS[(i + k) % 3]
            value = person + 0.3 * k + (effect if cond == "belief" else 0.0) + rng.normal(0, 0.5)
            out.append(Observed(f"p{i}", robot, cond, float(value)))
    return out


def test_the_likelihood_ratio_equals_statsmodels_formula_fits() -> None:
    obs = _study(np.random.default_rng(3), 30, 0.6, 1.0)
    test, pairs = mixed_tests(obs, CONDITIONS)
    df = {k: [getattr(o, k) for o in obs] for k in ("participant", "robot", "condition", "value")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = smf.mixedlm(
            "value ~ C(condition) + C(robot)", df, groups=np.array(df["participant"])
        )
        reduced = smf.mixedlm("value ~ C(robot)", df, groups=np.array(df["participant"]))
        llf_full = full.fit(reml=False).llf
        llf_reduced = reduced.fit(reml=False).llf
    lr = 2 * (llf_full - llf_reduced)
    assert test.statistic == pytest.approx(lr, rel=1e-4)
    assert test.p == pytest.approx(stats.chi2.sf(lr, 2), rel=1e-3)
    assert (test.df, test.n_participants, sum(test.n.values())) == (2, 30, 90)
    assert [(p.a, p.b) for p in pairs] == [
        ("belief", "static"),
        ("belief", "random"),
        ("static", "random"),
    ]
    # belief is higher: static - belief and random - belief are negative, random vs static ~ 0.
    assert pairs[0].statistic is not None and pairs[0].statistic < -2
    assert pairs[1].statistic is not None and pairs[1].statistic < -2
    assert pairs[0].p_holm is not None and pairs[0].p_holm < 0.05
    assert pairs[2].p_holm is not None and pairs[2].p_holm > 0.05


def _missing(obs: list[Observed], rng: np.random.Generator, share: float) -> list[Observed]:
    return [o for o in obs if rng.random() > share]


@pytest.mark.parametrize(
    ("case", "person_sd", "missing"),
    [
        ("people differ", 1.0, 0.0),
        ("people alike (the boundary: no between-person variance)", 0.0, 0.0),
        ("nearly alike", 0.05, 0.0),
        ("people differ a lot, a fifth of the values missing", 3.0, 0.2),
    ],
)
def test_the_fit_equals_statsmodels_mixedlm(case: str, person_sd: float, missing: float) -> None:
    """The closed-form fit reaches statsmodels' maximum (or a higher one) with its estimates and
    their covariance, so the Wald z of every pair is statsmodels' too."""
    from statsmodels.regression.mixed_linear_model import MixedLM

    rng = np.random.default_rng(7)
    obs = _missing(_study(rng, 40, 0.4, person_sd), rng, missing)
    y = np.array([o.value for o in obs])
    x = np.column_stack(
        [np.ones(len(obs))]
        + [[float(o.condition == c) for o in obs] for c in CONDITIONS[1:]]
        + [[float(o.robot == r) for o in obs] for r in ROBOTS[1:]]
    )
    groups = [o.participant for o in obs]
    ours = _fit(y, x, groups)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = MixedLM(y, x, groups=np.array(groups)).fit(reml=False, method=["bfgs", "lbfgs"])
    assert ours.llf >= theirs.llf - 1e-7, case
    assert ours.llf == pytest.approx(theirs.llf, abs=1e-5), case
    assert ours.fe_params == pytest.approx(np.asarray(theirs.fe_params), abs=1e-4), case
    assert ours.scale == pytest.approx(theirs.scale, rel=1e-3), case
    cov = np.asarray(theirs.cov_params())[: x.shape[1], : x.shape[1]]
    # Unbalanced data couple the fixed effects to gamma a little in statsmodels' information
    # matrix; the covariance agrees to a thousandth of its largest entry.
    assert ours.cov_fe == pytest.approx(cov, abs=1e-3 * float(np.abs(cov).max())), case
    between = float(np.asarray(theirs.cov_re)[0, 0])
    assert ours.gamma * ours.scale == pytest.approx(between, abs=1e-4 * ours.scale), case


def test_one_value_per_person_is_the_ordinary_least_squares_test() -> None:
    """A one-robot study: each person one value, so the person's intercept and the residual
    are one variance; the test is the linear model's likelihood-ratio test, not "degenerate"."""
    rng = np.random.default_rng(4)
    obs = [
        Observed(f"p{i}", "ur5", CONDITIONS[i % 3], float(rng.normal() + (i % 3 == 0)))
        for i in range(30)
    ]
    test, pairs = mixed_tests(obs, CONDITIONS)
    y = np.array([o.value for o in obs])
    x = np.column_stack([np.ones(30)] + [[o.condition == c for o in obs] for c in CONDITIONS[1:]])
    rss_full = float(np.sum((y - x @ np.linalg.lstsq(x, y, rcond=None)[0]) ** 2))
    rss_reduced = float(np.sum((y - y.mean()) ** 2))
    assert test.statistic == pytest.approx(30 * np.log(rss_reduced / rss_full), rel=1e-9)
    assert test.note == "" and all(p.p is not None for p in pairs)


def test_collinear_conditions_and_robots_say_why() -> None:
    """Each robot always under the same condition: the condition is not identified apart
    from the robot."""
    rng = np.random.default_rng(2)
    obs = [
        Observed(f"p{i}", r, CONDITIONS[k], float(rng.normal()))
        for i in range(12)
        for k, r in enumerate(ROBOTS)
    ]
    test, pairs = mixed_tests(obs, CONDITIONS)
    assert test.p is None and "could not be fitted" in test.note
    assert all(p.p is None for p in pairs)


def test_no_effect_gives_few_false_positives_under_large_person_differences() -> None:
    rng = np.random.default_rng(11)
    hits = sum(
        (mixed_tests(_study(rng, 24, 0.0, 2.0), CONDITIONS)[0].p or 1.0) < 0.05 for _ in range(30)
    )
    assert hits <= 4  # about 5% of 30; a test that ignored the design would not be calibrated


def test_a_model_that_cannot_be_fitted_says_why() -> None:
    rng = np.random.default_rng(5)
    same = [Observed(f"p{i}", "robot_a", CONDITIONS[i % 3], 4.0) for i in range(9)]
    test, pairs = mixed_tests(same, CONDITIONS)
    assert test.statistic is None and test.note == "every value is the same"
    assert all(p.p is None and p.note for p in pairs)
    one = [o for o in _study(rng, 6, 0.0, 1.0) if o.condition == "belief"]
    assert mixed_tests(one, CONDITIONS)[0].note == "needs at least two conditions with data"
    few = _study(rng, 2, 0.0, 1.0)
    assert "too few" in mixed_tests(few, CONDITIONS)[0].note


def test_a_degenerate_fit_is_flagged_instead_of_a_p_value() -> None:
    """Each person's value the same on every robot leaves no residual variance: both fits reach
    the same unbounded likelihood and the test read "LR 0.00 (df 2), p 1.000"."""
    rng = np.random.default_rng(1)
    flat = []
    for i in range(15):
        value = float(rng.integers(1, 8))
        flat += [Observed(f"p{i}", r, CONDITIONS[(i + k) % 3], value) for k, r in enumerate(ROBOTS)]
    test, pairs = mixed_tests(flat, CONDITIONS)
    assert test.statistic is None and test.p is None
    assert test.note.startswith("degenerate fit: no residual variance")
    assert all(p.p is None and p.note == test.note for p in pairs)
    # A fit with noise within people is not flagged.
    noisy = _study(rng, 15, 0.0, 1.0)
    assert mixed_tests(noisy, CONDITIONS)[0].p is not None
