"""Recording a demonstration: a small motion file the study's own browser player plays.

A recording is gzip-compressed JSON (format `FORMAT`) that names its robot's model (the glTF
binary of `app.core.recordings.scene.robot_model`, written once per robot and shared by all its
recordings) and carries only what changes: the moving joints' values and the hand's position
at every frame, the target, the trail's style and the camera. Nothing here runs a server.

Timeline of a recording (s): [0, hold_start] the robot still at the start configuration;
(hold_start, hold_start + duration] one frame every 1/fps (rounded so the motion lasts exactly
`demo.duration`), the joints linearly interpolated between the demonstration's equally spaced
waypoints; then `hold_end` still at the last configuration, during which the trail fades out.
The player plays it once and stops on the last frame.

Frames: the URDF root frame is placed in the viewer's world by the robot file's `base_pose`;
the model, the hand, the trail's surface and the target are in the root frame, the camera in
the world frame.
"""

from __future__ import annotations

import gzip
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import yourdfpy

from app.core.errors import CalibrateError
from app.core.planning.demonstration import Demonstration
from app.core.recordings.camera import CameraPose, direction, frame_points
from app.core.recordings.scene import (
    LIFT,
    grid_corners,
    plane_rotation,
    robot_model,
    surface_height,
    surface_rect,
)
from app.core.recordings.style import RobotViewerConfig, viewer_style
from app.core.robots.model import Robot
from app.core.robots.urdf import load_urdf

FloatArray = npt.NDArray[np.float64]

FORMAT = "calibrate-motion/1"
"""Names the recording format; the player refuses any other."""


class RecordingFormatError(CalibrateError):
    """Bytes that are not a readable recording."""


def motion_frames(duration: float, fps: int) -> int:
    """Number of motion frames after the start pose: the motion's duration at `fps`, rounded
    up, so frames are at most 1/fps apart and the last lands exactly at the end."""
    return max(1, math.ceil(duration * fps - 1e-9))


def recording_duration(demo: Demonstration, style: RobotViewerConfig) -> float:
    """Playback length of `demo`'s recording (s): the holds plus the motion."""
    return style.hold_start + demo.duration + style.hold_end


def _check(robot: Robot, demo: Demonstration) -> FloatArray:
    q = np.asarray(demo.q, dtype=np.float64)
    if tuple(demo.joint_names) != robot.chain.joint_names:
        raise ValueError(
            f"demonstration moves {list(demo.joint_names)} but {robot.id} moves "
            f"{list(robot.chain.joint_names)}"
        )
    if q.ndim != 2 or q.shape[1] != robot.n_joints or q.shape[0] < 2:
        raise ValueError(
            f"demonstration q must have shape (N >= 2, {robot.n_joints}), got {q.shape}"
        )
    if not (np.all(np.isfinite(q)) and math.isfinite(demo.duration) and demo.duration > 0):
        raise ValueError("demonstration q and duration must be finite, duration > 0")
    if np.shape(demo.target) != (2,):
        raise ValueError(f"demonstration target must have shape (2,), got {np.shape(demo.target)}")
    return q


def sample_trajectory(q: FloatArray, duration: float, times: FloatArray) -> FloatArray:
    """Joint values (T, n) at `times` (T,) of a trajectory `q` (N, n) whose waypoints are
    equally spaced over `duration`; linear between waypoints."""
    knots = np.linspace(0.0, duration, len(q))
    return np.column_stack([np.interp(times, knots, q[:, j]) for j in range(q.shape[1])])


class FullConfiguration:
    """Maps the moving joints' values to a configuration of every actuated URDF joint, the
    others held at the robot file's `fixed_joints` (0 when not listed)."""

    def __init__(self, robot: Robot, urdf: yourdfpy.URDF) -> None:
        names = list(urdf.actuated_joint_names)
        missing = [j for j in robot.chain.joint_names if j not in names]
        if missing:
            raise ValueError(f"{robot.urdf_path}: moving joints {missing} are not actuated")
        fixed = robot.config.fixed_joints
        self.rest = np.array([fixed.get(j, 0.0) for j in names], dtype=np.float64)
        self.index = np.array([names.index(j) for j in robot.chain.joint_names])

    def __call__(self, q: FloatArray) -> FloatArray:
        full = self.rest.copy()
        full[self.index] = q
        return full


