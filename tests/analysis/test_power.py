"""`python -m analysis.power` as a user runs it: a quick run on the test study (two robots, one
in each estimation mode), the same numbers on one process, two, and a Dask cluster, clear
errors for bad options, and the dashboard's statistics for a database bots filled."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from sqlalchemy.orm import Session

from analysis import power
from analysis.bots import run_bots
from app.core.errors import CalibrateError, ConfigError
from app.core.robots.model import load_robot
from app.core.robots.truth import query_points, reachability
from app.main import create_app
from app.preparation.population import point_cells, score
from app.results.power import load_power
from app.results.records import Inclusion, find_study, load_study
from app.server.runtime import build_runtime
from tests.analysis.cli import run_module
from tests.conftest import dump_toml, private_cache, small_study_data
from tests.dashboard.conftest import client_for, login, settings_for
from tests.live_server import start_server

QUICK = ["--quick", "--seed", "3"]


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The test study (robot_a by query points, robot_b by drawing, T = 2, random pool 3)."""
    path = tmp_path_factory.mktemp("power_study") / "study.toml"
    path.write_text(dump_toml(small_study_data()))
    return path


@pytest.fixture(scope="module")
def quick_run(
    study: Path, planner_cache: Path, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Any]:
    """One `--quick` run on two local processes: its folder and power.json."""
    out = tmp_path_factory.mktemp("power_quick")
    cache = private_cache(planner_cache, tmp_path_factory.mktemp("power_cache") / "cache")
    args = ["--study", str(study), *QUICK, "--jobs", "2", "--cache-dir", str(cache)]
    done = run_module("analysis.power", *args, "--out", str(out))
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "power.json").read_text())
    return {"out": out, "json": report, "stdout": done.stdout, "cache": cache}


def test_the_run_is_kept_as_the_studys_latest_for_the_dashboard(
    quick_run: dict[str, Any],
) -> None:
    latest = quick_run["cache"] / "power" / "test-study.json"
    assert json.loads(latest.read_text()) == quick_run["json"]
    summary = load_power(latest, quick_run["json"]["study"]["sha256"])
    assert summary is not None and summary.error is None and not summary.study_changed
    assert {e.scope for e in summary.effects} == {"robot_a", "robot_b", "all"}


def test_a_quick_run_writes_the_report_the_figure_and_the_draft(quick_run: dict[str, Any]) -> None:
    report = quick_run["json"]
    assert report["n"] == {"planned": 24, "source": "--n", "grid": [12, 24]}
    assert report["variance"]["source"] == "simulated"
    assert {(p["robot"], p["condition"]) for p in report["pools"]} == {
        (r, c) for r in ("robot_a", "robot_b") for c in ("belief", "static", "random")
    }
    for p in report["pools"]:
        assert p["people"] >= 12 and 0.0 <= p["iou_mean"] <= 1.0
        assert isinstance(p["near_deterministic"], bool)
    effects = report["effects"]
    assert set(effects) == {"robot_a", "robot_b", "all"}
    for scope in effects.values():
        assert set(scope) == {"iou", "reward"}
        for by in scope.values():
            assert set(by) == {"static", "random"}
            for e in by.values():
                assert set(e) >= {"population", "difference", "ratio", "power_by_n", "needed_n"}
                assert set(e["difference"]) == {"mean", "low", "high"}
                assert e["difference"]["low"] <= e["difference"]["mean"] <= e["difference"]["high"]
                assert set(e["power_by_n"]) == {"12", "24"}
                assert 0.0 <= e["power_at_planned_n"] <= 1.0
                assert e["power_at_planned_n"] == e["power_by_n"]["24"]
                assert set(e["needed_n"]) == {"grid", "interpolated"}
    # the simulated human of the drawing robot gives almost the same map to everyone
    flagged = [p for p in report["pools"] if p["near_deterministic"]]
    assert flagged and "Warning: the simulated human" in quick_run["stdout"]
    assert "| H1: estimate IoU | Robot B | static |" in quick_run["stdout"]
    img = np.asarray(Image.open(quick_run["out"] / "power.png").convert("RGB"))
    assert img.shape[0] > 300 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    draft = (quick_run["out"] / "preregistration.md").read_text()
    for heading in (
        "Data collection",
        "Hypotheses",
        "Dependent variables",
        "Conditions",
        "Analyses",
        "Exclusions",
        "Sample size",
        "Other",
    ):
        assert f". {heading}\n" in draft
    assert "failing 1 or more attention checks" in draft  # the study file's rules
    assert "N = 24 participants" in draft


