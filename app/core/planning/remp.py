"""REMP trajectory optimisation (method §4, main paper eq. 4-5).

    xi* = argmin  alpha * sum_{i>=2} exp(beta * (b(x_i) - f(x_i)))
                  + (1 / lam) * sum_i |xi_{i+1} - xi_i|^2
          s.t.    x_N = target,  joint limits,  (PR2) hand on the hover plane at every waypoint

with x_i the hand's position on the study plane at waypoint xi_i. b and f are smoothed
(`SmoothField`), so the objective and constraints have exact analytic gradients. An augmented
Lagrangian handles the equality constraints; L-BFGS-B handles the joint limits as bounds.
Building the problem is separate from solving it so tests can check gradients and constraints
without a solve.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
from scipy.linalg import solveh_banded
from scipy.optimize import minimize

from app import __version__
from app.core.errors import InfeasibleProblemError, StartOutsideLimitsError, TargetUnreachableError
from app.core.planning.demonstration import Condition, Demonstration
from app.core.planning.fields import SmoothField
from app.core.planning.params import PlannerParams
from app.core.robots.ik import solve_ik
from app.core.robots.model import Robot
from app.core.robots.truth import reach_points, reachability

FloatArray = npt.NDArray[np.float64]
PLANNER_VERSION = f"{__version__}+remp.5"
"""Part of every cache key: bump when planning output changes for the same inputs."""


@dataclass(frozen=True)
class RempProblem:
    """One trajectory optimisation.

    Attributes:
        robot: the robot.
        params: hyper-parameters (N, alpha, beta, lam, tolerances).
        start: start configuration, shape (n,).
        target: target point on the plane (m), shape (2,).
        goal: a configuration reaching the target, shape (n,): the initial guess's end, and
            the fixed last waypoint where the end point pins the configuration
            (`pinned_end`).
        gap: smoothed b_t - f (smoothing is linear, so this is smooth(b) - smooth(f)); for a
            belief frozen at the prior (static) it is prior - smooth(f).
        alpha: weight of the expressiveness term (params.alpha, or 0 for a plain motion).
    """

    robot: Robot
    params: PlannerParams
    start: FloatArray
    target: FloatArray
    goal: FloatArray
    gap: SmoothField
    alpha: float
    _memo: dict[bytes, tuple[FloatArray, FloatArray]] = field(
        default_factory=dict, compare=False, repr=False
    )

    @property
    def pinned_end(self) -> bool:
        """Whether the last waypoint is held at `goal` instead of constrained to the target.

        With as many joints as end-point equations (the 2-link arms: two joints, the hand's
        x and y), the configurations that reach the target are isolated points (elbow up,
        elbow down), so near `goal` the constraint allows `goal` alone: holding the waypoint
        there is the same constraint, met exactly, and leaves no multipliers to iterate.
        """
        return self.robot.task_dim == 2 and self.robot.n_joints == 2

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds of the free variables: the joint limits, and `goal` for a
        pinned last waypoint (lower == upper marks a variable the solvers hold fixed)."""
        K = self.params.N - 1
        lo, hi = np.tile(self.robot.chain.lower, K), np.tile(self.robot.chain.upper, K)
        if self.pinned_end:
            n = self.robot.n_joints
            lo[-n:] = hi[-n:] = np.clip(self.goal, lo[-n:], hi[-n:])
        return lo, hi

    @property
    def n_vars(self) -> int:
        """Free variables: waypoints 2..N of n joints each."""
        return (self.params.N - 1) * self.robot.n_joints

    def waypoints(self, x: FloatArray) -> FloatArray:
        """The full trajectory (N, n) from the free variables."""
        return np.vstack([self.start[None], x.reshape(self.params.N - 1, self.robot.n_joints)])

    def kinematics(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Task values (N-1, m) and Jacobians (N-1, m, n) of the free waypoints.

        SLSQP asks for the cost, the constraints and their Jacobians at the same point in
        separate calls; remembering the last point's kinematics halves the work.
        """
        key = x.tobytes()
        hit = self._memo.get(key)
        if hit is None:
            hit = self.robot.task(x.reshape(self.params.N - 1, self.robot.n_joints))
            self._memo.clear()
            self._memo[key] = hit
        return hit

    def initial_guess(self) -> FloatArray:
        """Straight line in joint space from start to goal (free waypoints only)."""
        s = np.linspace(0.0, 1.0, self.params.N)[1:, None]
        return ((1 - s) * self.start + s * self.goal).ravel()

    def expressiveness(self, x: FloatArray) -> tuple[float, FloatArray]:
        """alpha * sum_i exp(beta (b - f)) over the free waypoints, and its gradient."""
        value, J = self.kinematics(x)
        gap, g_gap = self.gap.value_and_grad(value[:, :2])
        c = self.alpha * np.exp(self.params.beta * gap)
        d_xy = (c * self.params.beta)[:, None] * g_gap  # (N-1, 2)
        grad = np.einsum("ik,ikn->in", d_xy, J[:, :2])
        return float(c.sum()), grad.ravel()

    def smoothness(self, x: FloatArray) -> tuple[float, FloatArray]:
        """(1 / lam) * sum_i |xi_{i+1} - xi_i|^2 and its gradient."""
        xi = self.waypoints(x)
        d = np.diff(xi, axis=0)
        w = 1.0 / self.params.lam
        g = np.zeros_like(xi)
        g[1:] += 2 * w * d
        g[:-1] -= 2 * w * d
        return float(w * (d**2).sum()), g[1:].ravel()

    def objective(self, x: FloatArray) -> tuple[float, FloatArray]:
        """Total cost and exact gradient."""
        e, ge = self.expressiveness(x)
        s, gs = self.smoothness(x)
        return e + s, ge + gs

    def augmented_lagrangian(
        self, x: FloatArray, lam: FloatArray, rho: float
    ) -> tuple[float, FloatArray, FloatArray]:
        """cost + lam . c + rho/2 |c|^2, its gradient, and c, from one kinematics pass."""
        value, J = self.kinematics(x)
        gap, g_gap = self.gap.value_and_grad(value[:, :2])
        c_expr = self.alpha * np.exp(self.params.beta * gap)
        d_xy = (c_expr * self.params.beta)[:, None] * g_gap
        grad = np.einsum("ik,ikn->in", d_xy, J[:, :2])
        s, gs = self.smoothness(x)
        grad = grad.ravel() + gs
        if self.robot.task_dim == 3:
            c = np.concatenate([value[-1, :2] - self.target, value[:, 2]])
        else:
            c = value[-1, :2] - self.target
        mult = lam + rho * c
        g_c = np.zeros_like(J[:, 0])  # (N-1, n)
        g_c[-1] += mult[:2] @ J[-1, :2]
        if self.robot.task_dim == 3:
            g_c += mult[2:, None] * J[:, 2]
        total = float(c_expr.sum()) + s + float(lam @ c) + 0.5 * rho * float(c @ c)
        return total, grad + g_c.ravel(), c

    def newton_value(self, x: FloatArray, lam: FloatArray, rho: float) -> float:
        """The augmented Lagrangian alone, for a line search's trial point. The kinematics
        include the Jacobians although the value needs none: most trial points are accepted,
        and `newton_terms` there then reuses them."""
        task, _ = self.kinematics(x)
        gap = self.gap.value(task[:, :2])
        s, _ = self.smoothness(x)
        if self.robot.task_dim == 3:
            c = np.concatenate([task[-1, :2] - self.target, task[:, 2]])
        else:
            c = task[-1, :2] - self.target
        cost = float((self.alpha * np.exp(self.params.beta * gap)).sum())
        return cost + s + float(lam @ c) + 0.5 * rho * float(c @ c)

    def newton_terms(
        self, x: FloatArray, lam: FloatArray, rho: float, *, exact: bool = False
    ) -> tuple[float, FloatArray, FloatArray]:
        """The augmented Lagrangian, its gradient, and the diagonal blocks of its Hessian.

        The Hessian is block tridiagonal over waypoints: the smoothness term couples waypoint i
        only with i +- 1, and as the same joint (a constant -2 / lam, left out here); every
        other term belongs to one waypoint. Each block holds the expressiveness term's
        curvature through the smoothed map (exact in the plane, mapped by the Jacobian), each
        constraint's as rho J^T J, and the
        kinematics' curvature weighted by the gradient in task space (the multipliers
        included, `Robot.task_curvature`).

        With `exact`, the blocks are the Hessian's own; otherwise each waypoint's terms are
        made positive semi-definite first (negative eigenvalues clipped at 0), which keeps
        every Newton system positive definite (the smoothness term, positive definite with
        the start pinned, does the rest) but slows convergence near a minimum that sits on
        negative curvature of the cost or the kinematics.

        Returns:
            value, gradient (K n,), blocks (K, n, n) for the K = N - 1 free waypoints.
        """
        value, J = self.kinematics(x)
        K, n = self.params.N - 1, self.robot.n_joints
        beta = self.params.beta
        gap, g_gap, h_gap = self.gap.value_grad_hessian(value[:, :2])
        c_expr = self.alpha * np.exp(beta * gap)
        Jxy = J[:, :2]
        weights = np.zeros((K, self.robot.task_dim))  # d cost / d task value
        weights[:, :2] = (c_expr * beta)[:, None] * g_gap
        # d2/dxy2 of alpha exp(beta gap), mapped to joints through the Jacobian
        h_xy = (c_expr * beta)[:, None, None] * (
            beta * (g_gap[:, :, None] * g_gap[:, None, :]) + h_gap
        )
        blocks = Jxy.transpose(0, 2, 1) @ h_xy @ Jxy
        s, gs = self.smoothness(x)
        if self.robot.task_dim == 3:
            c = np.concatenate([value[-1, :2] - self.target, value[:, 2]])
            mult = lam + rho * c
            Jz = J[:, 2]
            weights[:, 2] = mult[2:]
            blocks += rho * (Jz[:, :, None] * Jz[:, None, :])
        else:
            c = value[-1, :2] - self.target
            mult = lam + rho * c
        weights[-1, :2] += mult[:2]
        blocks[-1] += rho * (Jxy[-1].T @ Jxy[-1])
        grad = np.einsum("im,imn->in", weights, J)
        blocks += self.robot.task_curvature(x.reshape(K, n), weights)
        if not exact:
            vals, vecs = np.linalg.eigh(blocks)
            blocks = (vecs * np.maximum(vals, 0.0)[:, None, :]) @ vecs.transpose(0, 2, 1)
        w = 2.0 / self.params.lam
        idx = np.arange(n)
        blocks[:, idx, idx] += 2.0 * w
        blocks[-1, idx, idx] -= w
        total = float(c_expr.sum()) + s + float(lam @ c) + 0.5 * rho * float(c @ c)
        return total, grad.ravel() + gs, blocks

    def constraints(self, x: FloatArray) -> FloatArray:
        """Equality constraints (all zero when met): end point on target, then plane heights."""
        value, _ = self.kinematics(x)
        if self.robot.task_dim == 3:
            return np.concatenate([value[-1, :2] - self.target, value[:, 2]])
        return value[-1, :2] - self.target

    def constraint_jacobian(self, x: FloatArray) -> FloatArray:
        """d constraints / d x, shape (n_constraints, n_vars)."""
        n, K = self.robot.n_joints, self.params.N - 1
        _, J = self.kinematics(x)
        if self.robot.task_dim == 3:
            out = np.zeros((2 + K, K * n))
            out[:2, (K - 1) * n :] = J[-1, :2]
            for i in range(K):
                out[2 + i, i * n : (i + 1) * n] = J[i, 2]
            return out
        out = np.zeros((2, K * n))
        out[:, (K - 1) * n :] = J[-1, :2]
        return out


@dataclass(frozen=True)
class SolveReport:
    """What a solve produced and whether it met every constraint."""

    q: FloatArray
    cost: float
    seconds: float
    endpoint_error: float
    max_limit_violation: float
    max_plane_error: float
    ok: bool
    message: str


def dense_path(robot: Robot, q: FloatArray, upsampling: int) -> tuple[FloatArray, FloatArray]:
    """Joint trajectory resampled `upsampling` times per gap, and the hand on the plane (M, 3)."""
    N = len(q)
    s = np.linspace(0, N - 1, (N - 1) * upsampling + 1)
    i = np.minimum(np.floor(s).astype(np.int_), N - 2)
    t = (s - i)[:, None]
    dense_q = (1 - t) * q[i] + t * q[i + 1]
    return dense_q, robot.hand_plane(dense_q)


def check_solution(problem: RempProblem, q: FloatArray) -> tuple[float, float, float, bool]:
    """End-point error (m), largest limit violation, largest plane error (m), all met."""
    robot, params = problem.robot, problem.params
    hand = robot.hand_plane(q[-1:])[0]
    endpoint = float(np.linalg.norm(hand[:2] - problem.target))
    violation = float(max(0.0, (robot.chain.lower - q).max(), (q - robot.chain.upper).max()))
    _, dense = dense_path(robot, q, params.path_upsampling)
    plane = float(np.abs(dense[:, 2]).max()) if robot.config.plane.constrain_to_plane else 0.0
    ok = (
        endpoint <= params.endpoint_tolerance
        and violation <= 1e-9
        and plane <= robot.config.plane.plane_tolerance
    )
    return endpoint, violation, plane, ok


def unmet_constraints(problem: RempProblem, report: SolveReport) -> str:
    """Which constraints `report`'s trajectory fails, and where, for an error message.

    The solvers constrain the N waypoints, `check_solution` the dense path between them: a
    solver's "constraints met" with a plane error means the hand leaves the plane between two
    waypoints, which names the joint that moves most there.
    """
    robot, params = problem.robot, problem.params
    plane = robot.config.plane
    unmet: list[str] = []
    if report.endpoint_error > params.endpoint_tolerance:
        unmet.append(
            f"the end point misses the target by {report.endpoint_error * 1000:.2f} mm "
            f"(tolerance {params.endpoint_tolerance * 1000:.1f} mm)"
        )
    if report.max_limit_violation > 1e-9:
        unmet.append(f"a joint exceeds its limit by {report.max_limit_violation:.2e}")
    if plane.constrain_to_plane and report.max_plane_error > plane.plane_tolerance:
        q = report.q
        _, dense = dense_path(robot, q, params.path_upsampling)
        worst = int(np.argmax(np.abs(dense[:, 2])))
        at_waypoints = float(np.abs(robot.hand_plane(q)[:, 2]).max())
        off = f"the hand leaves the plane by {report.max_plane_error * 1000:.2f} mm"
        tolerance = f"(tolerance {plane.plane_tolerance * 1000:.1f} mm)"
        if at_waypoints <= plane.plane_tolerance:
            i = min(worst // params.path_upsampling, len(q) - 2)
            moves = np.abs(q[i + 1] - q[i])
            j = int(np.argmax(moves))
            unmet.append(
                f"{off} {tolerance} between waypoints {i} and {i + 1}, where "
                f"{robot.chain.joint_names[j]} moves {moves[j]:.2f} rad, although every "
                f"waypoint is within {at_waypoints * 1000:.2f} mm of it"
            )
        else:
            unmet.append(f"{off} {tolerance} at the waypoints")
    return "; ".join(unmet) if unmet else "every constraint is met"


def solve(problem: RempProblem, x0: FloatArray | None = None) -> SolveReport:
    """Solve with the robot's configured method and check every constraint."""
    if problem.params.solver == "newton":
        return solve_newton(problem, x0)
    if problem.params.solver == "slsqp":
        return solve_slsqp(problem, x0)
    return solve_augmented_lagrangian(problem, x0)


