"""Rendering a demonstration into a `.viser` recording the browser client plays back.

Timeline of a recording (s): [0, hold_start] the robot still at the start configuration;
(hold_start, hold_start + duration] one frame every 1/fps (rounded so the motion lasts exactly
`demo.duration`), the joints linearly interpolated between the demonstration's equally spaced
waypoints; then `hold_end` still at the last configuration, during which the trail fades out.
The client loops back to 0 after the end.

Frames: the URDF root frame ("root") is placed in the viewer's world by the robot file's
`base_pose`; the scene, the trail and the target are built in the root frame, the camera in
the world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
import viser
import viser.transforms as vtf
import yourdfpy
from viser.extras import ViserUrdf
from viser.infra import StateSerializer

from app.planning.demonstration import Demonstration
from app.robots.model import Robot
from app.robots.urdf import load_urdf
from app.viewer.camera import CameraPose, direction, frame_points
from app.viewer.config import RobotViewerConfig, viewer_style
from app.viewer.scene import (
    LIFT,
    add_outline,
    add_surface,
    add_target,
    grid_corners,
    plane_rotation,
    surface_height,
    surface_rect,
)
from app.viewer.server import recording_server
from app.viewer.trail import HandTrail

FloatArray = npt.NDArray[np.float64]

ROOT_NODE = "/base"
"""Scene node of the URDF root frame; everything of the demonstration hangs under it."""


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


class _FullConfiguration:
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


class _ArmPoser:
    """Sets the URDF's scene frames for a configuration, touching only the moving joints.

    `ViserUrdf.update_cfg` recomputes every joint frame (81 on the PR2) each call, which
    dominates recording time although only the arm moves. After one full update at the start
    pose, only frames of the moving joints (and joints mimicking them) can change, so those are
    the only ones recomputed. This reaches into ViserUrdf's two private lists; if a viser
    release renames them, it falls back to the full update.
    """

    def __init__(self, vurdf: ViserUrdf, urdf: yourdfpy.URDF, moving: tuple[str, ...]) -> None:
        self._vurdf = vurdf
        self._urdf = urdf
        frames = getattr(vurdf, "_joint_frames", None)
        joints = getattr(vurdf, "_joint_map_values", None)
        self._pairs: list[tuple[Any, Any]] | None = None
        if isinstance(frames, list) and isinstance(joints, list) and len(frames) == len(joints):
            self._pairs = [
                (joint, frame)
                for joint, frame in zip(joints, frames, strict=True)
                if isinstance(joint, yourdfpy.Joint)
                and (
                    joint.name in moving
                    or (joint.mimic is not None and joint.mimic.joint in moving)
                )
            ]

    def pose(self, cfg: FloatArray) -> None:
        if self._pairs is None:
            self._vurdf.update_cfg(cfg)
            return
        self._urdf.update_cfg(cfg)
        for joint, frame in self._pairs:
            T = self._urdf.get_transform(joint.child, joint.parent)
            frame.wxyz = vtf.SO3.from_matrix(T[:3, :3]).wxyz
            frame.position = T[:3, 3]


def _base_transform(robot: Robot) -> tuple[FloatArray, FloatArray]:
    """Rotation (3, 3) and translation (3,) of the root frame in the world frame."""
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
    R_base, t_base = _base_transform(robot)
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


class _Clock:
    """Advances a recording to absolute times, so rounding never accumulates over frames."""

    def __init__(self, recorder: StateSerializer) -> None:
        self._recorder = recorder
        self._now = 0.0

    def advance_to(self, t: float) -> None:
        step = max(0.0, t - self._now)
        self._recorder.insert_sleep(step)
        self._now += step


def _set_camera(server: viser.ViserServer, pose: CameraPose) -> None:
    server.initial_camera.up = pose.up
    server.initial_camera.fov = pose.fov
    server.initial_camera.position = pose.position
    server.initial_camera.look_at = pose.look_at


def render_demonstration(
    robot: Robot,
    demo: Demonstration,
    style: RobotViewerConfig | None = None,
    *,
    trail: bool | None = None,
) -> bytes:
    """A `.viser` recording of `robot` performing `demo`, for the browser client's playback.

    Args:
        robot: the robot that moves (its URDF and meshes are loaded for the recording).
        demo: the demonstration; `demo.q` (N, n) for `robot.chain.joint_names`, equally spaced
            over `demo.duration` s; `demo.target` (2,) in plane coordinates (m).
        style: the robot's viewer table; default: read from the study config folder the robot
            was loaded from (`params/viewer.toml`).
        trail: draw the fading hand trail; default: the style's `trail.enabled`.

    Returns:
        The recording's bytes (write them to a `.viser` file or serve them as they are).

    Raises:
        ValueError: when `demo` does not fit `robot`.
        ConfigError: when the viewer file or the URDF cannot be loaded.
    """
    q = _check(robot, demo)
    style = viewer_style(robot) if style is None else style
    show_trail = style.trail.enabled if trail is None else trail
    urdf = load_urdf(robot.urdf_path, load_meshes=True)
    full = _FullConfiguration(robot, urdf)

    urdf.update_cfg(full(robot.neutral))
    bounds = np.asarray(urdf.scene.bounds, dtype=np.float64)
    camera = camera_pose(robot, style, bounds)

    n_motion = motion_frames(demo.duration, style.fps)
    dt = demo.duration / n_motion
    q_frames = sample_trajectory(q, demo.duration, dt * np.arange(n_motion + 1, dtype=np.float64))
    hands = robot.chain.positions(q_frames)
    top = surface_height(robot, style.surface)
    under = robot.from_plane(robot.to_plane(hands)[:, :2], top + 2 * LIFT)

    with recording_server() as server:
        scene = server.scene
        R_base, t_base = _base_transform(robot)
        scene.add_frame(
            ROOT_NODE,
            show_axes=False,
            wxyz=vtf.SO3.from_matrix(R_base).wxyz,
            position=t_base,
        )
        vurdf = ViserUrdf(server, urdf, root_node_name=f"{ROOT_NODE}/robot")
        poser = _ArmPoser(vurdf, urdf, robot.chain.joint_names)
        vurdf.update_cfg(full(q_frames[0]))
        add_surface(scene, f"{ROOT_NODE}/surface", robot, style.surface)
        add_outline(scene, f"{ROOT_NODE}/outline", robot, style.surface)
        add_target(scene, f"{ROOT_NODE}/target", robot, style.surface, style.target, demo.target)
        hand_trail = (
            HandTrail(scene, f"{ROOT_NODE}/trail", style.trail, style.surface.color)
            if show_trail
            else None
        )
        t = style.hold_start
        if hand_trail is not None:
            # Dated at the motion's start, added now so the drop line is there from time 0.
            hand_trail.add(t, under[0], hands[0])
        _set_camera(server, camera)

        recorder = server.get_scene_serializer()
        clock = _Clock(recorder)
        clock.advance_to(style.hold_start)
        for k in range(1, n_motion + 1):
            t = style.hold_start + k * dt
            clock.advance_to(t)
            poser.pose(full(q_frames[k]))
            if hand_trail is not None:
                hand_trail.add(t, under[k], hands[k])
                hand_trail.show(t)
        end = recording_duration(demo, style)
        if hand_trail is not None and style.hold_end > 0.0:
            n_end = motion_frames(style.hold_end, style.fps)
            for k in range(1, n_end + 1):
                t_end = t + k * style.hold_end / n_end
                clock.advance_to(t_end)
                hand_trail.show(t_end)
        clock.advance_to(end)
        return recorder.serialize()
