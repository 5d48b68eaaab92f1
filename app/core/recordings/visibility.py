"""What the participant can see of the table: points on the surface's top in the demonstrations'
camera, and whether the robot at rest stands between the camera and them.

The estimation and game pages show the table through the same camera as the demonstrations,
with the robot standing still at its neutral pose, so an object (or a query point) the robot's
links cover in that picture cannot be seen, and one outside the camera's view cannot be seen
either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import trimesh

from app.core.recordings.camera import CameraPose
from app.core.recordings.render import base_transform, camera_pose, load_model_urdf
from app.core.recordings.scene import surface_height, surface_rect
from app.core.recordings.style import RobotViewerConfig, viewer_style
from app.core.robots.model import Robot

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_EPS = 1e-4
"""A hit this close (m) to the point itself is the point's own surface, not a cover."""


@dataclass(frozen=True)
class TableView:
    """The robot at rest and its camera, to ask which table points a participant sees."""

    robot: Robot
    style: RobotViewerConfig
    mesh: trimesh.Trimesh
    """The robot's visual meshes at its neutral pose, world frame."""
    camera_position: FloatArray
    """(3,), world frame."""
    camera: CameraPose
    """The demonstrations' camera."""

    @classmethod
    def of(cls, robot: Robot, style: RobotViewerConfig | None = None) -> TableView:
        """Load `robot`'s meshes (once) and place its demonstrations' camera."""
        style = viewer_style(robot) if style is None else style
        urdf, full = load_model_urdf(robot)
        urdf.update_cfg(full(robot.neutral))
        camera = camera_pose(robot, style, np.asarray(urdf.scene.bounds, dtype=np.float64))
        mesh = urdf.scene.to_mesh()
        R, t = base_transform(robot)
        world = np.eye(4)
        world[:3, :3], world[:3, 3] = R, t
        mesh.apply_transform(world)
        return cls(robot, style, mesh, np.asarray(camera.position), camera)

    def world_points(self, xy: npt.ArrayLike) -> FloatArray:
        """Plane points (M, 2) on the surface's top, in the world frame (M, 3)."""
        height = surface_height(self.robot, self.style.surface)
        R, t = base_transform(self.robot)
        root = self.robot.from_plane(np.asarray(xy, dtype=np.float64).reshape(-1, 2), height)
        out: FloatArray = root @ R.T + t
        return out

    def on_table(self, xy: npt.ArrayLike) -> BoolArray:
        """Which plane points (M, 2) lie on the surface (inside its rectangle)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x0, x1, y0, y1 = surface_rect(self.robot, self.style.surface)
        return (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)

    def in_view(self, xy: npt.ArrayLike) -> BoolArray:
        """Which plane points (M, 2) the camera's picture holds (in front, inside its edges)."""
        screen, depth = self.camera.project(self.world_points(xy), self.style.camera.aspect)
        return np.asarray((depth > 0) & (np.abs(screen) <= 1.0).all(axis=1), dtype=bool)

    def hidden(self, xy: npt.ArrayLike, *, radius: float = 0.0) -> BoolArray:
        """Which plane points (M, 2) the robot at rest covers from the camera.

        With `radius` > 0 a point counts as covered when any of five rays, to the point and to
        four points `radius` from it on the table, is blocked: an object of that size is
        partly hidden.
        """
        centres = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        offsets = np.array([[0.0, 0.0]])
        if radius > 0:
            offsets = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]]) * radius
        out = np.zeros(len(centres), dtype=bool)
        for d in offsets:
            targets = self.world_points(centres + d)
            out |= self._blocked(targets)
        return out

    def _blocked(self, targets: FloatArray) -> BoolArray:
        if len(targets) == 0 or len(self.mesh.faces) == 0:
            return np.zeros(len(targets), dtype=bool)
        rays = targets - self.camera_position
        length = np.linalg.norm(rays, axis=1)
        dirs = rays / length[:, None]
        origins = np.repeat(self.camera_position[None], len(targets), axis=0)
        hits, ray_index, _ = self.mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
        out = np.zeros(len(targets), dtype=bool)
        if len(hits):
            d = np.linalg.norm(hits - self.camera_position, axis=1)
            out[ray_index[d < length[ray_index] - _EPS]] = True
        return out