def _report(problem: RempProblem, x: FloatArray, seconds: float, message: str) -> SolveReport:
    # A solver may step a hair outside its bounds; judge the projected trajectory.
    x = np.clip(x, *problem.bounds())
    q = problem.waypoints(x)
    endpoint, violation, plane, ok = check_solution(problem, q)
    return SolveReport(
        q=q,
        cost=float(problem.objective(x)[0]),
        seconds=seconds,
        endpoint_error=endpoint,
        max_limit_violation=violation,
        max_plane_error=plane,
        ok=ok,
        message=message,
    )


def _start(problem: RempProblem, x0: FloatArray | None) -> FloatArray:
    """`x0` (default: the straight line) inside the bounds."""
    return np.clip(problem.initial_guess() if x0 is None else x0, *problem.bounds())


def solve_slsqp(problem: RempProblem, x0: FloatArray | None = None) -> SolveReport:
    """Sequential quadratic programming (SLSQP): few iterations, each O(n^3); for small n."""
    # SciPy removes the variables whose bounds are equal (a pinned end); the end-point
    # constraint, then met identically, would only make SLSQP's subproblems singular.
    constraints = (
        []
        if problem.pinned_end
        else [{"type": "eq", "fun": problem.constraints, "jac": problem.constraint_jacobian}]
    )
    t0 = time.perf_counter()
    result = minimize(
        problem.objective,
        _start(problem, x0),
        jac=True,
        method="SLSQP",
        bounds=list(zip(*problem.bounds(), strict=True)),
        constraints=constraints,
        options={"maxiter": problem.params.max_iterations, "ftol": problem.params.ftol},
    )
    return _report(problem, result.x, time.perf_counter() - t0, str(result.message))


