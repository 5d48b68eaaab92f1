"""Which table points the participant sees: the robot at rest covers the cells under its arm; the
start-up check refuses a camera or table that hides the hand, the table or a query point."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.core.errors import ConfigError
from app.core.recordings.style import RobotViewerConfig, viewer_style
from app.core.recordings.visibility import TableView, check_view, view_problems
from app.core.robots.model import Robot, load_robot
from app.core.robots.outline import arm_outline


def _distance_to_arm(points: np.ndarray, joints: np.ndarray) -> np.ndarray:
    a, b = joints[:-1], joints[1:]
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    nearest = a + t[..., None] * ab
    out: np.ndarray = np.linalg.norm(points[:, None] - nearest, axis=-1).min(axis=1)
    return out


def test_the_arm_at_rest_hides_the_cells_under_it_and_no_others() -> None:
    robot = load_robot("robot_a")
    view = TableView.of(robot)
    joints = np.array(arm_outline(robot))
    cells = robot.grid.centres().reshape(-1, 2)
    hidden = view.hidden(cells)
    # The links cover cells along the whole arm (seen a little from the side, the covered
    # cells lie beside the links' outline from above), and nothing far from it.
    near = _distance_to_arm(cells, joints)
    assert hidden.sum() >= 20
    assert near[hidden].max() < 0.03
    for a, b in itertools.pairwise(joints):
        mid = (a + b) / 2
        assert np.linalg.norm(cells[hidden] - mid, axis=1).min() < 0.02
    # Every cell of the grid is on the table and in the camera's view; far points are not.
    assert view.on_table(cells).all() and view.in_view(cells).all()
    assert not view.on_table(np.array([[5.0, 5.0]])).any()
    assert not view.in_view(np.array([[50.0, 50.0]])).any()
    # An object's size: more cells are partly covered than wholly.
    assert view.hidden(cells, radius=0.01).sum() > hidden.sum()


def _style(robot: Robot, **camera: object) -> RobotViewerConfig:
    style = viewer_style(robot)
    return style.model_copy(update={"camera": style.camera.model_copy(update=camera)})


def test_the_shipped_robots_show_the_hand_the_table_and_every_query_point(robot: Robot) -> None:
    assert view_problems(TableView.of(robot)) == []


def test_the_ur5_scaffold_shows_them_too(ur5: Robot) -> None:
    view = TableView.of(ur5)
    assert view_problems(view) == []
    assert view.hand_in_view() and view.hand_covered() == 0.0


def test_a_camera_behind_the_robot_is_refused_naming_the_hidden_query_points() -> None:
    pr2 = load_robot("pr2")
    view = TableView.of(pr2, _style(pr2, azimuth_deg=180.0, elevation_deg=45.0))
    with pytest.raises(ConfigError) as err:
        check_view(view)
    message = str(err.value)
    assert "params/viewer.toml: field 'pr2': " in message
    assert (
        "robot pr2: query point (0.420, -0.580) is hidden by the robot at rest from the camera"
        in message
    )
    assert "move the camera ([pr2.camera])" in message
    # Lower still, the robot's body covers its own hand.
    low = TableView.of(pr2, _style(pr2, azimuth_deg=180.0, elevation_deg=30.0))
    assert "robot pr2: the hand at rest is hidden by the robot's other links" in "\n".join(
        view_problems(low)
    )


def test_a_camera_looking_away_from_the_table_is_refused() -> None:
    pr2 = load_robot("pr2")
    problems = view_problems(TableView.of(pr2, _style(pr2, look_at=(5.0, 5.0), distance=1.0)))
    assert "robot pr2: the table is outside the camera's view" in problems
    assert "robot pr2: the hand at rest is outside the camera's view" in problems
    assert "robot pr2: query point (0.420, -0.980) is outside the camera's view" in problems


def test_hidden_query_points_are_named_one_by_one_and_only_when_hidden() -> None:
    robot = load_robot("robot_a")
    style = viewer_style(robot)
    assert len(style.hidden_query_points) == 2
    bare = TableView.of(robot, style.model_copy(update={"hidden_query_points": []}))
    assert view_problems(bare) == [
        "robot robot_a: query point (0.035, 0.090) is hidden by the robot at rest from the camera",
        "robot robot_a: query point (-0.035, 0.145) is hidden by the robot at rest from the camera",
    ]
    extra = [*style.hidden_query_points, (0.175, -0.075), (0.5, 0.5)]
    named = TableView.of(robot, style.model_copy(update={"hidden_query_points": extra}))
    assert view_problems(named) == [
        "robot robot_a: hidden_query_points names (0.175, -0.075), which the robot at rest "
        "does not hide; leave it out",
        "robot robot_a: hidden_query_points names (0.500, 0.500), which is no query point",
    ]
