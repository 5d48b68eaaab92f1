"""Bootstrap over participants: resample people (with all their drawings), refit, take
percentiles.

A participant's drawings are not independent of each other (the same person, a growing
history), so the unit of resampling is the participant. A replicate is a vector of
multiplicities c_p (how often participant p is drawn); its objective is sum_p c_p l_p(theta).

Refitting every replicate from scratch would cost a whole fit each. Instead each replicate
takes one Newton step from the full-data optimum theta_hat on its own objective,

    theta_b = theta_hat - (sum_p c_p H_p)^-1 (sum_p c_p g_p)

with each participant's gradient g_p and Hessian H_p at theta_hat (the one-step bootstrap;
Newton's quadratic convergence makes it agree with a full refit to O(1/P)). `tests/fitting`
checks it against full refits on a small data set.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from app.fitting.optimise import descent_step

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int_]

DEFAULT_REPLICATES = 1000
CI_LEVEL = 0.95


@dataclass(frozen=True)
class ParticipantStats:
    """Each participant's log-likelihood (or log PL) at theta, with gradient and Hessian.

    Attributes:
        values: shape (P,).
        grads: shape (P, d).
        hessians: shape (P, d, d).
    """

    values: FloatArray
    grads: FloatArray
    hessians: FloatArray


def by_participant(
    pidx: IntArray,
    n_participants: int,
    values: FloatArray,
    grads: FloatArray,
    hessians: FloatArray,
) -> ParticipantStats:
    """Sum per-drawing terms (n,), (n, d), (n, d, d) into per-participant ones."""
    v = np.bincount(pidx, weights=values, minlength=n_participants).astype(np.float64)
    g = np.zeros((n_participants, grads.shape[1]))
    h = np.zeros((n_participants, *hessians.shape[1:]))
    np.add.at(g, pidx, grads)
    np.add.at(h, pidx, hessians)
    return ParticipantStats(values=v, grads=g, hessians=h)


def resample_counts(n_participants: int, n_replicates: int, rng: np.random.Generator) -> IntArray:
    """Multiplicities of each participant in each replicate, shape (B, P), rows sum to P."""
    return rng.multinomial(
        n_participants, np.full(n_participants, 1.0 / n_participants), size=n_replicates
    )


def one_step(
    theta: FloatArray,
    stats: ParticipantStats,
    counts: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
) -> FloatArray:
    """theta_b for each replicate: one Newton step on sum_p c_p l_p from `theta`.

    Args:
        theta: the full-data optimum, (d,).
        stats: per-participant terms of the log-likelihood (to be maximised) at `theta`.
        counts: (B, P) multiplicities.
        lo, hi: bounds the steps are clipped to.

    Returns:
        (B, d).
    """
    G = counts @ stats.grads
    H = np.einsum("bp,pij->bij", counts, stats.hessians)
    out = np.empty((len(counts), len(theta)))
    for b in range(len(counts)):
        # maximising l is minimising -l
        step, _ = descent_step(-G[b], -H[b])
        out[b] = np.clip(theta + step, lo, hi)
    return out


def percentile_interval(samples: FloatArray, level: float = CI_LEVEL) -> tuple[float, float]:
    """The central `level` percentile interval of bootstrap samples (B,)."""
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(np.asarray(samples, dtype=np.float64), [a, 1.0 - a])
    return float(lo), float(hi)