InnerSolve = Callable[[FloatArray, FloatArray, float], FloatArray]
"""Minimises the augmented Lagrangian for multipliers lam and penalty rho from x: x, lam,
rho -> the new x, within the bounds."""


def _augmented_lagrangian_loop(
    problem: RempProblem, x: FloatArray, rho: float, target_violation: float, inner: InnerSolve
) -> tuple[FloatArray, str]:
    """The outer loop both augmented-Lagrangian solvers share: minimise for fixed
    multipliers, update them by rho * c, and raise rho tenfold when the largest violation
    falls by less than a factor of 4; stop once it is at most `target_violation`."""
    lam = np.zeros(len(problem.constraints(x)))
    previous = np.inf
    for _ in range(problem.params.max_outer_iterations):
        x = inner(x, lam, rho)
        c = problem.constraints(x)
        violation = float(np.abs(c).max())
        lam = lam + rho * c
        if violation <= target_violation:
            return x, "constraints met"
        if violation > 0.25 * previous:
            rho = min(rho * 10, 1e9)
        previous = violation
    return x, "outer iteration limit reached"


def solve_augmented_lagrangian(problem: RempProblem, x0: FloatArray | None = None) -> SolveReport:
    """Augmented-Lagrangian solve from `x0` (default: the straight line), then check constraints.

    The inner problems are bound-constrained (joint limits) and solved by L-BFGS-B with exact
    gradients; the multipliers of the equality constraints (end point, plane) are updated
    between them. Cheap per iteration even for the PR2's 60 plane constraints, where a dense
    SQP step would cost O(n^3).
    """
    params = problem.params
    bounds = list(zip(*problem.bounds(), strict=True))

    def inner(x: FloatArray, lam: FloatArray, rho: float) -> FloatArray:
        result = minimize(
            problem.augmented_lagrangian,
            x,
            args=(lam, rho),
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": params.max_iterations, "gtol": 1e-9, "ftol": 1e-12},
        )
        return np.asarray(result.x)

    target = min(params.endpoint_tolerance, problem.robot.config.plane.plane_tolerance) / 20
    t0 = time.perf_counter()
    x, message = _augmented_lagrangian_loop(
        problem, _start(problem, x0), params.penalty, target, inner
    )
    return _report(problem, x, time.perf_counter() - t0, message)


