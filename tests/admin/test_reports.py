"""The dashboard's whole-study reads run in a process of their own, give what the server would
compute itself, and survive that process's death (app.api.reports)."""

from __future__ import annotations

import dataclasses
import os
import signal
import time

import httpx
import pytest

from app.api import reports
from app.db.session import read_transaction
from app.errors import CalibrateError
from app.results.compute import Overview, compute_overview, compute_results
from app.results.curves import compute_curves
from app.results.data import Inclusion, load_study
from app.results.study import robot_maps
from app.study.runtime import StudyRuntime


def _pid() -> int:
    return os.getpid()


def _overview(rt: StudyRuntime, inclusion: Inclusion) -> Overview:
    s = rt.settings
    return reports.run_report(
        reports.overview_report,
        s.database_url,
        s.sqlite_busy_timeout_ms,
        s.config_dir,
        rt.context.study_id,
        inclusion,
        s.admin_target_per_cell,
    )


def test_the_overview_from_the_report_process_is_the_servers_own(
    bot_runtime: StudyRuntime,
) -> None:
    assert reports.run_report(_pid) != os.getpid()
    inclusion = Inclusion(include_pilots=True)  # the bots are pilots
    with read_transaction(bot_runtime.sessions) as session:
        data = load_study(session, bot_runtime.context.study_id, hand_paths=False)
    names = {k: m.name for k, m in robot_maps(data.design, bot_runtime.settings.config_dir).items()}
    here = compute_overview(data, inclusion, bot_runtime.settings.admin_target_per_cell, names)
    there = _overview(bot_runtime, inclusion)
    assert isinstance(there, Overview)
    assert there == dataclasses.replace(here, generated_at=there.generated_at)
    assert sum(here.states.values()) > 0


def test_the_figures_from_the_report_process_are_the_servers_own(
    bot_runtime: StudyRuntime,
) -> None:
    from app.results.figures import correlation_figure, curve_figure, figure_bytes, results_figure

    s = bot_runtime.settings
    inclusion = Inclusion(include_pilots=True)
    with read_transaction(bot_runtime.sessions) as session:
        data = load_study(session, bot_runtime.context.study_id, hand_paths=False)
    names = {k: m.name for k, m in robot_maps(data.design, s.config_dir).items()}
    results = compute_results(data, inclusion, names)
    here = {
        "results": results_figure(results),
        "iou-vs-reward": correlation_figure(results),
        "iou-curve": curve_figure(compute_curves(data, inclusion, names)),
    }
    for name, fig in here.items():
        there = reports.run_report(
            reports.figure_report,
            s.database_url,
            s.sqlite_busy_timeout_ms,
            s.config_dir,
            bot_runtime.context.study_id,
            inclusion,
            name,
            "png",
        )
        # The same drawing, pixel for pixel (an SVG's element ids differ between processes).
        assert there == figure_bytes(fig, "png"), name


def test_a_killed_report_process_is_started_again(bot_runtime: StudyRuntime) -> None:
    first = reports.run_report(_pid)
    os.kill(first, signal.SIGKILL)
    second = reports.run_report(_pid)
    assert second not in (first, os.getpid())
    assert _overview(bot_runtime, Inclusion(include_pilots=True))


def test_an_unreadable_study_is_the_callers_error(bot_runtime: StudyRuntime) -> None:
    s = bot_runtime.settings
    with pytest.raises(CalibrateError, match="no study"):
        reports.run_report(
            reports.overview_report,
            s.database_url,
            s.sqlite_busy_timeout_ms,
            s.config_dir,
            10_000,
            Inclusion(),
            None,
        )


def test_a_report_that_takes_too_long_is_a_503_to_retry(
    admin_client: httpx.Client, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(reports, "REPORT_TIMEOUT_S", 0.2)
    with pytest.raises(TimeoutError):
        reports.run_report(time.sleep, 1.0)
    monkeypatch.setattr(reports, "REPORT_TIMEOUT_S", 1e-6)
    r = admin_client.get("/api/admin/overview")
    assert r.status_code == 503 and r.headers["retry-after"] == "60"
    assert "too long" in r.json()["detail"]
    monkeypatch.setattr(reports, "REPORT_TIMEOUT_S", 300.0)
    assert admin_client.get("/api/admin/overview").status_code == 200
