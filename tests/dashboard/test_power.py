"""The study's latest power analysis in the dashboard: the overview shows the predicted power and
needed N with the run's date and inputs, Results the predicted effects beside the observed ones
(issue 30). The run's file is what `analysis.power` keeps under the server's cache folder."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, expect

from app.main import create_app
from app.results.power import power_report_path
from app.server.runtime import StudyRuntime, build_runtime
from tests.conftest import private_cache
from tests.dashboard.conftest import client_for, log_in_page, login, settings_for
from tests.dashboard.test_accessibility import ALL, _check

# axe_installed: the autouse fixture that fails without axe-core.
from tests.e2e.test_accessibility import axe_installed  # noqa: F401
from tests.live_server import start_server


@pytest.fixture
def power_runtime(bots_folder: Path, tmp_path: Path, planner_cache: Path) -> Iterator[StudyRuntime]:
    """The bots' study on a copy of their database, with a cache folder of its own whose
    planned demonstrations are the shared test cache's (so a power file stays in the test)."""
    for f in bots_folder.iterdir():
        shutil.copy(f, tmp_path / f.name)
    rt = build_runtime(settings_for(tmp_path, private_cache(planner_cache, tmp_path / "cache")))
    yield rt
    rt.engine.dispose()


def _effect(difference: float, power: float, needed: int | None) -> dict[str, Any]:
    return {
        "population": {"difference": difference},
        "difference": {"mean": difference, "low": difference - 0.05, "high": difference + 0.05},
        "ratio": {"mean": 1.2, "low": 1.1, "high": 1.3},
        "power_by_n": {"50": power / 2, "100": power},
        "power_at_planned_n": power,
        "needed_n": {"grid": needed, "interpolated": needed},
    }


def _report(runtime: StudyRuntime, **study: Any) -> dict[str, Any]:
    """A power run's report in `analysis.power`'s format, for the runtime's study."""
    config = runtime.context.config
    robots = [r.id for r in config.robots]
    effects = {
        scope: {
            "iou": {"static": _effect(0.1, 0.91, 60), "random": _effect(0.2, 0.99, 30)},
            "reward": {"static": _effect(0.3, 0.42, None), "random": _effect(0.4, 0.85, 90)},
        }
        for scope in [*robots, "all"]
    }
    return {
        "settings": {"replicates": 200, "pool": 200},
        "generated_at": "2026-12-24T12:00:00+00:00",
        "study": {"id": config.id, "sha256": config.sha256, "T": 2, **study},
        "n": {"planned": 100, "source": "recruitment.max_participants", "grid": [50, 100]},
        "variance": {"source": "simulated", "description": "the simulated human's spread"},
        "pools": [
            {"robot": robots[0], "condition": "static", "near_deterministic": True},
            {"robot": robots[1], "condition": "static", "near_deterministic": False},
        ],
        "effects": effects,
    }


def _write(runtime: StudyRuntime, report: dict[str, Any] | str) -> Path:
    path = power_report_path(runtime.cache_dir, runtime.context.config.id)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(report if isinstance(report, str) else json.dumps(report))
    return path


def test_the_overview_and_results_show_the_latest_power_run(
    power_runtime: StudyRuntime, browser: Browser
) -> None:
    url, stop = start_server(create_app(runtime=power_runtime))
    try:
        with client_for(url) as c:
            login(c)
            assert c.get("/api/admin/overview").json()["power"] is None
            _write(power_runtime, _report(power_runtime))
            power = c.get("/api/admin/overview").json()["power"]
            assert power["planned_n"] == 100 and not power["study_changed"]
            assert power["near_deterministic"] == [
                f"{power_runtime.context.config.robots[0].id} static"
            ]
            got = {(e["scope"], e["measure"], e["other"]): e for e in power["effects"]}
            assert got[("all", "reward", "static")]["power"] == 0.42
            assert got[("all", "reward", "static")]["needed_n"] is None
            # Results: the observed difference of the conditions' means beside the predicted.
            results = c.get(f"/api/admin/results?{ALL}").json()
            scope = {s["scope"]: s for s in results["scopes"]}["all"]
            iou = {m["key"]: m for m in scope["measures"]}["iou"]["by_condition"]
            observed = {
                (e["scope"], e["measure"], e["other"]): e["observed"]
                for e in results["power"]["effects"]
            }
            if iou["belief"]["mean"] is not None and iou["static"]["mean"] is not None:
                want = iou["belief"]["mean"] - iou["static"]["mean"]
                assert observed[("all", "iou", "static")] == pytest.approx(want)
            else:
                assert observed[("all", "iou", "static")] is None

        context = browser.new_context(viewport={"width": 1280, "height": 900})
        page = context.new_page()
        log_in_page(page, url)
        page.goto(f"{url}/admin?{ALL}")
        row = page.locator("#power-table tr[data-measure=reward][data-other=static]")
        expect(row).to_contain_text("42 %")
        expect(row).to_contain_text("80 % not reached")
        expect(page.locator("#power-provenance")).to_contain_text(
            "200 simulated studies of N = 100"
        )
        expect(page.locator("#power-deterministic")).to_be_visible()
        assert _check(page, "overview_power") == []
        page.goto(f"{url}/admin/results?{ALL}")
        expect(page.locator("#predicted-table tbody tr")).to_have_count(
            4 * (len(power_runtime.context.config.robots) + 1)
        )
        assert _check(page, "results_power") == []

        # A run of another version of the study is shown, and said to be stale; an unreadable
        # file is reported on the page instead of breaking it.
        _write(power_runtime, _report(power_runtime, sha256="0" * 64))
        page.goto(f"{url}/admin?{ALL}")
        expect(page.locator("#power-stale")).to_be_visible()
        _write(power_runtime, "{not json")
        page.goto(f"{url}/admin?{ALL}")
        expect(page.locator("#power-error")).to_contain_text("unreadable power analysis")
        page.goto(f"{url}/admin/results?{ALL}")
        expect(page.locator("#power-error")).to_be_visible()
        _write(power_runtime, json.dumps({"study": {}}))
        with client_for(url) as c:
            login(c)
            r = c.get("/api/admin/overview")
            assert r.status_code == 200 and "field" in r.json()["power"]["error"]
        context.close()
    finally:
        stop()