class _BlockTridiagonal:
    """The Newton systems of `solve_newton` in LAPACK's symmetric band storage.

    Variables are waypoint-major (waypoint i, joint j at i n + j), so the blocks on the diagonal
    fill bands 0..n-1 and the smoothness coupling of waypoint i with i + 1 is band n: the
    bandwidth is n, and a solve costs O(K n^3) instead of a dense O((K n)^3).
    """

    def __init__(self, K: int, n: int, coupling: float) -> None:
        self.K, self.n = K, n
        a, b = np.triu_indices(n)
        blocks = np.arange(K)[:, None]
        self._block_ij = (a, b)
        self._rows = np.broadcast_to(n + a - b, (K, len(a))).ravel()
        self._cols = (blocks * n + b).ravel()
        self.base = np.zeros((n + 1, K * n))
        self.base[0, n:] = coupling  # a[i n + j, (i + 1) n + j]
        # band row r of column c holds a[c - n + r, c]
        self._partner = np.arange(K * n)[None, :] - n + np.arange(n + 1)[:, None]
        self._valid = self._partner >= 0
        self._partner = np.where(self._valid, self._partner, 0)

    def solve(
        self, blocks: FloatArray, rhs: FloatArray, free: npt.NDArray[np.bool_], damping: float
    ) -> FloatArray:
        """Solve (H + damping I) d = rhs with the fixed variables (~free) held at d = 0."""
        ab = self.base.copy()
        ab[self._rows, self._cols] = blocks[:, self._block_ij[0], self._block_ij[1]].ravel()
        ab[self.n] += damping
        if not free.all():
            m = free.astype(np.float64)
            ab *= m[None, :] * np.where(self._valid, m[self._partner], 0.0)
            ab[self.n] += 1.0 - m
            rhs = rhs * m
        return np.asarray(solveh_banded(ab, rhs, check_finite=False))

    def descent(
        self,
        blocks: FloatArray,
        grad: FloatArray,
        free: npt.NDArray[np.bool_],
        damping: float,
    ) -> tuple[FloatArray, float]:
        """A Newton step, the damping raised until the damped Hessian is positive definite."""
        while True:
            try:
                return self.solve(blocks, -grad, free, damping), damping
            except np.linalg.LinAlgError:
                damping = max(10.0 * damping, 1e-6)


