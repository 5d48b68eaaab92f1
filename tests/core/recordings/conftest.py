"""Demonstrations for viewer tests, until the planner lands: a straight joint-space motion from
the robot's neutral configuration to the witness configuration of the reachable cell farthest
from the neutral hand position (a real, limit-respecting motion that moves the hand a lot)."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.planning.demonstration import Demonstration
from app.core.robots.model import Robot, load_robot
from app.core.robots.scaffold import ScaffoldRequest, scaffold_robot
from app.core.robots.truth import reachability

ROBOT_IDS = ("robot_a", "robot_b", "pr2")


def straight_demo(robot: Robot, duration: float = 3.0, waypoints: int = 40) -> Demonstration:
    """Neutral -> the farthest reachable cell's witness, `waypoints` rows over `duration` s."""
    truth = reachability(robot)
    rows, cols = np.nonzero(truth.reachable)
    centres = robot.grid.centres()[rows, cols]
    start_xy = robot.hand_plane(robot.neutral[None])[0, :2]
    k = int(np.argmax(np.linalg.norm(centres - start_xy, axis=1)))
    goal = truth.witness[rows[k], cols[k]]
    s = np.linspace(0.0, 1.0, waypoints)[:, None]
    q = robot.neutral + s * (goal - robot.neutral)
    return Demonstration(
        robot_id=robot.id,
        condition="designed",
        index=0,
        joint_names=robot.chain.joint_names,
        q=q,
        duration=duration,
        ee_path=robot.hand_plane(q)[:, :2],
        start=q[0],
        target=centres[k],
        cost=0.0,
        solve_seconds=0.0,
        endpoint_error=0.0,
        max_limit_violation=0.0,
        max_plane_error=0.0,
        constraints_ok=True,
    )


@pytest.fixture(params=ROBOT_IDS)
def robot(request: pytest.FixtureRequest) -> Robot:
    """Each study robot in turn."""
    return load_robot(str(request.param))


UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


@pytest.fixture(scope="session")
def ur5(tmp_path_factory: pytest.TempPathFactory) -> Robot:
    """The UR5 of example-robot-data as `analysis.new_robot` writes it (table top at the root's
    z = 0, the arm mounted on it; 10 cm cells: a quick truth), in a folder outside the
    repository."""
    out = tmp_path_factory.mktemp("ur5_study")
    scaffold_robot(
        ScaffoldRequest(
            urdf=UR5, hand="ee_link", robot_id="ur5", out_dir=out, table_height=0.0, cell_size=0.1
        )
    )
    return load_robot("ur5", out)
