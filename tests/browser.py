"""The one way the tests start a browser: Python Playwright driving Debian's Chromium (CI's
test script installs it; Playwright's own browser downloads cannot work offline)."""

from __future__ import annotations

from pathlib import Path

from playwright.sync_api import Browser, Playwright

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def launch_chromium(p: Playwright) -> Browser:
    """Headless Debian Chromium, failing (not skipping) with the fix when it is missing."""
    assert CHROMIUM.exists(), f"{CHROMIUM} is missing: apt-get install -y chromium"
    return p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
