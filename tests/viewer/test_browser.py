"""End to end: viser's client page, served as a static file with a recording next to it, plays
the recording in headless Chromium and draws the robot. Screenshots go to test-output/viewer/.
"""

from __future__ import annotations

import functools
import io
import shutil
import threading
import time
from collections.abc import Iterator
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from matplotlib.colors import rgb_to_hsv
from PIL import Image
from playwright.sync_api import Browser, Page, expect, sync_playwright

from app.robots.model import load_robot
from app.viewer import client_index_html, render_demonstration, viewer_style
from tests.viewer.conftest import ROBOT_IDS, straight_demo

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
OUT = Path(__file__).resolve().parents[2] / "test-output" / "viewer"

SIGNATURE_HUE = {"robot_a": 37.0, "robot_b": 157.0, "pr2": 105.0}
"""Hue (deg) of a part only the robot has, as the client renders it: Robot A's orange second
link, Robot B's green first link, the PR2's green shoulders and head (the trail is purple, the
target red, the surfaces grey or beige)."""
TARGET_HUE = 0.0


class _QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, dict[str, float]]]:
    """A throwaway static site on 127.0.0.1: the client page and one recording per robot.

    Yields the base URL and, per robot, the recording time to look at (s).
    """
    root = tmp_path_factory.mktemp("site")
    shutil.copy(client_index_html(), root / "index.html")
    shot_time: dict[str, float] = {}
    for rid in ROBOT_IDS:
        robot = load_robot(rid)
        demo = straight_demo(robot)
        (root / f"{rid}.viser").write_bytes(render_demonstration(robot, demo))
        # Most of the way through the motion: the trail is long, the target not yet covered.
        shot_time[rid] = viewer_style(robot).hold_start + 0.75 * demo.duration
    httpd = ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_QuietHandler, directory=str(root))
    )
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}", shot_time
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """Debian's Chromium under Playwright (Playwright cannot download browsers here)."""
    # scripts/test.sh installs Debian's Chromium; a missing browser is a failure, not a skip.
    assert CHROMIUM.exists(), f"{CHROMIUM} is missing: apt-get install -y chromium"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def _fraction_of_hue(rgb: npt.NDArray[np.uint8], hue: float, tolerance: float = 10.0) -> float:
    """Share of pixels of a clearly coloured hue (deg), in an (H, W, 3) image."""
    hsv = rgb_to_hsv(rgb.astype(np.float64) / 255.0)
    distance = np.abs((hsv[..., 0] * 360.0 - hue + 180.0) % 360.0 - 180.0)
    hit = (distance < tolerance) & (hsv[..., 1] > 0.25) & (hsv[..., 2] > 0.3)
    return float(hit.mean())


def _canvas_pixels(page: Page) -> npt.NDArray[np.uint8]:
    png = page.locator("canvas").first.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def _scrub_to(page: Page, seconds: float) -> None:
    """Pause the playback and jump to `seconds`."""
    time_box = page.locator("input.mantine-NumberInput-input")
    time_box.wait_for(timeout=30_000)  # the playback bar appears once the file is decoded
    # Typing into the time box while it plays races its re-renders (the text gets mixed with
    # the running time), so pause first: space toggles playback when no field has focus.
    page.keyboard.press("Space")
    before = time_box.input_value()
    page.wait_for_timeout(300)
    assert time_box.input_value() == before, "playback did not pause"
    time_box.fill(f"{seconds:.1f}")
    expect(time_box).to_have_value(f"{seconds:.1f}")
    time_box.blur()


@pytest.mark.parametrize("robot_id", ROBOT_IDS)
def test_client_plays_the_recording_and_draws_the_robot(
    site: tuple[str, dict[str, float]], browser: Browser, robot_id: str
) -> None:
    base, shot_time = site
    page = browser.new_page(viewport={"width": 800, "height": 540})
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        page.goto(f"{base}/index.html?playbackPath=/{robot_id}.viser")
        _scrub_to(page, shot_time[robot_id])
        # Software WebGL (as here) makes the client show a notice over the scene.
        for button in page.locator(".mantine-Notification-closeButton").all():
            button.click()

        deadline = time.monotonic() + 20.0
        pixels = _canvas_pixels(page)
        while (
            _fraction_of_hue(pixels, SIGNATURE_HUE[robot_id]) < 0.002
            and time.monotonic() < deadline
        ):
            page.wait_for_timeout(250)
            pixels = _canvas_pixels(page)
        OUT.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(OUT / f"{robot_id}.png"))
    finally:
        page.close()

    grey = pixels.astype(np.float64).mean(axis=2)
    assert grey.std() > 8.0, "the canvas is (nearly) blank"
    assert _fraction_of_hue(pixels, SIGNATURE_HUE[robot_id]) >= 0.002
    assert _fraction_of_hue(pixels, TARGET_HUE) > 0.0002, "the target is not in view"
    assert not errors, errors
