"""The still parts of a demonstration's scene: the robot, the surface, the grid's outline.

Everything is placed in the robot's root frame (the URDF root link), relative to the study
plane: "height" is along the plane's normal, negative below it. The surface's top lies
`below_plane` (default: the robot's `plane.hover_height`) under the plane, which for the PR2
puts the table top 10 cm under the gripper's hover plane and for the 2-link arms puts a board
just under the arm.

The robot and its surroundings are one glTF binary per robot (`robot_model`), written once and
shared by every recording of that robot; a recording carries only what moves.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import trimesh
import yourdfpy

from app.core.recordings.style import RobotViewerConfig, SurfaceConfig
from app.core.robots.model import Robot

FloatArray = npt.NDArray[np.float64]

LIFT = 0.001
"""Lines drawn on the surface float this far above it (m), so they never z-fight with it."""

_LEG_SIDE = 0.04
TABLE_HEIGHT = 0.75
"""A standard table's height (m): how far below its top a table stands on the floor when the
root frame's z = 0 cannot be the floor."""
LEG_ROOM = 0.3
"""The least height (m) of a table's top above the root frame's z = 0 for that plane to be the
floor it stands on."""
_FLOOR_SIZE = 6.0
_FLOOR_COLOR = (205, 205, 210)
_UNCOLOURED = (176, 178, 184)
"""Colour of URDF meshes that name no material (most of the PR2's)."""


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


def _box(
    extents: tuple[float, float, float],
    rotation: FloatArray,
    centre: FloatArray,
    rgb: tuple[int, ...],
) -> trimesh.Trimesh:
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = centre
    box = trimesh.creation.box(extents=extents, transform=T)
    box.visual.face_colors = (*rgb, 255)
    return box


def floor_height(robot: Robot, surface: SurfaceConfig) -> float:
    """Height (root frame z, m) of the floor's top under a table.

    The root frame's z = 0 when the table's top lies at least `LEG_ROOM` above it everywhere:
    the floor a mobile robot like the PR2 stands on. Otherwise (an arm mounted on the table,
    its root on the table top, like the UR5's at z = 0) the floor lies `TABLE_HEIGHT` below the
    top's lowest corner, so floor and table never coincide whatever the robot's mounting.
    """
    x0, x1, y0, y1 = surface_rect(robot, surface)
    corners = robot.from_plane(
        np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), surface_height(robot, surface)
    )
    low = float(corners[:, 2].min())
    return 0.0 if low >= LEG_ROOM else low - TABLE_HEIGHT


def surface_meshes(robot: Robot, surface: SurfaceConfig) -> dict[str, trimesh.Trimesh]:
    """The board or table top; a table also gets the floor (`floor_height`) and legs down to
    it, which is what makes the PR2's scene read as a room rather than a void."""
    top = surface_height(robot, surface)
    x0, x1, y0, y1 = surface_rect(robot, surface)
    R = plane_rotation(robot)
    centre = robot.from_plane(
        np.array([[(x0 + x1) / 2, (y0 + y1) / 2]]), top - surface.thickness / 2
    )[0]
    out = {"surface_top": _box((x1 - x0, y1 - y0, surface.thickness), R, centre, surface.color)}
    if surface.kind != "table":
        return out
    floor = floor_height(robot, surface)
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
        length = float(foot[2]) - floor
        if length <= 0.0:  # a thick top tilted down to the floor needs no leg there
            continue
        out[f"surface_leg{k}"] = _box(
            (_LEG_SIDE, _LEG_SIDE, length),
            np.eye(3),
            np.array([foot[0], foot[1], floor + length / 2]),
            surface.color,
        )
    out["floor"] = _box(
        (_FLOOR_SIZE, _FLOOR_SIZE, 0.01),
        np.eye(3),
        np.array([0.0, 0.0, floor - 0.005]),
        _FLOOR_COLOR,
    )
    return out


def outline_meshes(robot: Robot, surface: SurfaceConfig) -> dict[str, trimesh.Trimesh]:
    """The grid's outer edge drawn on the surface: the region the estimation page asks about,
    as four flat strips `outline_thickness` wide."""
    if surface.outline_color is None:
        return {}
    w = surface.outline_thickness
    c = grid_corners(robot, surface_height(robot, surface) + LIFT)
    normal = plane_rotation(robot)[:, 2]
    out: dict[str, trimesh.Trimesh] = {}
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        along = (b - a) / np.linalg.norm(b - a)
        R = np.column_stack([along, np.cross(normal, along), normal])
        out[f"outline{k}"] = _box(
            (float(np.linalg.norm(b - a)) + w, w, LIFT), R, (a + b) / 2, surface.outline_color
        )
    return out


def robot_model(
    robot: Robot, urdf: yourdfpy.URDF, neutral: FloatArray, style: RobotViewerConfig
) -> bytes:
    """The glTF binary of `robot` at the full configuration `neutral` with its surface and the
    grid's outline, every node in the URDF's root frame.

    Nodes keep the URDF's link names, so a recording poses the arm by setting the transforms of
    its moving links' nodes.
    """
    urdf.update_cfg(neutral)
    scene: trimesh.Scene = urdf.scene.copy()
    for geometry in scene.geometry.values():
        visual = getattr(geometry, "visual", None)
        if isinstance(visual, trimesh.visual.ColorVisuals) and visual.kind is None:
            visual.face_colors = (*_UNCOLOURED, 255)
    base = scene.graph.base_frame
    for name, mesh in {
        **surface_meshes(robot, style.surface),
        **outline_meshes(robot, style.surface),
    }.items():
        scene.add_geometry(mesh, node_name=name, geom_name=name, parent_node_name=base)
    data: bytes = scene.export(file_type="glb")  # type: ignore[no-untyped-call]
    return data
