"""What the participant can see of the table: points on the surface's top in the demonstrations'
camera, and whether the robot at rest stands between the camera and them.

The estimation and game pages show the table through the same camera as the demonstrations,
with the robot standing still at its neutral pose, so an object (or a query point) the robot's
links cover in that picture cannot be seen, and one outside the camera's view cannot be seen
either.

`view_problems` is the start-up check built on it (`check_view` refuses with its messages); what
it holds the robot to, at its neutral pose, through the demonstrations' camera:

- the hand: its position (the hand link's origin) is in the camera's view, and the other links
  cover at most half of the hand's own meshes (their vertices; the hand's own links are the
  nearest link with meshes from the hand link up and every link below it: a gripper's palm
  and fingers). Its origin alone would not do: a planar arm's hand sits where its forearm
  ends, so the forearm's end face covers that one point of a hand that is plainly seen;
- the table: the four corners and the centre of the surface's top are in the camera's view;
- each query point: on the table, in the camera's view, and not covered by the robot at rest
  (one ray to the point itself, radius 0: a link merely close to a point does not hide it),
  unless the viewer table names it in `hidden_query_points` (a named point that is no query
  point, or that the robot does not hide, is refused too: the list stays exact).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import trimesh
import yourdfpy

from app.core.errors import ConfigError
from app.core.recordings.camera import CameraPose
from app.core.recordings.render import (
    FullConfiguration,
    base_transform,
    camera_pose,
    load_model_urdf,
)
from app.core.recordings.scene import surface_height, surface_rect
from app.core.recordings.style import (
    RobotViewerConfig,
    study_config_dir,
    viewer_config_path,
    viewer_style,
)
from app.core.robots.model import Robot

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

_HAND_COVERED = 0.5
"""The hand counts as hidden when other links cover more than this share of its vertices."""
_HAND_POINTS = 100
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
    hand: FloatArray
    """(3,) the hand (its link's origin) at the neutral pose, world frame."""
    hand_points: FloatArray
    """(K, 3) vertices of the hand's own meshes (see the module's docstring), world frame; at
    most `_HAND_POINTS`, spread over them."""
    others: trimesh.Trimesh
    """`mesh` without the hand's own links, world frame."""

    @classmethod
    def of(
        cls,
        robot: Robot,
        style: RobotViewerConfig | None = None,
        loaded: tuple[yourdfpy.URDF, FullConfiguration] | None = None,
    ) -> TableView:
        """Load `robot`'s meshes (once; or take `loaded`, `load_model_urdf`'s) and place its
        demonstrations' camera."""
        style = viewer_style(robot) if style is None else style
        urdf, full = load_model_urdf(robot) if loaded is None else loaded
        urdf.update_cfg(full(robot.neutral))
        camera = camera_pose(robot, style, np.asarray(urdf.scene.bounds, dtype=np.float64))
        R, t = base_transform(robot)
        world = np.eye(4)
        world[:3, :3], world[:3, 3] = R, t
        own = _hand_links(urdf, robot.config.ee_link)
        graph, geometry = urdf.scene.graph, urdf.scene.geometry
        parts: list[tuple[bool, trimesh.Trimesh]] = []
        for node in graph.nodes_geometry:
            T, name = graph[node]
            part = geometry[name]
            if isinstance(part, trimesh.Trimesh):
                mine = graph.transforms.parents[node] in own
                parts.append((mine, part.copy().apply_transform(world @ T)))
        meshes = [
            _joined([m for _, m in parts]),
            _joined([m for mine, m in parts if not mine]),
        ]
        hand = robot.chain.positions(np.asarray(robot.neutral, dtype=np.float64)[None])[0]
        hand = np.asarray(hand @ R.T + t, dtype=np.float64)
        own_vertices = np.asarray(_joined([m for mine, m in parts if mine]).vertices)
        if len(own_vertices) == 0:  # a hand without meshes: its position stands for it
            own_vertices = hand[None]
        step = max(1, len(own_vertices) // _HAND_POINTS)
        return cls(
            robot,
            style,
            meshes[0],
            np.asarray(camera.position),
            camera,
            hand,
            np.asarray(own_vertices[::step], dtype=np.float64),
            meshes[1],
        )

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

    def hand_in_view(self) -> bool:
        """Whether the camera's picture holds the hand at rest."""
        screen, depth = self.camera.project(self.hand[None], self.style.camera.aspect)
        return bool(depth[0] > 0 and (np.abs(screen[0]) <= 1.0).all())

    def hand_covered(self) -> float:
        """The share of the hand's own mesh vertices that another link hides from the camera."""
        return float(self._blocked(self.hand_points, self.others).mean())

    def _blocked(self, targets: FloatArray, mesh: trimesh.Trimesh | None = None) -> BoolArray:
        mesh = self.mesh if mesh is None else mesh
        if len(targets) == 0 or len(mesh.faces) == 0:
            return np.zeros(len(targets), dtype=bool)
        rays = targets - self.camera_position
        length = np.linalg.norm(rays, axis=1)
        dirs = rays / length[:, None]
        origins = np.repeat(self.camera_position[None], len(targets), axis=0)
        hits, ray_index, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
        out = np.zeros(len(targets), dtype=bool)
        if len(hits):
            d = np.linalg.norm(hits - self.camera_position, axis=1)
            out[ray_index[d < length[ray_index] - _EPS]] = True
        return out


def _joined(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    out = trimesh.util.concatenate(meshes) if meshes else trimesh.Trimesh()
    assert isinstance(out, trimesh.Trimesh)
    return out


def _hand_links(urdf: yourdfpy.URDF, hand: str) -> set[str]:
    """The hand's own links: the nearest link with meshes from `hand` towards the root (`hand`
    itself when it has some) and every link below that one."""
    parent = {j.child: j.parent for j in urdf.robot.joints}
    visuals = {link.name: bool(link.visuals) for link in urdf.robot.links}
    top = hand
    while not visuals.get(top, False) and top in parent:
        top = parent[top]
    if not visuals.get(top, False):
        top = hand
    children: dict[str, list[str]] = {}
    for j in urdf.robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    out, todo = set(), [top]
    while todo:
        link = todo.pop()
        out.add(link)
        todo += children.get(link, [])
    return out


def _xy(p: npt.ArrayLike) -> str:
    x, y = np.asarray(p, dtype=np.float64)
    return f"({x:.3f}, {y:.3f})"


def view_problems(view: TableView) -> list[str]:
    """What the participant would not see of the robot's hand, table and query points (the
    module's docstring says what is held), one line each, naming the robot; empty when all is
    seen."""
    robot, style = view.robot, view.style
    name = f"robot {robot.id}"
    out: list[str] = []
    if not view.hand_in_view():
        out.append(f"{name}: the hand at rest is outside the camera's view")
    elif (covered := view.hand_covered()) > _HAND_COVERED:
        out.append(
            f"{name}: the hand at rest is hidden by the robot's other links from the camera "
            f"({covered:.0%} of it)"
        )
    x0, x1, y0, y1 = surface_rect(robot, style.surface)
    table = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [(x0 + x1) / 2, (y0 + y1) / 2]])
    seen = view.in_view(table)
    if not seen.any():
        out.append(f"{name}: the table is outside the camera's view")
    else:
        for p, ok in zip(table, seen, strict=True):
            if not ok:
                out.append(f"{name}: the table's point {_xy(p)} is outside the camera's view")
    qp = robot.config.query_points
    xy = np.array([(x, y) for y in qp.y for x in qp.x], dtype=np.float64).reshape(-1, 2)
    accepted = np.array(style.hidden_query_points, dtype=np.float64).reshape(-1, 2)
    on, inside, hidden = view.on_table(xy), view.in_view(xy), view.hidden(xy)
    for k, p in enumerate(xy):
        named = bool(len(accepted)) and bool((np.abs(accepted - p).max(axis=1) < 1e-6).any())
        if not on[k]:
            out.append(f"{name}: query point {_xy(p)} is off the table")
        elif not inside[k]:
            out.append(f"{name}: query point {_xy(p)} is outside the camera's view")
        elif hidden[k] and not named:
            out.append(
                f"{name}: query point {_xy(p)} is hidden by the robot at rest from the camera"
            )
    for p in accepted:
        match = np.abs(xy - p).max(axis=1) < 1e-6
        if not match.any():
            out.append(f"{name}: hidden_query_points names {_xy(p)}, which is no query point")
        elif not hidden[match].any():
            out.append(
                f"{name}: hidden_query_points names {_xy(p)}, which the robot at rest does not "
                "hide; leave it out"
            )
    return out


def check_view(view: TableView) -> None:
    """Refuse a robot whose camera or table hides what the participant must see.

    Raises:
        ConfigError: naming the viewer file, the robot, and each thing hidden.
    """
    problems = view_problems(view)
    if problems:
        rid = view.robot.id
        where = viewer_config_path(study_config_dir(view.robot))
        lines = [f"{where}: field '{rid}': {line}" for line in problems]
        lines[-1] += (
            f"; move the camera ([{rid}.camera]) or the table ([{rid}.surface]), or the query "
            "points in the robot file"
        )
        raise ConfigError("\n".join(lines))
