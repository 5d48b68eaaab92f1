"""REMP: exact gradients, constraints, expressiveness and domain errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from app.core.belief import estimate
from app.core.errors import InfeasibleProblemError, StartOutsideLimitsError, TargetUnreachableError
from app.core.planning.demonstration import Demonstration
from app.core.planning.fields import SmoothField
from app.core.planning.params import PlannerParams, load_planner_params
from app.core.planning.remp import (
    RempProblem,
    _BlockTridiagonal,
    goal_configuration,
    plan_trajectory,
    solve_augmented_lagrangian,
    solve_newton,
    solve_slsqp,
)
from app.core.planning.sequence import belief_model
from app.core.robots.model import Robot, load_robot
from app.core.robots.scaffold import ScaffoldRequest, scaffold_robot
from app.core.robots.truth import reachability

ROBOTS = ["robot_a", "robot_b", "pr2"]


def _problem(robot_id: str, seed: int = 0) -> tuple[RempProblem, np.ndarray]:
    robot = load_robot(robot_id)
    params = load_planner_params(robot_id)
    truth = reachability(robot)
    rng = np.random.default_rng(seed)
    cells = robot.grid.centres()[truth.reachable]
    target = cells[rng.integers(len(cells))]
    belief = belief_model(params).after(robot.grid, [cells[rng.integers(len(cells), size=5)]])
    problem = RempProblem(
        robot=robot,
        params=params,
        start=robot.neutral,
        target=target,
        goal=goal_configuration(robot, robot.neutral, target),
        gap=SmoothField.from_map(robot.grid, belief - truth.reachable, outside=0.5),
        alpha=params.alpha,
    )
    x = problem.initial_guess() + rng.normal(0, 0.05, problem.n_vars)
    x = np.clip(
        x, np.tile(robot.chain.lower, params.N - 1), np.tile(robot.chain.upper, params.N - 1)
    )
    return problem, x


def _fd(fun, x: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    out = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = h
        out.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.array(out).T


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_objective_gradient_matches_finite_differences(robot_id: str) -> None:
    problem, x = _problem(robot_id)
    value, grad = problem.objective(x)
    fd = _fd(lambda z: problem.objective(z)[0], x)
    assert value > 0
    assert np.abs(grad).max() > 1e-3  # not trivially zero
    np.testing.assert_allclose(grad, fd, atol=1e-6, rtol=1e-4)


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_constraint_jacobian_matches_finite_differences(robot_id: str) -> None:
    problem, x = _problem(robot_id, seed=1)
    J = problem.constraint_jacobian(x)
    fd = _fd(problem.constraints, x)
    np.testing.assert_allclose(J, fd, atol=1e-7)


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_augmented_lagrangian_gradient(robot_id: str) -> None:
    problem, x = _problem(robot_id, seed=2)
    lam = np.random.default_rng(0).normal(size=len(problem.constraints(x)))
    _, grad, c = problem.augmented_lagrangian(x, lam, 50.0)
    np.testing.assert_allclose(c, problem.constraints(x))
    fd = _fd(lambda z: problem.augmented_lagrangian(z, lam, 50.0)[0], x)
    np.testing.assert_allclose(grad, fd, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_newton_terms_are_the_augmented_lagrangian_and_its_gradient(robot_id: str) -> None:
    problem, x = _problem(robot_id, seed=3)
    lam = np.random.default_rng(1).normal(size=len(problem.constraints(x)))
    value, grad, blocks = problem.newton_terms(x, lam, 50.0)
    al_value, al_grad, _ = problem.augmented_lagrangian(x, lam, 50.0)
    assert value == pytest.approx(al_value, rel=1e-12)
    assert problem.newton_value(x, lam, 50.0) == pytest.approx(al_value, rel=1e-12)
    np.testing.assert_allclose(grad, al_grad, atol=1e-12, rtol=1e-10)
    # every block is symmetric positive definite (the solver relies on it)
    np.testing.assert_allclose(blocks, blocks.transpose(0, 2, 1), atol=1e-12)
    assert np.linalg.eigvalsh(blocks).min() > 0


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_exact_newton_blocks_are_the_hessian(robot_id: str) -> None:
    problem, x = _problem(robot_id, seed=7)
    lam = np.random.default_rng(2).normal(size=len(problem.constraints(x)))
    _, _, blocks = problem.newton_terms(x, lam, 50.0, exact=True)
    K, n = problem.params.N - 1, problem.robot.n_joints
    hessian = _fd(lambda z: problem.newton_terms(z, lam, 50.0)[1], x)
    # the blocks on the diagonal, and the smoothness term's constant coupling beside them
    expected = np.zeros_like(hessian)
    for i in range(K):
        expected[i * n : (i + 1) * n, i * n : (i + 1) * n] = blocks[i]
    for i in range(K * n - n):
        expected[i, i + n] = expected[i + n, i] = -2.0 / problem.params.lam
    scale = np.abs(hessian).max()
    np.testing.assert_allclose(expected, hessian, atol=1e-5 * scale)


@pytest.mark.parametrize("robot_id", ["robot_a", "robot_b"])
def test_two_link_arms_hold_the_last_waypoint_at_the_goal(robot_id: str) -> None:
    problem, _ = _problem(robot_id, seed=8)
    assert problem.pinned_end
    lo, hi = problem.bounds()
    np.testing.assert_array_equal(lo[-2:], problem.goal)
    np.testing.assert_array_equal(hi[-2:], problem.goal)
    report = solve_newton(problem)
    assert report.ok and report.message == "constraints met"
    np.testing.assert_array_equal(report.q[-1], problem.goal)
    # a plain motion's optimum is the straight line in joint space, where the solve starts
    plain = solve_newton(replace(problem, alpha=0.0, _memo={}))
    np.testing.assert_allclose(plain.q[1:].ravel(), problem.initial_guess(), atol=1e-12)
    assert not _problem("pr2")[0].pinned_end


def test_the_task_curvature_is_the_jacobians_derivative() -> None:
    for robot_id in ROBOTS:
        robot = load_robot(robot_id)
        rng = np.random.default_rng(4)
        q = rng.uniform(robot.chain.lower, robot.chain.upper, size=(4, robot.n_joints))
        w = rng.normal(size=(4, robot.task_dim))
        got = robot.task_curvature(q, w)
        for k in range(robot.n_joints):
            e = np.zeros(robot.n_joints)
            e[k] = 1e-6
            dJ = (robot.task(q + e)[1] - robot.task(q - e)[1]) / 2e-6
            np.testing.assert_allclose(
                got[:, :, k], np.einsum("bm,bmj->bj", w, dJ), atol=1e-7, err_msg=robot_id
            )


def test_the_banded_solve_is_the_dense_one() -> None:
    K, n, coupling = 5, 3, -2.0
    rng = np.random.default_rng(5)
    a = rng.normal(size=(K, n, n))
    blocks = a @ a.transpose(0, 2, 1) + 6.0 * np.eye(n)
    dense = np.zeros((K * n, K * n))
    for i in range(K):
        dense[i * n : (i + 1) * n, i * n : (i + 1) * n] = blocks[i]
    for i in range(K * n - n):
        dense[i, i + n] = dense[i + n, i] = coupling
    rhs = rng.normal(size=K * n)
    system = _BlockTridiagonal(K, n, coupling)
    free = np.ones(K * n, dtype=bool)
    np.testing.assert_allclose(
        system.solve(blocks, rhs, free, 0.5), np.linalg.solve(dense + 0.5 * np.eye(K * n), rhs)
    )
    # variables held fixed: zero step there, the rest solves the reduced system
    free[[1, 7, 8]] = False
    got = system.solve(blocks, rhs, free, 0.0)
    assert (got[~free] == 0).all()
    f = np.flatnonzero(free)
    np.testing.assert_allclose(got[f], np.linalg.solve(dense[np.ix_(f, f)], rhs[f]))


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_newton_meets_the_constraints_at_the_reference_solvers_cost(robot_id: str) -> None:
    problem, _ = _problem(robot_id, seed=6)
    newton = solve_newton(problem)
    other = solve_slsqp(problem) if problem.robot.task_dim == 2 else None
    if other is None:
        other = solve_augmented_lagrangian(problem)
    assert newton.ok and other.ok
    assert newton.max_limit_violation == 0.0
    # far inside the tolerance: the outer loop runs to 1/1000 of it
    assert newton.endpoint_error <= 1e-3 * problem.params.endpoint_tolerance
    # a local optimum as good as SciPy's (the problem is not convex: either may find the lower)
    assert newton.cost <= other.cost * 1.02


@pytest.mark.parametrize("robot_id", ROBOTS)
def test_constraints_hold_on_every_robot(robot_id: str) -> None:
    robot = load_robot(robot_id)
    params = load_planner_params(robot_id)
    truth = reachability(robot)
    cells = robot.grid.centres()[truth.reachable]
    target = cells[len(cells) // 3]
    d = plan_trajectory(
        robot, params, start=robot.neutral, target=target, belief=None, condition="static"
    )
    assert d.constraints_ok
    assert d.q.shape == (params.N, robot.n_joints)
    np.testing.assert_array_equal(d.q[0], robot.neutral)
    assert np.linalg.norm(robot.hand_plane(d.q[-1:])[0, :2] - target) <= params.endpoint_tolerance
    assert robot.chain.within_limits(d.q).all()
    if robot.config.plane.constrain_to_plane:
        assert np.abs(robot.hand_plane(d.q)[:, 2]).max() <= robot.config.plane.plane_tolerance
    assert d.ee_path.shape[1] == 2 and len(d.ee_path) > params.N


@pytest.mark.parametrize("robot_id", ["robot_a", "robot_b"])
def test_belief_trajectories_visit_more_underestimated_cells_than_static(robot_id: str) -> None:
    """Same (start, target) pairs; belief goes where the person underestimates the robot."""
    robot = load_robot(robot_id)
    params = load_planner_params(robot_id)
    truth = reachability(robot).reachable
    model = belief_model(params)
    cells = robot.grid.centres()[truth]
    first = plan_trajectory(
        robot,
        params,
        start=robot.neutral,
        target=cells[np.argmax(cells[:, 0])],
        belief=None,
        condition="belief",
    )
    b = model.after(robot.grid, [first.ee_path])
    under = truth & ~estimate(b)  # reachable cells the person does not believe reachable
    targets = cells[np.random.default_rng(0).integers(len(cells), size=8)]
    gained = {"belief": 0, "static": 0}
    for target in targets:
        for condition, belief in (("belief", b), ("static", None)):
            d = plan_trajectory(
                robot,
                params,
                start=robot.neutral,
                target=target,
                belief=belief,
                condition=condition,  # type: ignore[arg-type]
            )
            newly = estimate(model.update(b, robot.grid, d.ee_path)) & under
            gained[condition] += int(newly.sum())
    assert gained["belief"] > 1.05 * gained["static"], gained


def test_target_outside_the_workspace_is_a_domain_error() -> None:
    robot = load_robot("robot_a")
    params = load_planner_params("robot_a")
    truth = reachability(robot).reachable
    unreachable = robot.grid.centres()[~truth][0]
    with pytest.raises(TargetUnreachableError, match="cannot reach"):
        plan_trajectory(
            robot, params, start=robot.neutral, target=unreachable, belief=None, condition="static"
        )
    with pytest.raises(TargetUnreachableError, match="outside the workspace grid"):
        plan_trajectory(
            robot,
            params,
            start=robot.neutral,
            target=np.array([5.0, 5.0]),
            belief=None,
            condition="static",
        )


def test_start_outside_limits_is_a_domain_error() -> None:
    robot = load_robot("robot_b")
    params = load_planner_params("robot_b")
    target = robot.grid.centres()[reachability(robot).reachable][0]
    with pytest.raises(StartOutsideLimitsError, match="outside the joint limits"):
        plan_trajectory(
            robot,
            params,
            start=np.array([0.0, 1.0]),
            target=target,
            belief=None,
            condition="static",
        )
    with pytest.raises(StartOutsideLimitsError, match="2 joint values"):
        plan_trajectory(
            robot, params, start=np.zeros(3), target=target, belief=None, condition="static"
        )


def test_pr2_start_off_the_hover_plane_is_refused() -> None:
    robot = load_robot("pr2")
    params = load_planner_params("pr2")
    target = robot.grid.centres()[reachability(robot).reachable][0]
    off = robot.neutral.copy()
    off[1] += 0.2  # shoulder lift: the hand drops below the plane
    with pytest.raises(StartOutsideLimitsError, match="off the study plane"):
        plan_trajectory(robot, params, start=off, target=target, belief=None, condition="static")


def test_infeasible_problem_is_a_domain_error_not_a_best_effort() -> None:
    robot = load_robot("pr2")
    # one L-BFGS step cannot meet a micrometre end-point tolerance
    params = load_planner_params("pr2").model_copy(
        update={"max_iterations": 1, "max_outer_iterations": 1, "endpoint_tolerance": 1e-6}
    )
    cells = robot.grid.centres()[reachability(robot).reachable]
    target = cells[np.argmax(cells[:, 1])]
    with pytest.raises(InfeasibleProblemError, match="could not meet the constraints"):
        plan_trajectory(
            robot, params, start=robot.neutral, target=target, belief=None, condition="static"
        )


UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
# Issue #31: random demonstrations of the scaffolded UR5 (seeds 5, 6, 16 and 23 of the pool,
# T = 4, traversal waypoints), each starting where the one before ended.
UR5_MOVES = [
    (
        [1.4823034869187421, -0.8773765907705212, 2.17785079027252, 2.228505960792352,
         -0.9697901490244251],
        [0.2369000000000001, -0.8631],
    ),
    (
        [-3.2699624918181582, -0.40109746161043514, 0.5753801068483001, -0.07166233910846397,
         -0.9963387733410346],
        [0.9369000000000001, 0.08689999999999998],
    ),
    (
        [-0.11368901029678435, -0.1850919727259898, 0.6498235970391738, 2.478024418568724,
         -1.2944708115936325],
        [-0.8631, 0.13690000000000002],
    ),
    (
        [-3.748605063460351, -0.3526012907958816, 1.0592486620083224, 2.043515693894637,
         -1.6635397559297518],
        [0.7369000000000001, -0.06309999999999993],
    ),
]  # fmt: skip


@pytest.fixture(scope="module")
def ur5(tmp_path_factory: pytest.TempPathFactory) -> Robot:
    """The UR5 as the issue scaffolds it (`analysis.new_robot --table-height 0.0`, its own
    5 cm cells: the targets above are their centres)."""
    out = tmp_path_factory.mktemp("ur5_study")
    scaffold_robot(
        ScaffoldRequest(urdf=UR5, hand="ee_link", robot_id="ur5", out_dir=out, table_height=0.0)
    )
    return load_robot("ur5", out)


def _ur5_params(ur5: Robot) -> PlannerParams:
    assert ur5.config.source_path is not None
    return load_planner_params("ur5", ur5.config.source_path.parents[1] / "params" / "remp.toml")


def _plan_ur5_move(ur5: Robot, params: PlannerParams, move: int) -> Demonstration:
    """One of the random baseline's plain moves `UR5_MOVES[move]`."""
    start, target = UR5_MOVES[move]
    return plan_trajectory(
        ur5,
        params,
        start=np.array(start),
        target=np.array(target),
        belief=None,
        condition="random",
        expressive=False,
    )


