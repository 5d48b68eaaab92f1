"""The "all robots" test: a linear mixed model with a random intercept per participant.

Every participant rates and estimates every robot, each robot under one condition, so the
observations of one person are not independent. Pooling them into a Kruskal-Wallis test would
count each person up to once per robot as if they were different people. Instead, per measure:

    value ~ condition + robot + (1 | participant)

fitted by maximum likelihood. The condition effect is tested by the likelihood-ratio test
against the model without it (chi-square, df = conditions - 1); each pair of conditions by the
Wald z-test of its difference in the full model, Holm-corrected over the pairs. The robot term
absorbs that robots differ in how hard they are. With one robot the term is dropped.

The fit is the random-intercept model's profiled likelihood, in closed form per group: with
V_i = sigma^2 (I + gamma 11') for participant i's n_i values, V_i^-1 and log|V_i| need only
n_i, so for a given gamma the fixed effects, the residual variance and the likelihood come
from the participants' sums in one pass, and the one remaining parameter gamma (the
between-person variance over the residual one) is found by a 1-D search. It gives the same
maximum as statsmodels' MixedLM (tests/results/test_mixed.py compares them) for a small part of
its time, which matters for `analysis.power`: it fits the model hundreds of times.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from app.results.stats import GroupTest, PairResult, holm

FloatArray = npt.NDArray[np.float64]
METHOD_TEXT = (
    "linear mixed model: condition + robot, random intercept per participant; "
    "likelihood-ratio test of condition; Wald z for pairs (Holm)"
)
"""What the figures and tables say the "all robots" test is."""


@dataclass(frozen=True)
class Observed:
    """One participant x robot value of a measure."""

    participant: str
    robot: str
    condition: str
    value: float


def _dummies(labels: Sequence[str], levels: Sequence[str]) -> FloatArray:
    """Treatment coding: one column per level but the first."""
    return np.array([[float(x == lv) for lv in levels[1:]] for x in labels], dtype=np.float64)


@dataclass(frozen=True)
class Fit:
    """The maximum-likelihood fit of `y ~ exog + (1 | group)`."""

    fe_params: FloatArray
    """(p,) fixed effects, in the columns' order."""
    cov_fe: FloatArray
    """(p, p) their covariance (the inverse information at the maximum)."""
    scale: float
    """The residual variance sigma^2."""
    gamma: float
    """The between-person variance over the residual one (0 at the boundary)."""
    llf: float
    """The log-likelihood at the maximum."""


_LOG_GAMMA = np.linspace(math.log(1e-8), math.log(1e10), 73)
"""Where the search for gamma starts: a log grid wide enough for a between-person variance
from a billionth of the residual one up to the boundary of no residual variance left (there
the likelihood grows without bound and `_degenerate` refuses the test)."""


def _fit(y: FloatArray, exog: FloatArray, groups: Sequence[str]) -> Fit:
    """The ML fit of the random-intercept model (module docstring).

    Raises:
        np.linalg.LinAlgError: the fixed effects are not identified (collinear columns).
    """
    _, g = np.unique(np.asarray(groups), return_inverse=True)
    n_groups = int(g.max()) + 1
    n_obs = len(y)
    size = np.bincount(g, minlength=n_groups).astype(np.float64)
    sums = np.zeros((n_groups, exog.shape[1]))
    np.add.at(sums, g, exog)
    y_sums = np.bincount(g, weights=y, minlength=n_groups)
    xx, xy, yy = exog.T @ exog, exog.T @ y, float(y @ y)
    outer = np.einsum("gi,gj->gij", sums, sums)
    cross = sums * y_sums[:, None]

    def solve(gamma: float) -> tuple[FloatArray, FloatArray, float]:
        # V_i^-1 = (I - c_i 11') / sigma^2 with c_i = gamma / (1 + n_i gamma).
        c = gamma / (1.0 + size * gamma)
        a = xx - np.einsum("g,gij->ij", c, outer)
        b = xy - c @ cross
        beta = np.linalg.solve(a, b)
        rss = yy - float(c @ (y_sums * y_sums)) - float(b @ beta)
        return a, beta, rss

    def deviance(log_gamma: float) -> float:
        """-log-likelihood, profiled over beta and sigma^2, up to a constant."""
        gamma = math.exp(log_gamma)
        rss = solve(gamma)[2]
        if not rss > 0:
            return math.inf
        return 0.5 * n_obs * math.log(rss / n_obs) + 0.5 * float(np.log1p(size * gamma).sum())

    if size.max() <= 1:
        # One value per person (a one-robot study): the between-person and the residual
        # variance are one variance, the likelihood is flat in gamma, and a search would
        # wander to gamma -> infinity and read as "no residual variance". The model is OLS.
        a, beta, rss = solve(0.0)
        scale = max(rss, 0.0) / n_obs
        llf = (
            -0.5 * n_obs * (math.log(2 * math.pi) + 1 + math.log(scale)) if scale > 0 else math.inf
        )
        return Fit(beta, scale * np.linalg.inv(a), scale, 0.0, llf)
    values = [deviance(v) for v in _LOG_GAMMA]
    k = int(np.argmin(values))
    lo, hi = _LOG_GAMMA[max(k - 1, 0)], _LOG_GAMMA[min(k + 1, len(_LOG_GAMMA) - 1)]
    from scipy import optimize  # on use: scipy's import slows the server's start

    best = optimize.minimize_scalar(
        deviance, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}
    )
    gamma, best_value = math.exp(float(best.x)), float(best.fun)
    rss_zero = solve(0.0)[2]
    if rss_zero > 0 and 0.5 * n_obs * math.log(rss_zero / n_obs) <= min(best_value, values[k]):
        gamma = 0.0  # no between-person variance: the model is ordinary least squares
    elif values[k] < best_value:
        gamma = math.exp(float(_LOG_GAMMA[k]))
    a, beta, rss = solve(gamma)
    scale = max(rss, 0.0) / n_obs
    llf = -0.5 * n_obs * (math.log(2 * math.pi) + 1 + math.log(scale)) if scale > 0 else math.inf
    llf -= 0.5 * float(np.log1p(size * gamma).sum())
    return Fit(beta, scale * np.linalg.inv(a), scale, gamma, llf)


