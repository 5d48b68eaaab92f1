"""Newton's method within bounds, for the small smooth fits of this package.

Both models have a handful of continuous parameters and exact gradients and Hessians, so
Newton steps converge in a few iterations where quasi-Newton methods need dozens of the
(costly, whole-data-set) evaluations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def descent_step(grad: FloatArray, hess: FloatArray) -> tuple[FloatArray, float]:
    """-H^-1 g with H's eigenvalues replaced by their absolute values (floored).

    For a convex function this is the Newton step; where H has a negative or zero curvature
    (a saddle, or eta's concave stretches) it is still a descent direction.

    Returns:
        the step and the Newton decrement g' |H|^-1 g / 2 (the predicted decrease).
    """
    evals, evecs = np.linalg.eigh(hess)
    top = float(np.abs(evals).max()) if evals.size else 0.0
    mod = np.maximum(np.abs(evals), 1e-12 * max(top, 1e-300))
    proj = evecs.T @ grad
    coef = proj / mod
    return -(evecs @ coef), 0.5 * float(coef @ proj)


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of `newton_in_box`.

    Attributes:
        x: the minimiser found.
        value: the function there.
        grad, hess: its gradient and Hessian there.
        iterations: Newton iterations taken.
        converged: whether the Newton decrement fell below the tolerance (or every variable
            is held at a bound).
    """

    x: FloatArray
    value: float
    grad: FloatArray
    hess: FloatArray
    iterations: int
    converged: bool


def newton_in_box(
    vgh: Callable[[FloatArray], tuple[float, FloatArray, FloatArray]],
    value: Callable[[FloatArray], float],
    x0: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    *,
    max_iterations: int = 50,
    tol: float = 1e-12,
) -> NewtonResult:
    """Minimise a smooth function within bounds by projected Newton steps.

    Variables at a bound whose gradient pushes outwards are held; the others take
    `descent_step`; an Armijo backtracking line search along the projected step keeps every
    iterate in the box. Newton steps are affine invariant, so variables of very different
    scales need no rescaling.

    Args:
        vgh: value, gradient and Hessian at a point.
        value: the value alone (cheaper, for the line search).
        x0: the start (clipped into the box).
        lo, hi: the bounds.
        max_iterations: at most this many Newton steps.
        tol: converged when the predicted decrease is below this.
    """
    x = np.clip(np.asarray(x0, dtype=np.float64), lo, hi)
    v, g, H = vgh(x)
    for it in range(1, max_iterations + 1):
        free = ~(((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)))
        if not free.any():
            return NewtonResult(x, v, g, H, it - 1, True)
        step_free, decrement = descent_step(g[free], H[np.ix_(free, free)])
        if decrement < tol:
            return NewtonResult(x, v, g, H, it - 1, True)
        step = np.zeros_like(x)
        step[free] = step_free
        t = 1.0
        while True:
            xn = np.clip(x + t * step, lo, hi)
            vn = value(xn)
            if vn <= v + 1e-4 * float(g @ (xn - x)):
                break
            t *= 0.5
            if t < 1e-10:
                # no decrease along a descent direction: at the optimum to rounding
                return NewtonResult(x, v, g, H, it, decrement < 1e3 * tol)
        x = xn
        v, g, H = vgh(x)
    return NewtonResult(x, v, g, H, max_iterations, False)


PerDrawing = Callable[[FloatArray, int], tuple[FloatArray, FloatArray | None, FloatArray | None]]
"""theta, derivative order -> per-drawing log-likelihoods (n,), gradients (n, k), Hessians."""


def weighted_mean_loss(
    per_drawing: PerDrawing, weights: FloatArray, norm: float
) -> tuple[
    Callable[[FloatArray], tuple[float, FloatArray, FloatArray]], Callable[[FloatArray], float]
]:
    """The negative weighted log-likelihood per cell, as `newton_in_box` wants it.

    Args:
        per_drawing: the model's per-drawing log-likelihood and its derivatives.
        weights: one weight per drawing (bootstrap counts, or ones), shape (n,).
        norm: what the weighted sum is divided by (weight total x cells per map).

    Returns:
        (value, gradient, Hessian) at theta, and the value alone (for line searches).
    """

    def vgh(theta: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        v, g, h = per_drawing(theta, 2)
        assert g is not None and h is not None
        return (
            -float(weights @ v) / norm,
            -(weights @ g) / norm,
            -np.einsum("n,nab->ab", weights, h) / norm,
        )

    def value(theta: FloatArray) -> float:
        return -float(weights @ per_drawing(theta, 0)[0]) / norm

    return vgh, value
