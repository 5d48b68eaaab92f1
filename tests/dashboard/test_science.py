"""The science check in the running server (issue #31): computed in the background at
start-up, its warnings in the log and on the dashboard's overview, which stays accessible."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import pytest
from playwright.sync_api import Browser, expect

from app.main import create_app
from app.server.runtime import build_runtime
from tests.conftest import REPO, private_cache
from tests.dashboard.conftest import client_for, log_in_page, login, settings_for
from tests.dashboard.test_accessibility import ALL, _check

# axe_installed: the autouse fixture that fails without axe-core.
from tests.e2e.test_accessibility import axe_installed  # noqa: F401
from tests.live_server import start_server

SHOT = REPO / "test-output" / "admin" / "overview_science.png"


def test_the_log_and_the_overview_warn_of_a_robot_whose_science_does_not_carry_over(
    bots_folder: Path,
    tmp_path: Path,
    planner_cache: Path,
    browser: Browser,
    caplog: pytest.LogCaptureFixture,
) -> None:
    for f in bots_folder.iterdir():
        shutil.copy(f, tmp_path / f.name)
    cache = private_cache(planner_cache, tmp_path / "cache")
    caplog.set_level(logging.INFO, logger="app.preparation.science")
    runtime = build_runtime(settings_for(tmp_path, cache, science_check=True))
    try:
        science = runtime.science
        assert science is not None and science.thread is not None  # nothing kept yet
        science.thread.join(timeout=300)
        assert science.done and not science.errors
        warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
        # the test study's T = 2 (tests/preparation/test_science.py)
        for rid in ("robot_a", "robot_b"):
            assert any(
                m.startswith(f"robot {rid}: the simulated human is (nearly) deterministic")
                and "python -m analysis.fit_belief" in m
                for m in warned
            ), warned
            assert any(
                m.startswith(f"robot {rid}: belief does not beat static")
                and " on IoU at T = 2" in m
                for m in warned
            ), warned
        # a restart reads the kept verdicts and warns again, without a process
        caplog.clear()
        again = build_runtime(settings_for(tmp_path, cache, science_check=True))
        again.engine.dispose()
        assert again.science is not None and again.science.thread is None
        assert sum("deterministic" in r.getMessage() for r in caplog.records) == 2

        url, stop = start_server(create_app(runtime=runtime))
        try:
            with client_for(url) as c:
                login(c)
                cards = c.get("/api/admin/overview").json()["science"]
            assert [(s["robot_id"], s["state"], s["ok"]) for s in cards] == [
                ("robot_a", "done", False),
                ("robot_b", "done", False),
            ]
            assert any("deterministic" in w for w in cards[0]["warnings"])
            assert [f["condition"] for f in cards[0]["conditions"]] == [
                "belief",
                "static",
                "random",
            ]
            context = browser.new_context(viewport={"width": 1280, "height": 900})
            page = context.new_page()
            log_in_page(page, url)
            page.goto(f"{url}/admin?{ALL}")
            card = page.locator("#science")
            expect(card.locator('[data-robot="robot_a"] [data-science="warn"]')).to_contain_text(
                "the simulated human is (nearly) deterministic"
            )
            expect(card.locator('[data-robot="robot_b"]')).to_contain_text(
                "belief does not beat static on IoU at T = 2"
            )
            expect(card.locator("tbody tr")).to_have_count(6)
            assert _check(page, "overview_science") == []
            SHOT.parent.mkdir(parents=True, exist_ok=True)
            card.scroll_into_view_if_needed()
            page.screenshot(path=str(SHOT), full_page=True)
            context.close()
        finally:
            stop()
    finally:
        runtime.engine.dispose()


def test_the_server_runs_no_check_when_the_settings_turn_it_off(
    bots_folder: Path, tmp_path: Path, planner_cache: Path
) -> None:
    for f in bots_folder.iterdir():
        shutil.copy(f, tmp_path / f.name)
    runtime = build_runtime(settings_for(tmp_path, planner_cache, science_check=False))
    try:
        assert runtime.science is None
        url, stop = start_server(create_app(runtime=runtime))
        try:
            with client_for(url) as c:
                login(c)
                assert c.get("/api/admin/overview").json()["science"] is None
        finally:
            stop()
    finally:
        runtime.engine.dispose()
