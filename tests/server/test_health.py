"""`/healthz` when the database is gone: an answer that says so, not an error; with a random
seed that cannot be planned: ready without it, naming it."""

from __future__ import annotations

from pathlib import Path

import httpx
from sqlalchemy.engine import make_url

from app.main import create_app
from app.server.runtime import StudyRuntime
from tests.conftest import UR5_POOL, UR5_UNPLANNABLE, prepared_ur5_runtime
from tests.live_server import serving


def test_health_says_degraded_when_the_database_cannot_be_opened(
    client: httpx.Client, runtime: StudyRuntime
) -> None:
    assert client.get("/healthz").json()["database"]["ok"]
    database = make_url(runtime.settings.database_url).database
    assert database is not None
    path = Path(database)
    runtime.engine.dispose()  # the pooled connections hold the file open
    path.rename(path.with_name("moved.db"))
    path.mkdir()  # where the file was, nothing SQLite can open

    r = client.get("/healthz")

    assert r.status_code == 200
    h = r.json()
    assert h["status"] == "degraded"
    assert h["database"] == {
        "ok": False,
        "revision": None,
        "head": h["database"]["head"],
        "writes": "ok",
        "write_error": None,
    }
    assert h["database"]["head"] is not None


def test_health_names_a_random_seed_left_out_and_the_pool_is_ready_without_it(
    ur5_study: Path, planner_cache: Path, tmp_path: Path
) -> None:
    """Issue 31: the UR5's unplannable seed is left out; once the rest of the pool is ready,
    `pool_ready` is true, the server is ok, and `skipped` says which seed and why."""
    with (
        prepared_ur5_runtime(ur5_study, planner_cache, tmp_path) as runtime,
        serving(create_app(runtime=runtime)) as url,
    ):
        health = httpx.get(f"{url}/healthz", timeout=30).json()
    planner = health["planner"]
    assert health["status"] == "ok" and planner["ok"] and planner["error"] is None
    assert planner["pool_ready"] is True
    n = 2 + UR5_POOL - 1  # belief, static and the plannable seeds
    assert planner["preparation"]["ur5"] == {
        "ready": n,
        "expected": n,
        "random_ready": UR5_POOL - 1,
        "skipped": 1,
    }
    [skipped] = planner["skipped"]
    assert (skipped["robot"], skipped["seed"]) == ("ur5", UR5_UNPLANNABLE)
    assert skipped["reason"].startswith("InfeasibleProblemError: ur5: could not meet")
