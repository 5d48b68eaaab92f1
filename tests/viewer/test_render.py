"""Recordings: they decode, last as long as they should, move the joints to the demonstrated
configurations at the frame times, show the target where it is, and stay small."""

from __future__ import annotations

import socket
import threading
from typing import Any

import numpy as np
import pytest
import viser
import viser.transforms as vtf

import app.viewer.render as render_module
from app.planning.demonstration import Demonstration
from app.robots.model import Robot, load_robot
from app.robots.urdf import load_urdf
from app.viewer import read_recording, recording_duration, render_demonstration, viewer_style
from app.viewer.camera import CameraPose
from app.viewer.recording import Recording, RecordingFormatError
from app.viewer.render import motion_frames, sample_trajectory
from app.viewer.scene import grid_corners, surface_height
from app.viewer.server import recording_server
from tests.viewer.conftest import straight_demo

MAX_BYTES = {"robot_a": 40_000, "robot_b": 40_000, "pr2": 300_000}
"""Upper bounds for a 3-s demonstration (measured: ~18 KB for the arms, ~135 KB for the PR2,
most of it the PR2's meshes)."""


def _orientations(rec: Recording, link: str) -> list[tuple[float, np.ndarray[Any, Any]]]:
    """(time, wxyz) of every orientation set on the scene frame of URDF link `link`."""
    return [
        (t, np.asarray(m["wxyz"]))
        for t, m in rec.of_type("SetOrientationMessage")
        if str(m["name"]).endswith(f"/{link}")
    ]


def _same_rotation(a: np.ndarray[Any, Any], b: np.ndarray[Any, Any]) -> bool:
    return bool(min(np.abs(a - b).max(), np.abs(a + b).max()) < 1e-6)


def test_recording_plays_the_demonstration(robot: Robot) -> None:
    demo = straight_demo(robot)
    style = viewer_style(robot)
    data = render_demonstration(robot, demo)
    rec = read_recording(data)

    assert rec.viser_version == viser.__version__
    assert rec.duration == pytest.approx(recording_duration(demo, style), abs=1e-9)
    assert rec.duration == pytest.approx(style.hold_start + 3.0 + style.hold_end, abs=1e-9)
    assert len(data) < MAX_BYTES[robot.id]

    # The joint that moves most changes at every motion frame, and only then.
    urdf = load_urdf(robot.urdf_path)
    n = motion_frames(demo.duration, style.fps)
    dt = demo.duration / n
    j = int(np.argmax(np.abs(demo.q[-1] - demo.q[0])))
    joint = urdf.joint_map[robot.chain.joint_names[j]]
    moves = [t for t, _ in _orientations(rec, joint.child) if t > 0.0]
    expected = style.hold_start + dt * np.arange(1, n + 1)
    np.testing.assert_allclose(moves, expected, atol=1e-9)

    # At the end every moving joint's frame has the demonstration's last configuration.
    names = list(urdf.actuated_joint_names)
    cfg = np.array([robot.config.fixed_joints.get(name, 0.0) for name in names])
    for k, name in enumerate(robot.chain.joint_names):
        cfg[names.index(name)] = demo.q[-1, k]
    urdf.update_cfg(cfg)
    for name in robot.chain.joint_names:
        jt = urdf.joint_map[name]
        T = urdf.get_transform(jt.child, jt.parent)
        want = np.asarray(vtf.SO3.from_matrix(T[:3, :3]).wxyz)
        recorded = _orientations(rec, jt.child)
        assert recorded, name
        assert _same_rotation(recorded[-1][1], want), name


def test_mid_motion_frame_matches_the_interpolated_trajectory() -> None:
    robot = load_robot("robot_a")
    demo = straight_demo(robot, duration=2.0, waypoints=7)
    style = viewer_style(robot)
    rec = read_recording(render_demonstration(robot, demo, trail=False))
    n = motion_frames(demo.duration, style.fps)
    k = n // 3
    q_k = sample_trajectory(demo.q, demo.duration, np.array([k * demo.duration / n]))[0]
    # Robot A's shoulder turns about z: its frame's orientation is a pure yaw of q[0].
    t_k = style.hold_start + k * demo.duration / n
    (wxyz,) = [w for t, w in _orientations(rec, "link1") if abs(t - t_k) < 1e-9]
    assert _same_rotation(wxyz, np.asarray(vtf.SO3.from_z_radians(q_k[0]).wxyz))