DEGENERATE = "degenerate fit"
"""How the note of a test refused for a degenerate fit starts (the results page warns of it)."""


def _degenerate(y: FloatArray, *fits: Fit) -> str:
    """Why a fit's likelihood-ratio test would mean nothing, or "".

    No residual variance left (each person's values the same on every robot, or the fixed
    effects explain them exactly) is the boundary where the likelihood grows without bound:
    both fits then reach about the same huge value and the test reads "LR 0, p 1.000" (or 0 the
    other way round), as if it were a real result.
    """
    tiny = 1e-8 * float(np.var(y))
    for fit in fits:
        if not fit.scale > tiny:
            return "no residual variance left (the values do not vary within participants)"
    return ""


def mixed_tests(
    observed: Sequence[Observed], conditions: Sequence[str]
) -> tuple[GroupTest, list[PairResult]]:
    """The condition test and the pairs of conditions (in the order given) for one measure."""
    present = [c for c in conditions if any(o.condition == c for o in observed)]
    n = {c: sum(1 for o in observed if o.condition == c) for c in present}
    people = sorted({o.participant for o in observed})
    df = max(0, len(present) - 1)

    def refused(note: str) -> tuple[GroupTest, list[PairResult]]:
        test = GroupTest(tuple(present), n, None, df, None, note, "mixedlm", len(people))
        pairs = [
            PairResult(a, b, n.get(a, 0), n.get(b, 0), None, None, None, note, "mixedlm")
            for a, b in itertools.combinations(conditions, 2)
        ]
        return test, pairs

    if len(present) < 2:
        return refused("needs at least two conditions with data")
    robots = sorted({o.robot for o in observed})
    y = np.array([o.value for o in observed], dtype=np.float64)
    n_params = len(present) + max(0, len(robots) - 1)
    if len(people) < 3 or len(y) < n_params + 3:
        return refused("too few observations for the mixed model")
    if np.ptp(y) == 0:
        return refused("every value is the same")
    ones = np.ones((len(y), 1))
    cond = _dummies([o.condition for o in observed], present)
    rob = _dummies([o.robot for o in observed], robots)
    full_x = np.hstack([ones, cond, rob])
    reduced_x = np.hstack([ones, rob])
    groups = [o.participant for o in observed]
    try:
        full = _fit(y, full_x, groups)
        reduced = _fit(y, reduced_x, groups)
        llf_full, llf_reduced = full.llf, reduced.llf
        beta, cov = full.fe_params, full.cov_fe
    except (np.linalg.LinAlgError, ValueError) as exc:
        return refused(f"the mixed model could not be fitted ({exc})")
    if why := _degenerate(y, full, reduced):
        return refused(f"{DEGENERATE}: {why}; no test")
    if not (math.isfinite(llf_full) and math.isfinite(llf_reduced)):
        return refused("the mixed model could not be fitted")
    from scipy import stats  # on use, as in `_fit`

    lr = max(0.0, 2.0 * (llf_full - llf_reduced))
    test = GroupTest(
        tuple(present), n, lr, df, float(stats.chi2.sf(lr, df)), "", "mixedlm", len(people)
    )
    raw: list[tuple[str, str, float | None, float | None, str]] = []
    for a, b in itertools.combinations(conditions, 2):
        if a not in present or b not in present:
            raw.append((a, b, None, None, "a group has no data"))
            continue
        contrast = np.zeros(len(beta))
        # Column k (k >= 1) is condition present[k] against present[0].
        for level, sign in ((b, 1.0), (a, -1.0)):
            k = present.index(level)
            if k > 0:
                contrast[k] += sign
        var = float(contrast @ cov @ contrast)
        if not var > 0 or not math.isfinite(var):
            raw.append((a, b, None, None, "the difference has no variance"))
            continue
        z = float(contrast @ beta) / math.sqrt(var)
        raw.append((a, b, z, float(2 * stats.norm.sf(abs(z))), ""))
    adjusted = iter(holm([r[3] for r in raw if r[3] is not None]))
    pairs = [
        PairResult(
            a,
            b,
            n.get(a, 0),
            n.get(b, 0),
            z,
            p,
            next(adjusted) if p is not None else None,
            note,
            "mixedlm",
        )
        for a, b, z, p, note in raw
    ]
    return test, pairs