@pytest.mark.parametrize("move", range(len(UR5_MOVES)))
def test_ur5_random_moves_stay_on_the_plane_between_waypoints(ur5: Robot, move: int) -> None:
    """The moves swing the arm over its back; the Gauss-Newton steps onto the plane used to
    leap a waypoint onto another branch of the arm, a motion on the plane at every waypoint
    and 0.8 m off it between two."""
    d = _plan_ur5_move(ur5, _ur5_params(ur5), move)
    assert d.constraints_ok
    assert d.max_plane_error <= ur5.config.plane.plane_tolerance
    assert np.abs(np.diff(d.q, axis=0)).max() < 0.5


def test_a_path_off_the_plane_between_waypoints_is_named_so(ur5: Robot) -> None:
    """Without the step limit the first move's solve meets its (waypoint) constraints and the
    dense path does not: the error says where the hand leaves the plane and why."""
    params = _ur5_params(ur5).model_copy(update={"onto_plane_max_step": math.inf})
    with pytest.raises(InfeasibleProblemError) as error:
        _plan_ur5_move(ur5, params, 0)
    message = str(error.value)
    assert "the hand leaves the plane by" in message
    assert "between waypoints" in message and "although every waypoint is within" in message
    assert "end point misses" not in message
    assert "constrains the 60 waypoints alone: constraints met" in message