def _onto_plane(
    problem: RempProblem, x: FloatArray, lo: FloatArray, hi: FloatArray, steps: int = 5
) -> FloatArray:
    """Waypoints moved onto the study plane by least-norm Gauss-Newton steps on the height.

    The straight line in joint space between two hover postures leaves the plane in between;
    starting the Newton solve there, the plane penalty's huge curvature dominates its first
    steps. The end point stays where it was (only the height is corrected).

    A waypoint far off the plane (the UR5 swinging its arm over the top: 0.8 m) near a
    singular height Jacobian would leap several radians in one step; on joints with +-2 pi
    limits it lands on another branch of the arm (another elbow side) with the hand on the
    plane, its neighbours on this one. The solve then meets every waypoint's constraint while
    the motion between two waypoints swings the hand far off the plane. So each waypoint's
    step is scaled down to move no joint by more than `params.onto_plane_max_step` (1 rad, a
    linearisation's range); a smaller step is taken unscaled (the shipped PR2 never takes a
    larger one, so its plans are unchanged).
    """
    K, n = problem.params.N - 1, problem.robot.n_joints
    q = x.reshape(K, n).copy()
    for _ in range(steps):
        value, J = problem.robot.task(q)
        h, Jz = value[:, 2], J[:, 2]
        step = (h / np.maximum((Jz**2).sum(axis=1), 1e-12))[:, None] * Jz
        largest = np.abs(step).max(axis=1)
        limit = problem.params.onto_plane_max_step
        over = largest > limit
        step[over] *= (limit / largest[over])[:, None]
        q = np.clip(q - step, lo[:n], hi[:n])
    return q.ravel()