def base_transform(robot: Robot) -> tuple[FloatArray, FloatArray]:
    """Rotation (3, 3) and translation (3,) of the root frame in the world frame."""
    # Imported on use: the viser package imports all of itself (docs/benchmarks.md), and a
    # server whose recordings are all on disk never renders.
    import viser.transforms as vtf

    bp = robot.config.base_pose
    R = np.asarray(vtf.SO3.from_rpy_radians(*bp.rpy).as_matrix(), dtype=np.float64)
    return R, np.asarray(bp.xyz, dtype=np.float64)


def camera_pose(
    robot: Robot, style: RobotViewerConfig, robot_bounds: FloatArray | None = None
) -> CameraPose:
    """The fixed camera of `robot`'s demonstrations, in the world frame.

    Args:
        robot: the robot.
        style: its viewer table.
        robot_bounds: the robot's visual bounding box at its neutral pose, root frame, (2, 3)
            as (min, max); framed too when given and `camera.frame_robot` is set.
    """
    cam = style.camera
    R_base, t_base = base_transform(robot)
    R_plane = plane_rotation(robot)
    top = surface_height(robot, style.surface)
    x0, x1, y0, y1 = surface_rect(robot, style.surface)
    surface = robot.from_plane(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), top)
    pts = np.concatenate([grid_corners(robot, 0.0), surface])
    if cam.frame_robot and robot_bounds is not None:
        lo, hi = robot_bounds
        box = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        if cam.robot_frame_height is not None:
            # Clip along the plane's normal: corners above the cap come down to it.
            local = robot.to_plane(box)
            local[:, 2] = np.minimum(local[:, 2], cam.robot_frame_height)
            box = robot.from_plane(local[:, :2], 0.0) + local[:, 2:3] * R_plane[:, 2]
        pts = np.concatenate([pts, box])
    world = pts @ R_base.T + t_base
    toward = direction(
        math.radians(cam.azimuth_deg), math.radians(cam.elevation_deg), (R_base @ R_plane).T
    )
    look_at = None
    if cam.look_at is not None:
        look_at = robot.from_plane(np.array([cam.look_at]), 0.0)[0] @ R_base.T + t_base
    return frame_points(
        world,
        toward_camera=toward,
        up=R_base @ R_plane[:, 2],
        fov=math.radians(cam.fov_deg),
        aspect=cam.aspect,
        margin=cam.margin,
        look_at=look_at,
        distance=cam.distance,
    )


def surface_homography(robot: Robot, style: RobotViewerConfig, camera: CameraPose) -> FloatArray:
    """The (3, 3) homography from plane coordinates (x, y, 1) on the surface's top (where the
    grid's outline, the target and the trail are drawn) to `camera`'s homogeneous normalised
    screen coordinates at the view's aspect `style.camera.aspect` (x right, y up, -1..1).

    The estimation and game canvases draw the plane through it, so a cell is where the
    participant saw that part of the table in the demonstrations."""
    R_base, t_base = base_transform(robot)
    pts = robot.from_plane(
        np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), surface_height(robot, style.surface)
    )
    world = pts @ R_base.T + t_base
    return camera.plane_homography(
        world[0], world[1] - world[0], world[2] - world[0], style.camera.aspect
    )


def _round(a: FloatArray, decimals: int) -> list[Any]:
    out: list[Any] = np.round(np.asarray(a, dtype=np.float64), decimals).tolist()
    return out


@dataclass(frozen=True)
class RigJoint:
    """A URDF joint whose child link's node a recording moves.

    Attributes:
        node: the child link, the model's node to pose.
        kind: "revolute" (also continuous) or "prismatic".
        origin: the joint's origin in its parent link, (4, 4).
        axis: the joint's axis in its origin frame, (3,).
    """

    node: str
    kind: str
    origin: FloatArray
    axis: FloatArray


