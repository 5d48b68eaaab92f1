"""Browser fixtures: Python Playwright driving Debian's Chromium (no downloaded browsers)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, ViewportSize

from tests.conftest import REPO

SHOTS = REPO / "test-output" / "e2e"
SHOTS.mkdir(parents=True, exist_ok=True)


@pytest.fixture
def planner_params(short_motions: Path) -> Path:
    """Chromium plays every motion in real time and waits for its end, as a participant does:
    the browser tests' studies plan theirs short (tests/conftest.py `short_motions`). The
    server's watch-time check is the same, a fraction of each recording's length."""
    return short_motions


def _viewport() -> ViewportSize:
    """1280 x 900, or `CALIBRATE_E2E_VIEWPORT=WxH` (to look at the pages on a small laptop's
    1024 x 640 as well)."""
    w, _, h = os.environ.get("CALIBRATE_E2E_VIEWPORT", "1280x900").partition("x")
    return ViewportSize(width=int(w), height=int(h))


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    context = browser.new_context(viewport=_viewport())
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    context.close()
    assert errors == [], errors