def solve_newton(problem: RempProblem, x0: FloatArray | None = None) -> SolveReport:
    """Augmented Lagrangian with projected Newton inner steps, then check constraints.

    The problem's Hessian is block tridiagonal (`RempProblem.newton_terms`), so each inner
    step is one banded Cholesky solve: the smoothness term's long chain of coupled waypoints,
    which makes first-order methods crawl, costs a Newton step nothing extra. Joint limits
    are bounds: variables at a bound whose gradient pushes outwards are held there for the
    step, and every trial point is projected into the box (Bertsekas' projected Newton).
    Each inner solve starts on the convexified Hessian, whose steps do not leap across the
    cost's hills into another valley, and takes the exact one once a step gains less than
    `newton_exact_below` (quadratic convergence where the convexified steps would crawl).
    """
    robot, params = problem.robot, problem.params
    K, n = params.N - 1, robot.n_joints
    lo, hi = problem.bounds()
    fixed = lo == hi
    x = _start(problem, x0)
    if robot.task_dim == 3:
        x = _onto_plane(problem, x, lo, hi)
    system = _BlockTridiagonal(K, n, -2.0 / params.lam)

    def inner(x: FloatArray, lam: FloatArray, rho: float) -> FloatArray:
        exact = False
        value, grad, blocks = problem.newton_terms(x, lam, rho, exact=exact)
        # Levenberg-Marquardt damping: raised when a step has to be cut back (or the exact
        # Hessian is not positive definite), lowered after every full step
        damping = 1e-9
        for _ in range(params.max_iterations):
            held = fixed | ((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0))
            step, damping = system.descent(blocks, grad, ~held, damping)
            t, accepted = 1.0, False
            while t > 1e-10:
                trial = np.clip(x + t * step, lo, hi)
                v_new = problem.newton_value(trial, lam, rho)
                # Armijo on the projected step
                if v_new <= value + 1e-4 * float(grad @ (trial - x)):
                    accepted = True
                    break
                t *= 0.5
            damping = max(damping / 3.0, 1e-9) if t == 1.0 else min(damping * 8.0, 1e6)
            if not accepted:
                break
            decrease = value - v_new
            moved = float(np.abs(trial - x).max())
            x = trial
            exact = exact or decrease <= params.newton_exact_below * (1.0 + abs(value))
            value, grad, blocks = problem.newton_terms(x, lam, rho, exact=exact)
            if decrease <= params.newton_tolerance * (1.0 + abs(value)) or moved < 1e-12:
                break
        return x

    # Newton's outer iterations are cheap, so the constraints are met far inside tolerance
    target = params.newton_constraint_tolerance * min(
        params.endpoint_tolerance, robot.config.plane.plane_tolerance
    )
    t0 = time.perf_counter()
    x, message = _augmented_lagrangian_loop(problem, x, params.newton_penalty, target, inner)
    return _report(problem, x, time.perf_counter() - t0, message)


