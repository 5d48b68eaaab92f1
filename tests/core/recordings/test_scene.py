"""The still scene: floor and table never coincide, whatever the robot's mounting."""

from __future__ import annotations

import pytest

from app.core.recordings.scene import LEG_ROOM, floor_height, surface_meshes
from app.core.recordings.style import viewer_style
from app.core.robots.model import Robot, load_robot

MARGIN = 0.25
"""The least height (m) of a table's top above the floor's top."""


def _check_floor(robot: Robot) -> None:
    surface = viewer_style(robot).surface
    meshes = surface_meshes(robot, surface)
    if surface.kind != "table":
        assert "floor" not in meshes  # a board lies in the void, under nothing
        return
    top = meshes["surface_top"].bounds[1, 2]
    floor = meshes["floor"].bounds[1, 2]
    assert top - floor >= MARGIN, (robot.id, top, floor)
    legs = [m for name, m in meshes.items() if name.startswith("surface_leg")]
    assert len(legs) == 4
    for leg in legs:  # drawn from under the table top down to the floor
        assert leg.bounds[0, 2] == pytest.approx(floor)
        assert leg.bounds[1, 2] == pytest.approx(top - surface.thickness)


def test_the_floor_lies_well_below_each_shipped_robots_table(robot: Robot) -> None:
    _check_floor(robot)


def test_a_table_mounted_arm_stands_on_a_floor_a_table_height_down(ur5: Robot) -> None:
    # The UR5's table top is at its root's z = 0: the floor there would cover the table.
    _check_floor(ur5)
    assert floor_height(ur5, viewer_style(ur5).surface) == pytest.approx(-0.75)


def test_the_pr2_stands_on_its_root_frames_floor() -> None:
    # unchanged: its table top is well above the floor its base stands on
    pr2 = load_robot("pr2")
    meshes = surface_meshes(pr2, viewer_style(pr2).surface)
    assert meshes["floor"].bounds[1, 2] == pytest.approx(0.0)
    assert meshes["surface_top"].bounds[1, 2] > LEG_ROOM
