"""Several server processes on one database, and a `kill -9` in the middle of a busy run."""

from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import httpx
import pytest

from analysis.bots import BotResult, run_bots
from app.server.runtime import StudyRuntime
from tests.processes import alive, busy_participants, each_completed_once, server_processes

pytestmark = pytest.mark.both_databases
PASSWORD = "a-long-test-password"


def test_an_admin_login_made_through_one_process_works_on_another(runtime: StudyRuntime) -> None:
    with server_processes() as start:
        env = {"CALIBRATE_ADMIN_PASSWORD": PASSWORD, "CALIBRATE_ADMIN_MAX_FAILURES": "3"}
        one, two = start.together(runtime, 2, env)
        with (
            httpx.Client(base_url=one.url, timeout=30) as a,
            httpx.Client(base_url=two.url, timeout=30) as b,
        ):
            assert a.post("/api/admin/session", json={"password": PASSWORD}).status_code == 200
            cookie = {"Cookie": f"calibrate_admin={a.cookies['calibrate_admin']}"}
            assert b.get("/api/admin/overview", headers=cookie).status_code == 200
            # A restart logs nobody out.
            one.stop()
            one = start(runtime, env=env)
            with httpx.Client(base_url=one.url, timeout=30) as again:
                assert again.get("/api/admin/overview", headers=cookie).status_code == 200
                # Logging out through one process ends the session for all.
                assert b.delete("/api/admin/session", headers=cookie).status_code == 200
                assert again.get("/api/admin/overview", headers=cookie).status_code == 401
                # The lock-out is shared too: three wrong passwords on one, refused on the other.
                for _ in range(3):
                    wrong = again.post("/api/admin/session", json={"password": "nope"})
                    assert wrong.status_code == 401
                held = b.post("/api/admin/session", json={"password": PASSWORD})
                assert held.status_code == 429
                assert int(held.headers["retry-after"]) >= 1


def test_a_kill_9_mid_run_loses_and_doubles_nothing(runtime: StudyRuntime) -> None:
    with server_processes() as start:
        server = start(runtime)
        results: list[BotResult] = []
        bots = threading.Thread(
            target=lambda: results.extend(run_bots(server.url, 8, concurrency=8)), daemon=True
        )
        bots.start()
        deadline = time.monotonic() + 120
        while busy_participants(runtime) < 6 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert busy_participants(runtime) >= 6, "the bots did not get going"
        server.kill()
        restarted = start(runtime, port=server.port)
        bots.join(timeout=600)
        assert not bots.is_alive()
        assert [(r.index, r.error) for r in results if not r.completed] == []
        assert httpx.get(f"{restarted.url}/healthz", timeout=10).json()["status"] == "ok"
    each_completed_once(runtime, 8)


def test_two_worker_processes_serve_one_database(runtime: StudyRuntime) -> None:
    # `python -m app --workers 2`: on SQLite their writes take turns on the writer file lock.
    with server_processes() as start:
        server = start(runtime, env={"CALIBRATE_WORKERS": "2"})
        results = run_bots(server.url, 6, concurrency=6)
        assert [(r.index, r.error) for r in results if not r.completed] == []
    each_completed_once(runtime, 6)


def _children(pid: int) -> set[int]:
    """The processes whose parent is `pid` (Linux: from each thread's children list)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out |= {int(c) for c in (task / "children").read_text().split()}
    return out


def test_a_kill_9_of_the_main_process_takes_its_workers_and_frees_the_port(
    runtime: StudyRuntime,
) -> None:
    # `python -m app --workers 2`: the workers must not go on serving the port for minutes
    # after their supervisor is killed, and a restart on the same port must bind.
    with server_processes() as start:
        server = start(runtime, env={"CALIBRATE_WORKERS": "2"})
        assert server.proc is not None
        workers = _children(server.proc.pid)
        assert workers, "the supervisor started no worker processes"
        server.kill()
        deadline = time.monotonic() + 20
        while any(alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [w for w in workers if alive(w)], "workers outlived their supervisor"
        again = start(runtime, port=server.port)
        assert httpx.get(f"{again.url}/healthz", timeout=10).status_code == 200