def _in_process(study: Path, cache: Path, out: Path, *more: str) -> dict[str, Any]:
    """The command's `main` in this process (the imports, and the robots' workspaces, paid
    once), with the quick run's options and `more`; its power.json."""
    args = ["--study", str(study), *QUICK, "--cache-dir", str(cache), "--out", str(out)]
    assert power.main([*args, *more]) == 0
    report: dict[str, Any] = json.loads((out / "power.json").read_text())
    return report


def test_one_process_gives_the_numbers_of_two(
    quick_run: dict[str, Any], study: Path, planner_cache: Path, tmp_path: Path
) -> None:
    report = _in_process(study, planner_cache, tmp_path, "--jobs", "1")
    assert report["effects"] == quick_run["json"]["effects"]
    assert report["pools"] == quick_run["json"]["pools"]


@pytest.fixture(scope="module")
def dask_cluster() -> Iterator[Any]:
    """A local Dask cluster of two worker processes (its scheduler in this process)."""
    from distributed import LocalCluster

    with LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        yield cluster


def test_a_dask_cluster_gives_the_numbers_of_local_processes(
    quick_run: dict[str, Any],
    dask_cluster: Any,
    study: Path,
    planner_cache: Path,
    tmp_path: Path,
) -> None:
    address = dask_cluster.scheduler_address
    report = _in_process(study, planner_cache, tmp_path, "--scheduler", address)
    assert report["settings"]["scheduler"] == address
    assert report["effects"] == quick_run["json"]["effects"]
    # the cluster's workers ran the replicates (joblib names their tasks after the function)
    assert any("run_replicate" in name for name in dask_cluster.scheduler.task_prefixes)


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--replicates", "0"], "--replicates"),
        (["--n-grid", "2", "40"], "--n-grid"),
        (["--n", "1"], "--n"),
        (["--jobs", "0"], "--jobs"),
        (["--pool", "0"], "--pool"),
        (["--scheduler", "localhost"], "--scheduler"),
        (["--replicates", "many"], "--replicates"),
    ],
)
def test_bad_options_are_refused_naming_the_option(
    study: Path, args: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        power.main(["--study", str(study), *args])
    assert exc.value.code == 2
    assert named in capsys.readouterr().err


def test_a_missing_study_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        power.main(["--study", str(tmp_path / "nope.toml")])
    assert "--study" in capsys.readouterr().err


def test_a_study_with_the_adaptive_condition_is_refused(tmp_path: Path) -> None:
    data = small_study_data()
    data["design"]["conditions"] = ["belief", "adaptive"]
    path = tmp_path / "adaptive.toml"
    path.write_text(dump_toml(data))
    with pytest.raises(ConfigError, match=r"--study .*adaptive"):
        power.main(["--study", str(path), "--quick", "--out", str(tmp_path)])


N_BOTS = 6


@pytest.fixture(scope="module")
def bots_db(tmp_path_factory: pytest.TempPathFactory, planner_cache: Path) -> Iterator[Path]:
    """The test study's database after `N_BOTS` bots took it through the real server."""
    folder = tmp_path_factory.mktemp("power_bots")
    runtime = build_runtime(settings_for(folder, planner_cache))
    url, stop = start_server(create_app(runtime=runtime))
    try:
        results = run_bots(url, N_BOTS, concurrency=2)
        assert all(r.completed for r in results), [r.error for r in results]
        yield folder
    finally:
        stop()
        runtime.engine.dispose()


def _endpoint_statistics(page: dict[str, Any], conditions: list[str]) -> dict[str, Any]:
    """What `power.statistics` reads, read off the Results endpoint's JSON instead."""
    out: dict[str, Any] = {}
    for scope in page["scopes"]:
        out[scope["scope"]] = {}
        for m in scope["measures"]:
            if m["key"] not in power.MEASURES:
                continue
            means = {c: s["mean"] for c, s in m["by_condition"].items() if c in conditions}
            vs = {}
            for other in conditions[1:]:
                pair = next(p for p in m["pairs"] if {p["a"], p["b"]} == {"belief", other})
                b, o = means.get("belief"), means.get(other)
                omnibus = scope["scope"] == "all" or (
                    m["omnibus"]["p"] is not None and m["omnibus"]["p"] < power.ALPHA
                )
                sig = pair["p_holm"] is not None and pair["p_holm"] < power.ALPHA
                vs[other] = {
                    "omnibus_p": m["omnibus"]["p"],
                    "p_holm": pair["p_holm"],
                    "supports": bool(omnibus and sig and b is not None and o is not None and b > o),
                }
            out[scope["scope"]][m["key"]] = {"means": means, "vs": vs}
    return out


def test_the_statistics_of_a_bots_database_are_the_results_pages(
    bots_db: Path, planner_cache: Path
) -> None:
    runtime = build_runtime(settings_for(bots_db, planner_cache))
    url, stop = start_server(create_app(runtime=runtime))
    try:
        with client_for(url) as c:
            login(c)
            page = c.get("/api/admin/results", params={"include_pilots": "true"}).json()
        with Session(runtime.engine) as s, s.begin():
            data = load_study(s, find_study(s, None).id)
    finally:
        stop()
        runtime.engine.dispose()
    conditions = list(data.design.conditions)
    mine = power.analyse(data, conditions, Inclusion(include_pilots=True))
    assert page["n_participants"] > 0
    assert mine == _endpoint_statistics(page, conditions)
    # the power module scores an estimate as the server scored the bots' answers
    robots = {rid: load_robot(rid) for rid in data.design.robots}
    checked = 0
    for p in data.participants:
        for r in p.robots:
            e = r.estimate
            if e is None:
                continue
            robot = robots[r.robot_id]
            truth = reachability(robot).reachable
            points = point_cells(robot)
            if e.mode == "drawing":
                assert e.mask is not None
                mask = np.asarray(e.mask)
            else:
                ids = [q.id for q in query_points(robot)]
                mask = np.zeros(truth.shape, dtype=bool)
                for q in e.selected_points or ():
                    mask.ravel()[points[0][ids.index(q)]] = True
            assert score(e.mode, mask, truth, points) == pytest.approx(e.iou)
            checked += 1
    assert checked >= N_BOTS


def test_the_pilots_of_a_database_give_the_variance(
    bots_db: Path, study: Path, planner_cache: Path, tmp_path: Path
) -> None:
    url = f"sqlite:///{bots_db / 'study.db'}"
    report = _in_process(study, planner_cache, tmp_path, "--pilot-db", url)
    variance = report["variance"]
    assert variance["source"] == "pilot"
    # bots are pilots; those the attention rule excludes do not count
    assert 0 < variance["pilots"] <= N_BOTS and variance["bots"] == variance["pilots"]
    assert set(variance["residual_sd"]) == {"robot_a", "robot_b"}
    assert "bots, whose answers are scripted" in (tmp_path / "preregistration.md").read_text()


def test_a_pilot_database_that_is_not_there_is_refused(study: Path, tmp_path: Path) -> None:
    with pytest.raises(CalibrateError, match="no SQLite database"):
        power.main(["--study", str(study), "--pilot-db", f"sqlite:///{tmp_path / 'x.db'}"])