def rig(
    urdf: yourdfpy.URDF, moving: tuple[str, ...]
) -> tuple[list[RigJoint], FloatArray, FloatArray]:
    """The joints a recording moves (the robot's moving joints and any joint mimicking one).

    Returns:
        The joints, and the (J, n) multiplier and (J,) offset that give their values from the
        moving joints' values q (n,): value = multiplier @ q + offset.
    """
    joints: list[RigJoint] = []
    rows: list[FloatArray] = []
    offsets: list[float] = []
    for joint in urdf.robot.joints:
        source = joint.name if joint.name in moving else None
        multiplier, offset = 1.0, 0.0
        if joint.mimic is not None and joint.mimic.joint in moving:
            source = joint.mimic.joint
            multiplier, offset = float(joint.mimic.multiplier), float(joint.mimic.offset)
        if source is None:
            continue
        if joint.type not in ("revolute", "continuous", "prismatic"):
            raise ValueError(f"joint {joint.name!r} of type {joint.type!r} cannot be animated")
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=np.float64)
        axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), np.float64)
        joints.append(
            RigJoint(
                node=joint.child,
                kind="prismatic" if joint.type == "prismatic" else "revolute",
                origin=origin,
                axis=axis / np.linalg.norm(axis),
            )
        )
        row = np.zeros(len(moving))
        row[moving.index(source)] = multiplier
        rows.append(row)
        offsets.append(offset)
    return joints, np.asarray(rows).reshape(len(joints), len(moving)), np.asarray(offsets)


def load_model_urdf(robot: Robot) -> tuple[yourdfpy.URDF, FullConfiguration]:
    """The robot's URDF with its meshes, and the map to its full configuration."""
    urdf = load_urdf(robot.urdf_path, load_meshes=True)
    return urdf, FullConfiguration(robot, urdf)


def render_model(robot: Robot, style: RobotViewerConfig | None = None) -> bytes:
    """The glTF binary every recording of `robot` is played on (its meshes at the neutral
    pose, the surface and the grid's outline); see `app.core.recordings.scene.robot_model`."""
    style = viewer_style(robot) if style is None else style
    urdf, full = load_model_urdf(robot)
    return robot_model(robot, urdf, full(robot.neutral), style)


def _neutral_bounds(robot: Robot, urdf: yourdfpy.URDF, full: FullConfiguration) -> FloatArray:
    urdf.update_cfg(full(robot.neutral))
    return np.asarray(urdf.scene.bounds, dtype=np.float64)


