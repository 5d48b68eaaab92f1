"""The still parts of a demonstration's scene: the surface, the grid's outline, the target.

Everything is placed in the robot's root frame (the URDF root link), relative to the study
plane: "height" is along the plane's normal, negative below it. The surface's top lies
`below_plane` (default: the robot's `plane.hover_height`) under the plane, which for the PR2
puts the table top 10 cm under the gripper's hover plane and for the 2-link arms puts a board
just under the arm.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import viser
import viser.transforms as vtf

from app.robots.model import Robot
from app.viewer.config import SurfaceConfig, TargetConfig

FloatArray = npt.NDArray[np.float64]

LIFT = 0.001
"""Lines drawn on the surface float this far above it (m), so they never z-fight with it."""

_LEG_SIDE = 0.04
_FLOOR_SIZE = 6.0
_FLOOR_COLOR = (205, 205, 210)


def plane_rotation(robot: Robot) -> FloatArray:
    """Rotation (3, 3) whose columns are the plane's x axis, y axis and normal (root frame)."""
    p = robot.config.plane
    u, v = np.asarray(p.u_axis, dtype=np.float64), np.asarray(p.v_axis, dtype=np.float64)
    return np.column_stack([u, v, np.cross(u, v)])


def surface_height(robot: Robot, surface: SurfaceConfig) -> float:
    """Height of the surface's top relative to the study plane (m, <= 0)."""
    below = surface.below_plane
    return -(robot.config.plane.hover_height if below is None else below)


def surface_rect(robot: Robot, surface: SurfaceConfig) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the surface in plane coordinates (m)."""
    x0, x1, y0, y1 = robot.grid.extent
    mx0, mx1, my0, my1 = surface.margin
    return x0 - mx0, x1 + mx1, y0 - my0, y1 + my1


def grid_corners(robot: Robot, height: float) -> FloatArray:
    """The grid's four outer corners at `height` above the plane, root frame, shape (4, 3)."""
    x0, x1, y0, y1 = robot.grid.extent
    xy = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return robot.from_plane(xy, height)


def _wxyz(rotation: FloatArray) -> FloatArray:
    return np.asarray(vtf.SO3.from_matrix(rotation).wxyz, dtype=np.float64)


def add_surface(scene: viser.SceneApi, name: str, robot: Robot, surface: SurfaceConfig) -> None:
    """The board or table top; a table also gets legs down to the root frame's floor (z = 0)
    and the floor, which is what makes the PR2's scene read as a room rather than a void."""
    top = surface_height(robot, surface)
    x0, x1, y0, y1 = surface_rect(robot, surface)
    R = plane_rotation(robot)
    centre = robot.from_plane(
        np.array([[(x0 + x1) / 2, (y0 + y1) / 2]]), top - surface.thickness / 2
    )
    scene.add_box(
        f"{name}/top",
        color=surface.color,
        dimensions=(x1 - x0, y1 - y0, surface.thickness),
        wxyz=_wxyz(R),
        position=centre[0],
        cast_shadow=False,
    )
    if surface.kind != "table":
        return
    inset = _LEG_SIDE
    legs_xy = np.array(
        [
            [x0 + inset, y0 + inset],
            [x1 - inset, y0 + inset],
            [x1 - inset, y1 - inset],
            [x0 + inset, y1 - inset],
        ]
    )
    under = robot.from_plane(legs_xy, top - surface.thickness)
    for k, foot in enumerate(under):
        length = float(foot[2])
        if length <= 0.0:  # a surface at or below the floor needs no legs
            continue
        scene.add_box(
            f"{name}/leg{k}",
            color=surface.color,
            dimensions=(_LEG_SIDE, _LEG_SIDE, length),
            position=(float(foot[0]), float(foot[1]), length / 2),
            cast_shadow=False,
        )
    # An opaque floor rather than viser's grid: the grid is drawn over the robot's meshes.
    scene.add_box(
        f"{name}/floor",
        color=_FLOOR_COLOR,
        dimensions=(_FLOOR_SIZE, _FLOOR_SIZE, 0.01),
        position=(0.0, 0.0, -0.005),
        cast_shadow=False,
    )


def add_outline(scene: viser.SceneApi, name: str, robot: Robot, surface: SurfaceConfig) -> None:
    """The grid's outer edge drawn on the surface: the region the estimation page asks about."""
    if surface.outline_color is None:
        return
    c = grid_corners(robot, surface_height(robot, surface) + LIFT)
    segments = np.stack([c, np.roll(c, -1, axis=0)], axis=1)
    scene.add_line_segments(
        name, segments, colors=surface.outline_color, thickness=surface.outline_thickness
    )


def add_target(
    scene: viser.SceneApi,
    name: str,
    robot: Robot,
    surface: SurfaceConfig,
    target: TargetConfig,
    xy: FloatArray,
) -> None:
    """An upright cylinder standing on the surface at plane point `xy` (2,)."""
    top = surface_height(robot, surface)
    centre = robot.from_plane(np.asarray(xy, dtype=np.float64)[None], top + target.height / 2)
    scene.add_cylinder(
        name,
        radius=target.radius,
        height=target.height,
        color=target.color,
        wxyz=_wxyz(plane_rotation(robot)),
        position=centre[0],
        radial_segments=24,
    )