def test_target_and_trail_lie_on_the_surface(robot: Robot) -> None:
    demo = straight_demo(robot)
    style = viewer_style(robot)
    rec = read_recording(render_demonstration(robot, demo, trail=True))
    top = surface_height(robot, style.surface)

    (pos,) = [
        m["position"] for _, m in rec.of_type("SetPositionMessage") if m["name"] == "/base/target"
    ]
    want = robot.from_plane(demo.target[None], top + style.target.height / 2)[0]
    np.testing.assert_allclose(pos, want, atol=1e-9)

    trail = [
        m["updates"]
        for _, m in rec.of_type("SceneNodeUpdateMessage")
        if m["name"] == "/base/trail/line"
    ]
    points = [u["points"].reshape(-1, 3) for u in trail if "points" in u]
    assert len(points) > motion_frames(demo.duration, style.fps) // 2
    heights = robot.to_plane(np.concatenate(points).astype(np.float64))[:, 2]
    np.testing.assert_allclose(heights, top + 0.002, atol=1e-5)
    # The newest point has the trail's own colour; older ones fade towards the surface's.
    colors = [u["colors"].reshape(-1, 3) for u in trail if "colors" in u]
    longest = max(colors, key=len)
    np.testing.assert_array_equal(longest[-1], style.trail.color)
    far = np.asarray(style.surface.color, dtype=float)
    assert np.linalg.norm(longest[0] - far) < np.linalg.norm(longest[-1] - far)


def test_no_trail_when_asked() -> None:
    robot = load_robot("robot_b")
    rec = read_recording(render_demonstration(robot, straight_demo(robot), trail=False))
    assert not [m for _, m in rec.messages if "/trail" in str(m.get("name", ""))]


def test_camera_frames_the_grid_and_the_robot(robot: Robot) -> None:
    style = viewer_style(robot)
    rec = read_recording(render_demonstration(robot, straight_demo(robot, duration=0.5)))
    (position,) = [m["position"] for _, m in rec.of_type("SetCameraPositionMessage")]
    (look_at,) = [m["look_at"] for _, m in rec.of_type("SetCameraLookAtMessage")]
    (fov,) = [m["fov"] for _, m in rec.of_type("SetCameraFovMessage")]
    camera = CameraPose(
        position=np.asarray(position), look_at=np.asarray(look_at), up=np.eye(3)[2], fov=fov
    )
    top = surface_height(robot, style.surface)
    corners = np.concatenate([grid_corners(robot, 0.0), grid_corners(robot, top)])
    shoulder = robot.chain.joint_frames(robot.neutral[None])[0][0, 0, :3, 3]
    xy, depth = camera.project(np.vstack([corners, shoulder]), style.camera.aspect)
    assert np.all(depth > 0)
    assert np.all(np.abs(xy) <= 1.0 - style.camera.margin + 1e-6)
    # Framed tightly: something touches the margin, so nothing is needlessly small.
    assert np.abs(xy).max() > 0.8
    # From above at a slight angle: looking down at the configured elevation.
    direction = camera.look_at - camera.position
    elevation = np.degrees(np.arcsin(-direction[2] / np.linalg.norm(direction)))
    assert elevation == pytest.approx(style.camera.elevation_deg, abs=1e-6)


def test_bad_demonstration_is_refused() -> None:
    robot = load_robot("robot_a")
    demo = straight_demo(robot)
    wrong = Demonstration(**{**demo.__dict__, "joint_names": ("elbow", "shoulder")})
    with pytest.raises(ValueError, match="moves"):
        render_demonstration(robot, wrong)
    short = Demonstration(**{**demo.__dict__, "q": demo.q[:1]})
    with pytest.raises(ValueError, match="shape"):
        render_demonstration(robot, short)


def test_garbage_is_not_a_recording() -> None:
    with pytest.raises(RecordingFormatError):
        read_recording(b"\x10\x00\x00\x00\x00\x00\x00\x00not zstd at all")


def test_server_is_local_and_gone_afterwards() -> None:
    threads = {t.ident for t in threading.enumerate()}
    with recording_server() as server:
        host, port = server.get_host(), server.get_port()
        assert host == "127.0.0.1"
        with socket.create_connection((host, port), timeout=2):
            pass
    with pytest.raises(OSError), socket.create_connection((host, port), timeout=2):
        pass
    assert {t.ident for t in threading.enumerate()} <= threads


def test_renders_in_threads_match_renders_in_turn() -> None:
    robots = [load_robot("robot_a"), load_robot("robot_b"), load_robot("robot_a")]
    demos = [straight_demo(r, duration=1.0) for r in robots]
    in_turn = [render_demonstration(r, d) for r, d in zip(robots, demos, strict=True)]
    threads_before = {t.ident for t in threading.enumerate()}
    out: list[bytes | None] = [None] * len(robots)

    def work(i: int) -> None:
        out[i] = render_demonstration(robots[i], demos[i])

    workers = [threading.Thread(target=work, args=(i,)) for i in range(len(robots))]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert out == in_turn
    assert {t.ident for t in threading.enumerate()} <= threads_before


def test_moving_joint_updates_equal_full_urdf_updates(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = load_robot("pr2")
    demo = straight_demo(robot, duration=1.0, waypoints=10)
    fast = render_demonstration(robot, demo)
    # ViserUrdf's own full update of every joint frame, which the renderer short-cuts.
    monkeypatch.setattr(
        render_module._ArmPoser, "pose", lambda self, cfg: self._vurdf.update_cfg(cfg)
    )
    full = render_demonstration(robot, demo)
    assert fast == full