class Recorder:
    """Renders `robot`'s demonstrations; loads the robot's URDF and meshes once (or takes
    `loaded`, `load_model_urdf`'s, shared with a `TableView`)."""

    def __init__(
        self,
        robot: Robot,
        style: RobotViewerConfig | None = None,
        loaded: tuple[yourdfpy.URDF, FullConfiguration] | None = None,
    ) -> None:
        self.robot = robot
        self.style = viewer_style(robot) if style is None else style
        self._urdf, self._full = load_model_urdf(robot) if loaded is None else loaded
        self.camera = camera_pose(robot, self.style, _neutral_bounds(robot, self._urdf, self._full))
        self._rig, self._mult, self._offset = rig(self._urdf, robot.chain.joint_names)

    def model(self) -> bytes:
        """The robot's model (see `render_model`)."""
        return robot_model(self.robot, self._urdf, self._full(self.robot.neutral), self.style)

    def still(self, *, model: str) -> bytes:
        """A recording of the robot standing still at its neutral pose, without target or
        trail: the estimation and game pages' picture of the robot, drawn by the player from
        the demonstrations' camera. It also carries `plane.homography` (see
        `surface_homography`), so the pages map the plane through the camera it was drawn with.
        """
        neutral = np.asarray(self.robot.neutral, dtype=np.float64)
        values = np.stack([neutral, neutral]) @ self._mult.T + self._offset
        hand = self.robot.chain.positions(np.stack([neutral, neutral]))
        body = self._body(model, duration=0.0, hold_start=0.0, dt=1.0)
        body |= {
            "q": _round(values, 4),
            "hand": _round(hand, 4),
            "target": None,
            "trail": None,
            "plane": {
                "height": surface_height(self.robot, self.style.surface),
                "homography": _round(surface_homography(self.robot, self.style, self.camera), 9),
            },
        }
        return gzip.compress(json.dumps(body, separators=(",", ":")).encode(), 9, mtime=0)

    def _body(self, model: str, *, duration: float, hold_start: float, dt: float) -> dict[str, Any]:
        """What every recording of the robot shares: the model, the timeline, the camera, the
        robot's placement, its rig and the surface."""
        import viser.transforms as vtf  # on use, as in `base_transform`

        robot, style, cam = self.robot, self.style, self.camera
        R_base, t_base = base_transform(robot)
        top = surface_height(robot, style.surface)
        return {
            "format": FORMAT,
            "robot": robot.id,
            "model": model,
            "duration": duration,
            "hold_start": hold_start,
            "dt": dt,
            "camera": {
                "position": _round(cam.position, 5),
                "look_at": _round(cam.look_at, 5),
                "up": _round(cam.up, 6),
                "fov_deg": math.degrees(cam.fov),
                "aspect": style.camera.aspect,
            },
            "base": {
                "position": _round(t_base, 6),
                "wxyz": _round(np.asarray(vtf.SO3.from_matrix(R_base).wxyz), 8),
            },
            "rig": [
                {
                    "node": j.node,
                    "kind": j.kind,
                    "origin": _round(j.origin.reshape(-1), 8),
                    "axis": _round(j.axis, 8),
                }
                for j in self._rig
            ],
            "surface": {
                "point": _round(robot.from_plane(np.zeros((1, 2)), top + 2 * LIFT)[0], 6),
                "normal": _round(plane_rotation(robot)[:, 2], 8),
                "color": list(style.surface.color),
            },
        }

    def render(self, demo: Demonstration, *, model: str, trail: bool | None = None) -> bytes:
        """The recording of `demo`, played on the model file named `model` (a name next to
        the recording, or a URL relative to it)."""
        robot, style = self.robot, self.style
        q = _check(robot, demo)
        show_trail = style.trail.enabled if trail is None else trail
        n_motion = motion_frames(demo.duration, style.fps)
        dt = demo.duration / n_motion
        q_frames = sample_trajectory(
            q, demo.duration, dt * np.arange(n_motion + 1, dtype=np.float64)
        )
        hands = robot.chain.positions(q_frames)
        values = q_frames @ self._mult.T + self._offset
        R_plane = plane_rotation(robot)
        top = surface_height(robot, style.surface)
        target = robot.from_plane(
            np.asarray(demo.target, dtype=np.float64)[None], top + style.target.height / 2
        )[0]
        body = self._body(
            model, duration=recording_duration(demo, style), hold_start=style.hold_start, dt=dt
        )
        body |= {
            # 0.1 mrad and 0.1 mm: far below a pixel, and what keeps a recording small
            "q": _round(values, 4),
            "hand": _round(hands, 4),
            "target": {
                "position": _round(target, 5),
                "axis": _round(R_plane[:, 2], 8),
                "radius": style.target.radius,
                "height": style.target.height,
                "color": list(style.target.color),
            },
            "trail": (
                {
                    "seconds": style.trail.seconds,
                    "thickness": style.trail.thickness,
                    "color": list(style.trail.color),
                    "drop_line": style.trail.drop_line,
                    "head_radius": style.trail.head_radius,
                }
                if show_trail
                else None
            ),
        }
        raw = json.dumps(body, separators=(",", ":")).encode()
        return gzip.compress(raw, compresslevel=9, mtime=0)


def render_demonstration(
    robot: Robot,
    demo: Demonstration,
    style: RobotViewerConfig | None = None,
    *,
    model: str = "model.glb",
    trail: bool | None = None,
) -> bytes:
    """A recording of `robot` performing `demo`, for the study's browser player.

    Args:
        robot: the robot that moves.
        demo: the demonstration; `demo.q` (N, n) for `robot.chain.joint_names`, equally spaced
            over `demo.duration` s; `demo.target` (2,) in plane coordinates (m).
        style: the robot's viewer table; default: read from the study config folder the robot
            was loaded from (`params/viewer.toml`).
        model: the name of the robot's model file (`render_model`) next to the recording.
        trail: draw the fading hand trail; default: the style's `trail.enabled`.

    Returns:
        The recording's bytes (gzip-compressed JSON; serve them with `Content-Encoding: gzip`).

    Raises:
        ValueError: when `demo` does not fit `robot`.
        ConfigError: when the viewer file or the URDF cannot be loaded.
    """
    return Recorder(robot, style).render(demo, model=model, trail=trail)


def read_motion(data: bytes) -> dict[str, Any]:
    """Decode a recording (for checks and tests).

    Raises:
        RecordingFormatError: when `data` is not a recording of this format.
    """
    try:
        body = json.loads(gzip.decompress(data))
    except (OSError, EOFError, ValueError) as exc:
        raise RecordingFormatError(f"not a readable recording: {exc}") from exc
    if not isinstance(body, dict) or body.get("format") != FORMAT:
        raise RecordingFormatError(f"not a {FORMAT} recording")
    return body
