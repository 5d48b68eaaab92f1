"""The load benchmark: its figures (the keys the issue asks for, when in the run the slow
requests came), its options, the floor app, one short run with the floor, one through Caddy in
front of two instances. (A real run takes minutes: it is run by hand,
`python -m analysis.bench_server`.)"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import event, func, inspect, select

from analysis.bench_server import (
    TIMELINE_S,
    Ledger,
    Recorder,
    Sample,
    busy_processes,
    parse_arguments,
    summarise,
)
from analysis.floor_app import create_floor_app, rows
from app.db.session import make_engine
from tests.analysis.cli import run_module
from tests.conftest import POSTGRES_URL, dump_toml, small_study_data
from tests.live_server import serving


def test_the_figures_have_the_keys_asked_for_and_a_timeline_of_the_run() -> None:
    samples = [
        Sample("GET /static/{file}", 200, 2.0, at_s=1.0),
        Sample("POST /api/participant/pages/{key}", 200, 10.0, at_s=2.0),
        Sample("POST /api/participant/pages/{key}", 503, 900.0, at_s=TIMELINE_S + 1),
        Sample("POST /api/participant/pages/{key}", None, 30_000.0, True, TIMELINE_S + 2),
        Sample("GET /healthz", 200, 5.0, at_s=TIMELINE_S + 3),  # not a participant's
    ]
    ledgers = [Ledger("a", completed=True), Ledger("b")]
    rec = Recorder()
    rec.samples = samples
    rec.lags = [(0.5, 1.0), (1.5, 3.0), (TIMELINE_S + 0.5, 250.0)]  # the driver late once
    out = summarise(2, ledgers, rec, {"lost_or_doubled": 0}, "sqlite")

    assert {"participants", "completed", "p50_ms", "p95_ms", "p99_ms", "max_ms"} <= out.keys()
    assert {"status_counts", "transport_errors", "lost_or_doubled", "database"} <= out.keys()
    assert (out["participants"], out["completed"], out["database"]) == (2, 1, "sqlite")
    assert out["status_counts"] == {"200": 3, "503": 1}
    assert (out["transport_errors"], out["timeouts"]) == (1, 1)
    assert out["endpoints"]["POST /api/participant/pages/{key}"]["count"] == 3
    first, second = out["timeline"]
    assert (first["from_s"], second["from_s"]) == (0.0, TIMELINE_S)
    assert first["per_s"] == round(2 / TIMELINE_S, 1) and first["max_ms"] == 10.0
    assert second["max_ms"] == 900.0  # the time-out has no latency; the health poll is not in
    assert (first["lag_p99_ms"], second["lag_p99_ms"]) == (round(1.0 + 0.99 * 2.0, 1), 250.0)
    assert out["driver_lag"]["max_ms"] == 250.0 and out["driver_lag"]["p50_ms"] == 3.0


# ----------------------------------------------------------------------------- the options


def test_the_harder_loads_options_are_taken_and_the_defaults_stay_as_they_were() -> None:
    harder = ["--demonstrations", "4", "--real-watch-time", "--busy", "2", "--floor"]
    args = parse_arguments(["--participants", "2", *harder])
    assert (args.demonstrations, args.real_watch_time, args.busy, args.floor) == (4, True, 2, True)
    plain = parse_arguments(["--participants", "2"])
    defaults = (plain.demonstrations, plain.real_watch_time, plain.busy, plain.floor)
    assert defaults == (2, False, 0, False)


@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--demonstrations", "0"], "--demonstrations"),
        (["--demonstrations", "11"], "--demonstrations"),
        (["--demonstrations", "two"], "--demonstrations"),
        (["--busy", "-1"], "--busy"),
        (["--busy", "x"], "--busy"),
        (["--floor", "--url", "http://127.0.0.1:9", "--database-url", "sqlite://"], "--floor"),
        (["--floor", "--kill-after", "5"], "--floor"),
        (["--instances", "2"], "--instances"),  # SQLite: one file, one host
        (["--instances", "2", "--database-url", "sqlite:///x.db"], "--instances"),
        (["--instances", "2", "--database-url", "no url"], "--database-url"),
        (["--instances", "0"], "--instances"),
        (["--instances", "1", "--kill-after", "5"], "--instances"),
        (["--profile", "p.txt", "--url", "http://127.0.0.1:9"], "--profile"),
        (["--profile", "p.txt", "--instances", "1"], "--profile"),
    ],
)
def test_a_bad_option_is_refused_with_a_line_naming_it(
    options: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        parse_arguments(["--participants", "2", *options])
    assert exit_.value.code == 2
    assert named in capsys.readouterr().err.splitlines()[-1]


def test_the_busy_processes_run_for_the_run_and_are_stopped_after_it() -> None:
    with busy_processes(2) as procs:
        assert len(procs) == 2 and all(p.poll() is None for p in procs)
    assert all(p.poll() is not None for p in procs)


# ----------------------------------------------------------------------------- the floor


def test_the_floor_app_does_one_indexed_read_per_get_and_one_insert_per_write(
    tmp_path: Path,
) -> None:
    engine = make_engine(f"sqlite:///{tmp_path / 'floor.db'}")
    sent: list[str] = []

    @event.listens_for(engine, "before_cursor_execute")
    def _record(_conn: Any, _cursor: Any, statement: str, *_: Any) -> None:
        sent.append(statement.split(None, 1)[0].upper())

    try:
        with serving(create_floor_app(engine)) as url, httpx.Client(base_url=url) as client:
            indexes = inspect(engine).get_indexes("floor_rows")
            assert [ix["column_names"] for ix in indexes] == [["key"]]
            sent.clear()
            made = client.post("/api/participant/pages/consent", json={"data": {"agree": True}})
            client.put("/api/x", json={})
            client.post("/api/participant/game/moves", json={"object": 1})
            found = client.get("/api/participant/pages/consent").json()
            client.get("/static/js/main.js")
            assert client.post("/api/x", content=b"{not json").status_code == 422
            statements = [s for s in sent if s in ("SELECT", "INSERT", "UPDATE", "DELETE")]
            assert statements.count("SELECT") == 2 and statements.count("INSERT") == 3
            assert len(statements) == 5
            assert made.status_code == 200 and found == {"status": "ok", "found": made.json()["id"]}
        with engine.connect() as conn:
            assert conn.scalar(select(func.count()).select_from(rows)) == 3
    finally:
        engine.dispose()


def _short_run_with_the_floor(
    tmp_path: Path, planner_cache: Path, participants: int, *more: str
) -> tuple[dict[str, Any], str]:
    """A run of `participants` on the small study with `--floor` and `more` options, which
    passed: its figures and its printed report."""
    study = tmp_path / "study.toml"
    study.write_text(dump_toml(small_study_data()))
    figures = tmp_path / "run.json"
    run = run_module(
        "analysis.bench_server",
        *("--participants", str(participants), "--think-seconds", "0", "--ramp-seconds", "0"),
        *("--study-config", str(study), "--cache-dir", str(planner_cache), "--no-assets"),
        *("--floor", "--json", str(figures), *more),
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    out: dict[str, Any] = json.loads(figures.read_text())
    assert out["completed"] == participants
    # The floor was sent the same participant requests (and answered each with 200), and the
    # ratio of the two servers' CPU per request is reported.
    floor = out["floor"]
    assert (floor["requests"], floor["methods"]) == (out["requests"], out["methods"])
    assert out["server_cpu_ms_per_request"] > 0 and floor["server_cpu_ms_per_request"] > 0
    ratio = out["server_cpu_ms_per_request"] / floor["server_cpu_ms_per_request"]
    assert out["cpu_ratio"] == round(ratio, 2)
    assert f"ratio {out['cpu_ratio']}" in run.stdout
    return out, run.stdout


def test_a_short_run_with_the_floor_reports_both_servers_cpu_and_their_ratio(
    tmp_path: Path, planner_cache: Path
) -> None:
    samples = tmp_path / "profile.txt"
    out, stdout = _short_run_with_the_floor(tmp_path, planner_cache, 2, "--profile", str(samples))
    assert "balancer" not in out and "balancer" not in out["floor"]
    # py-spy sampled the study server while the participants ran: where its CPU went.
    profile = out["profile"]
    assert samples.is_file() and profile["samples"] > 0
    groups = {g for g, _, _ in profile["by_group"]}
    assert sum(n for _, n, _ in profile["by_group"]) == profile["samples"]
    assert groups & {"SQLAlchemy", "Starlette and FastAPI", "uvicorn (HTTP, access log)"}
    assert "where the server's CPU went" in stdout


@pytest.mark.postgresql_only
def test_a_short_run_through_caddy_before_two_instances_splits_them_and_keeps_the_floor(
    database_backend: str, tmp_path: Path, planner_cache: Path
) -> None:
    assert POSTGRES_URL is not None and database_backend == "postgresql"
    more = ("--instances", "2", "--database-url", POSTGRES_URL)
    out, stdout = _short_run_with_the_floor(tmp_path, planner_cache, 4, *more)
    assert out["database"] == "postgresql"
    # Both instances answered participants (their access logs say so), the app's and the
    # floor's, and the /healthz polled through Caddy named the server processes that answered
    # it: one or both (a run this short polls it only a few times, and Caddy may send each
    # poll to the same instance).
    for balancer in (out["balancer"], out["floor"]["balancer"]):
        served = [i["requests"] for i in balancer["instances"]]
        assert len(served) == 2 and min(served) > 0, balancer
        assert balancer["caddy_cpu_ms_per_request"] > 0
    polls = out["balancer"]["health_polls"]
    assert 1 <= len(polls) <= 2 and sum(polls.values()) >= 1, polls
    assert "through Caddy: " in stdout and "floor through Caddy: " in stdout
