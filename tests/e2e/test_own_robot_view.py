"""The UR5 scaffold's motion in Chromium: what the participant sees shows the arm, the table and
the target.

`analysis.new_robot` writes the UR5 of example-robot-data into a folder outside the repository
(a table-mounted arm: its table top at the root's z = 0), the server starts on that folder, and
Chromium plays the first demonstration on the participant's calibration page. The rendered
frames (the player's canvas, read as pixels) are compared, at the known positions projected
through the recording's own camera, with the colours of the table, the target and the
background: the floor must not cover the table, nor the table the arm.
"""

from __future__ import annotations

import base64
import io
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import numpy.typing as npt
import pytest
from PIL import Image
from playwright.sync_api import Page

from app.core.recordings import FORMAT
from app.core.recordings.camera import CameraPose
from app.core.recordings.scene import surface_height, surface_rect
from app.core.recordings.style import viewer_style
from app.core.robots.model import Robot, load_robot
from app.core.robots.scaffold import ScaffoldRequest, dump_toml, scaffold_robot
from app.main import create_app
from app.server.runtime import build_runtime
from app.settings import Settings
from tests.conftest import SHORT_MOTION_S
from tests.e2e.conftest import SHOTS
from tests.e2e.test_participant import (
    api_page,
    do_browser_check,
    do_consent,
    do_demographics,
    do_instructions,
    wait_kind,
)
from tests.live_server import serving

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
BACKGROUND = (0xF3, 0xF4, 0xF6)
"""The player's clear colour (static/viewer/player.js)."""
FLOOR = (205, 205, 210)
"""The floor's colour (app/core/recordings/scene.py), before lighting."""

# The player's canvas as a PNG (its drawing buffer is kept: preserveDrawingBuffer).
FRAME = "() => document.querySelector('#viewer canvas').toDataURL('image/png')"

Rgb = npt.NDArray[np.float64]


@pytest.fixture
def ur5_server(tmp_path: Path, planner_cache: Path) -> Iterator[tuple[str, Robot]]:
    """The server on the UR5 scaffold's study (T = 1, a pool of 1, 1 s motions)."""
    out = tmp_path / "ur5_study"
    scaffold_robot(
        ScaffoldRequest(
            urdf=UR5, hand="ee_link", robot_id="ur5", out_dir=out, table_height=0.0, cell_size=0.1
        )
    )
    data = tomllib.loads((out / "study.toml").read_text())
    data["design"].update(demonstrations=1, random_pool_size=1)
    data["calibration"] = {"min_watch_fraction": 0.03, "clock_slack_seconds": 0.0}
    data["exclusion"]["min_completion_minutes"] = 0
    (out / "small.toml").write_text(dump_toml(data))
    remp = out / "params" / "remp.toml"
    assert "duration = 5.0" in remp.read_text()
    remp.write_text(remp.read_text().replace("duration = 5.0", f"duration = {SHORT_MOTION_S}"))
    settings = Settings(
        database_url=f"sqlite:///{tmp_path / 'study.db'}",
        study_config=out / "small.toml",
        cache_dir=planner_cache,
        show_progress=False,
        prepare_workers=1,
        entry_limit_per_address=0,
    )
    runtime = build_runtime(settings)
    try:
        with serving(create_app(runtime=runtime)) as url:
            yield url, load_robot("ur5", out)
    finally:
        runtime.engine.dispose()


def _frame(page: Page, name: str) -> Rgb:
    """The player's canvas as (H, W, 3) colours, also saved as SHOTS/name.png."""
    data = base64.b64decode(page.evaluate(FRAME).split(",", 1)[1])
    (SHOTS / f"{name}.png").write_bytes(data)
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float64)