def validate_start(robot: Robot, start: FloatArray) -> FloatArray:
    """The start as an array, or a domain error if it is outside the limits or off the plane."""
    start = np.asarray(start, dtype=np.float64)
    if start.shape != (robot.n_joints,):
        raise StartOutsideLimitsError(
            f"start must have {robot.n_joints} joint values "
            f"({', '.join(robot.chain.joint_names)}), got shape {start.shape}"
        )
    if not robot.chain.within_limits(start[None])[0]:
        raise StartOutsideLimitsError(
            f"start {np.round(start, 4).tolist()} is outside the joint limits "
            f"{np.round(robot.chain.lower, 4).tolist()} .. "
            f"{np.round(robot.chain.upper, 4).tolist()}"
        )
    if robot.config.plane.constrain_to_plane:
        height = float(robot.hand_plane(start[None])[0, 2])
        if abs(height) > robot.config.plane.plane_tolerance:
            raise StartOutsideLimitsError(
                f"start puts the hand {height * 1000:.1f} mm off the study plane "
                f"(tolerance {robot.config.plane.plane_tolerance * 1000:.1f} mm)"
            )
    return start


def goal_configuration(robot: Robot, start: FloatArray, target: FloatArray) -> FloatArray:
    """A configuration reaching `target`, as close to `start` as IK finds; domain error if none."""
    target = np.asarray(target, dtype=np.float64)
    if target.shape != (2,):
        raise TargetUnreachableError(
            f"target must be a plane point (x, y), got shape {target.shape}"
        )
    rc, inside = robot.grid.cell_index(target[None])
    truth = reachability(robot)
    if not inside[0]:
        raise TargetUnreachableError(f"target {target.tolist()} lies outside the workspace grid")
    if not truth.reachable[rc[0, 0], rc[0, 1]]:
        raise TargetUnreachableError(
            f"target {np.round(target, 4).tolist()} is in cell {rc[0].tolist()}, which the robot "
            "cannot reach"
        )
    ok, _, _ = reach_points(robot, target[None])
    if not ok[0]:
        raise TargetUnreachableError(
            f"target {np.round(target, 4).tolist()} is beyond the robot's reach (its cell is "
            "reachable, the point itself is not)"
        )
    # Seeds near the start first, so the goal posture continues the start's (elbow side etc.).
    rng = np.random.default_rng(0)
    lo, hi = robot.chain.lower, robot.chain.upper
    seeds = np.vstack(
        [
            start,
            truth.witness[rc[0, 0], rc[0, 1]],
            np.clip(start + rng.normal(0, 0.3, size=(6, robot.n_joints)), lo, hi),
            rng.uniform(lo, hi, size=(8, robot.n_joints)),
        ]
    )
    goal_task = np.zeros((len(seeds), robot.task_dim))
    goal_task[:, :2] = target
    q, err = solve_ik(robot.task, goal_task, seeds, lo, hi, iterations=300, converged=1e-9)
    # The truth map accepts a cell whose centre is reached within its IK tolerance, so a goal
    # is accepted at that tolerance too; `plan_trajectory` then aims at the point it reaches.
    good = err < robot.config.truth.tolerance
    if not good.any():
        raise TargetUnreachableError(f"no IK solution found for target {target.tolist()}")
    exact = err < 1e-9
    if exact.any():
        good = exact
    dist = np.where(good, np.abs(q - start).sum(axis=1), np.inf)
    return q[int(np.argmin(dist))]