def _pixels(rec: dict[str, Any], root: npt.ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    """Pixels (M, 2) as (column, row) of points (M, 3) of the robot's root frame, through the
    recording's camera fitted to a canvas of `shape` as the player fits it."""
    import viser.transforms as vtf

    cam = rec["camera"]
    h, w = shape[:2]
    aspect = w / h
    half = np.tan(np.radians(cam["fov_deg"]) / 2)
    if aspect < cam["aspect"]:  # a narrower view widens the vertical field of view
        half *= cam["aspect"] / aspect
    camera = CameraPose(
        position=np.asarray(cam["position"]),
        look_at=np.asarray(cam["look_at"]),
        up=np.asarray(cam["up"]),
        fov=2 * float(np.arctan(half)),
    )
    R = vtf.SO3(np.asarray(rec["base"]["wxyz"])).as_matrix()
    world = np.asarray(root, dtype=np.float64).reshape(-1, 3) @ R.T + rec["base"]["position"]
    xy, depth = camera.project(world, aspect)
    assert (depth > 0).all()
    return np.column_stack([(xy[:, 0] + 1) / 2 * w, (1 - xy[:, 1]) / 2 * h])


def _colour(frame: Rgb, px: np.ndarray, r: int = 1) -> Rgb:
    """The median colour of the (2r + 1)^2 pixels around `px` (column, row)."""
    c, row = round(float(px[0])), round(float(px[1]))
    assert r <= c < frame.shape[1] - r and r <= row < frame.shape[0] - r, (px, frame.shape)
    return np.median(frame[row - r : row + r + 1, c - r : c + r + 1].reshape(-1, 3), axis=0)


def _near(rgb: Rgb, ref: tuple[int, int, int], tol: float) -> bool:
    return bool(np.abs(rgb - np.asarray(ref)).max() <= tol)


def _tan(rgb: Rgb) -> bool:
    """The table's wood (222, 204, 170) as lit: red over green over blue."""
    r, g, b = rgb
    return bool(r > b + 15 and g > b + 8)


def _red(rgb: Rgb) -> bool:
    """The target's red (214, 39, 40) as lit."""
    r, g, b = rgb
    return bool(r > 110 and r > 2 * g and r > 2 * b)


def _check_frame(frame: Rgb, rec: dict[str, Any], k: int, robot: Robot) -> None:
    """The table, the target and the arm are seen in `frame`, the recording's frame `k`."""
    style = viewer_style(robot)
    top = surface_height(robot, style.surface)
    shape = frame.shape

    # The table: its top, on a grid over it, is the wood's colour almost everywhere (the arm
    # and the target stand on a few of the points); none of it is the floor's grey.
    x0, x1, y0, y1 = surface_rect(robot, style.surface)
    xy = np.array(
        [[x, y] for x in np.linspace(x0, x1, 9)[1:-1] for y in np.linspace(y0, y1, 9)[1:-1]]
    )
    colours = [_colour(frame, p) for p in _pixels(rec, robot.from_plane(xy, top), shape)]
    assert np.mean([_tan(c) for c in colours]) > 0.8, colours
    assert not any(_near(c, FLOOR, 12) for c in colours), colours

    # The target: the middle of its top is red; at the end of the motion, when the hand is
    # over it, red is still seen around it (the camera looks from the side, the hand from above),
    # unless the arm stands in front of it: which motion the participant is shown (the condition
    # is drawn at random) decides where the arm ends.
    t = rec["target"]
    centre = np.asarray(t["position"]) + np.asarray(t["axis"]) * t["height"] / 2
    rim = centre + np.array([t["radius"], 0.0, 0.0])
    px, edge = _pixels(rec, np.stack([centre, rim]), shape)
    if k == 0:
        assert _red(_colour(frame, px)), _colour(frame, px)
    else:
        r = int(np.ceil(np.linalg.norm(edge - px))) + 2
        c, row = round(float(px[0])), round(float(px[1]))
        patch = frame[row - r : row + r + 1, c - r : c + r + 1].reshape(-1, 3)
        seen = _colour(frame, px)
        behind_the_arm = not (_tan(seen) or _red(seen) or _near(seen, BACKGROUND, 10))
        assert sum(_red(p) for p in patch) >= 4 or behind_the_arm, (r, seen, patch)

    # The arm: where its hand is, and at its base on the table, neither the table's wood nor
    # the background is drawn.
    for name, point in (("hand", np.asarray(rec["hand"][k])), ("base", np.array([0, 0, 0.05]))):
        (px,) = _pixels(rec, point[None], shape)
        seen = _colour(frame, px)
        assert not _tan(seen) and not _near(seen, BACKGROUND, 10), (name, seen)


def test_the_ur5_scaffold_shows_the_arm_the_table_and_the_target(
    page: Page, ur5_server: tuple[str, Robot]
) -> None:
    url, robot = ur5_server
    page.goto(f"{url}/?PROLIFIC_PID=e2e-ur5")
    do_browser_check(page)
    do_consent(page)
    do_demographics(page)
    do_instructions(page)
    wait_kind(page, "calibration")
    demo = api_page(page, url)["content"]["demonstrations"][0]
    rec = httpx.get(f"{url}{demo['recording_url']}").json()  # served gzip-encoded
    assert rec["format"] == FORMAT
    page.click("#play-next")
    page.wait_for_selector("#viewer[data-state=playing]", timeout=60_000)
    page.wait_for_selector(".motion:nth-child(1).watched", timeout=60_000)
    page.wait_for_selector("#viewer[data-state=ended]", timeout=60_000)
    page.screenshot(path=str(SHOTS / "30_ur5_calibration_page.png"), full_page=True)
    last = _frame(page, "31_ur5_last_frame")
    # The projection here is the player's: the hand lands where the player says it is drawn.
    on_screen = page.evaluate(
        "() => document.querySelector('#viewer').calibratePlayer.handOnScreen()"
    )
    h, w = last.shape[:2]
    (hand,) = _pixels(rec, np.asarray(rec["hand"][-1])[None], last.shape)
    expected = [(on_screen[0] + 1) / 2 * w, (1 - on_screen[1]) / 2 * h]
    assert np.abs(hand - expected).max() < 1.0, (hand, expected)
    _check_frame(last, rec, -1, robot)
    # The first frame again (the robot at rest, as the participant saw it before the motion).
    page.evaluate(
        "() => { const p = document.querySelector('#viewer').calibratePlayer;"
        " p.poseAt(0); p.draw(); }"
    )
    _check_frame(_frame(page, "32_ur5_first_frame"), rec, 0, robot)