def plan_trajectory(
    robot: Robot,
    params: PlannerParams,
    *,
    start: FloatArray,
    target: FloatArray,
    belief: FloatArray | None,
    condition: Condition,
    index: int = 0,
    expressive: bool = True,
) -> Demonstration:
    """Plan one demonstration from `start` to `target`.

    Args:
        robot: the robot.
        params: its hyper-parameters.
        start: start configuration (n,), within limits (and on the plane for the PR2).
        target: target point on the plane (m), in a reachable cell.
        belief: b_t on the grid, or None for a belief frozen at the prior (static).
        condition: recorded on the demonstration.
        index: position in the sequence.
        expressive: False for a plain smooth motion (alpha = 0), as the random baseline uses.

    Raises:
        StartOutsideLimitsError, TargetUnreachableError, InfeasibleProblemError.
    """
    start = validate_start(robot, start)
    target = np.asarray(target, dtype=np.float64)
    goal = goal_configuration(robot, start, target)
    # Within the truth tolerance of `target` (exactly it, unless it lies on the boundary).
    reachable_target = robot.hand_plane(goal[None])[0, :2]
    truth = reachability(robot).reachable.astype(np.float64)
    problem = RempProblem(
        robot=robot,
        params=params,
        start=start,
        target=reachable_target,
        goal=goal,
        gap=SmoothField.from_map(
            robot.grid,
            (np.full(robot.grid.shape, params.prior) if belief is None else belief) - truth,
            sigma=params.smoothing,
            outside=params.prior,
        ),
        alpha=params.alpha if expressive else 0.0,
    )
    report = solve(problem)
    if not report.ok and problem.alpha > 0:
        # A second try from the plain motion's optimum, which meets the constraints easily.
        # (A plain motion's first try was that solve already: the solvers are deterministic.)
        plain = replace(problem, alpha=0.0, _memo={})
        warm = solve(plain)
        if warm.ok:
            retry = solve(problem, warm.q[1:].ravel())
            report = retry if retry.ok else warm
        else:
            report = warm
    if not report.ok:
        raise InfeasibleProblemError(
            f"{robot.id}: could not meet the constraints from {np.round(start, 3).tolist()} "
            f"to {np.round(target, 4).tolist()}: {unmet_constraints(problem, report)} "
            f"(the solver, which constrains the {params.N} waypoints alone: "
            f"{report.message})"
        )
    _, dense = dense_path(robot, report.q, params.path_upsampling)
    endpoint_error = float(np.linalg.norm(dense[-1, :2] - target))
    return Demonstration(
        robot_id=robot.id,
        condition=condition,
        index=index,
        joint_names=robot.chain.joint_names,
        q=report.q,
        duration=params.duration,
        ee_path=dense[:, :2],
        start=start,
        target=target,
        cost=report.cost,
        solve_seconds=report.seconds,
        endpoint_error=endpoint_error,
        max_limit_violation=report.max_limit_violation,
        max_plane_error=report.max_plane_error,
        constraints_ok=report.ok and endpoint_error <= params.endpoint_tolerance,
        params={**params.model_dump(), "alpha_used": problem.alpha},
        code_version=PLANNER_VERSION,
    )
