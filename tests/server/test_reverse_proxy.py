"""The production set-up of the guide, for real: Caddy (`docs/deploy/Caddyfile`) terminating
HTTPS in front of the study server on PostgreSQL, and two independent study servers (two hosts'
worth: separate processes and ports) behind one Caddy and one PostgreSQL (issue 33)."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest

from analysis.bots import BotResult, run_bots
from analysis.proxy import Caddy, caddy_in_front
from app.server.runtime import StudyRuntime
from tests.conftest import StudyData
from tests.live_server import _free_port
from tests.participant import Participant
from tests.processes import busy_participants, each_completed_once, server_processes
from tests.study.test_ends import PROLIFIC_CODES

pytestmark = pytest.mark.postgresql_only
PASSWORD = "a-long-test-password"
LINK = {"PROLIFIC_PID": "5f0123456789abcdef0proxy", "STUDY_ID": "st1", "SESSION_ID": "s-proxy"}


def _production(study_data: StudyData) -> StudyData:
    for field in ("researcher", "institution", "ethics_approval", "payment", "withdrawal"):
        study_data["consent"][field] = f"The real {field}"
    study_data["consent"].pop("contact")
    study_data["recruitment"]["prolific"] = PROLIFIC_CODES
    study_data["recruitment"]["allow_anonymous"] = False
    return study_data


def _log_in(c: httpx.Client, proxy: Caddy, password: str = PASSWORD, **headers: str) -> int:
    r = c.post(
        "/api/admin/session",
        json={"password": password},
        headers={"Origin": proxy.url, **headers},
    )
    return r.status_code


def test_a_participant_and_the_experimenter_through_caddy_on_two_workers(
    make_runtime: Callable[..., StudyRuntime], study_data: StudyData, tmp_path: Path
) -> None:
    port = _free_port()
    public = f"https://127.0.0.1:{port}"
    runtime = make_runtime(
        _production(study_data),
        environment="production",
        admin_password=PASSWORD,
        public_url=public,
    )
    env = {
        "CALIBRATE_ENVIRONMENT": "production",
        "CALIBRATE_ADMIN_PASSWORD": PASSWORD,
        "CALIBRATE_PUBLIC_URL": public,
        "CALIBRATE_TRUSTED_PROXIES": "127.0.0.1",
        "CALIBRATE_WORKERS": "2",
        "CALIBRATE_ADMIN_MAX_FAILURES": "3",
    }
    with server_processes() as start:
        server = start(runtime, env=env)
        with caddy_in_front(tmp_path / "caddy", [f"127.0.0.1:{server.port}"], port) as proxy:
            # Plain HTTP only redirects.
            with httpx.Client() as plain:
                r = plain.get(f"{proxy.http_url}/study?x=1")
            assert r.status_code == 308
            assert r.headers["location"] == f"{proxy.url}/study?x=1"

            with proxy.client() as c:
                page = c.get("/")
                assert page.status_code == 200
                assert "max-age=" in page.headers["strict-transport-security"]
                done = Participant(c, LINK).take_study()
                assert done["kind"] == "complete"

            # The experimenter: a Secure session cookie that works over the proxy.
            with proxy.client("127.0.0.2") as admin:
                assert _log_in(admin, proxy) == 200
                cookie = next(
                    h
                    for h in admin.post(
                        "/api/admin/session",
                        json={"password": PASSWORD},
                        headers={"Origin": proxy.url},
                    ).headers.get_list("set-cookie")
                    if h.startswith("calibrate_admin=")
                )
                assert "Secure" in cookie and "HttpOnly" in cookie
                overview = admin.get("/api/admin/overview")
                assert overview.status_code == 200, overview.text
                assert overview.json()["completed"] == 1

            # The lock-out counts the real client Caddy names, whatever X-Forwarded-For that
            # client sends itself: a new forged address per attempt resets nothing.
            with proxy.client("127.0.0.3") as guesser:
                for i in range(3):
                    forged = {"X-Forwarded-For": f"198.51.100.{i}"}
                    assert _log_in(guesser, proxy, "wrong password", **forged) == 401
                forged = {"X-Forwarded-For": "198.51.100.99"}
                assert _log_in(guesser, proxy, **forged) == 429
            # ... and only that client: another one behind the same proxy logs in.
            with proxy.client("127.0.0.4") as other:
                assert _log_in(other, proxy) == 200


def _instances(c: httpx.Client, n: int) -> list[str]:
    seen = []
    for _ in range(n):
        r = c.get("/healthz")
        assert r.status_code == 200
        seen.append(r.json()["instance"])
    return seen


def test_two_instances_behind_one_balancer_share_the_study_and_survive_a_kill(
    runtime: StudyRuntime, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    port = _free_port()
    env = {
        "CALIBRATE_ADMIN_PASSWORD": PASSWORD,
        "CALIBRATE_TRUSTED_PROXIES": "127.0.0.1",
        "CALIBRATE_PUBLIC_URL": f"https://127.0.0.1:{port}",
    }
    with server_processes() as start:
        one, two = start.together(runtime, 2, env)
        upstreams = [f"127.0.0.1:{one.port}", f"127.0.0.1:{two.port}"]
        with (
            caddy_in_front(tmp_path / "caddy", upstreams, port) as proxy,
            proxy.client() as admin,
        ):
            # Logged in through one instance, the session is good on the other: the requests
            # take turns, and every one of them sees the experimenter.
            assert _log_in(admin, proxy) == 200
            seen = _instances(admin, 6)
            assert None not in seen
            assert len(set(seen)) == 2
            assert all(a != b for a, b in itertools.pairwise(seen))

            # Bots take the study through the balancer, their requests taking turns too; one
            # instance is killed while they are under way, and every bot still completes.
            monkeypatch.setenv("SSL_CERT_FILE", str(proxy.root_certificate))
            results: list[BotResult] = []
            bots = threading.Thread(
                target=lambda: results.extend(
                    run_bots(proxy.url, 6, concurrency=6, watch_fraction=0.05)
                ),
                daemon=True,
            )
            bots.start()
            deadline = time.monotonic() + 120
            while busy_participants(runtime) < 4 and time.monotonic() < deadline:
                time.sleep(0.2)
            assert busy_participants(runtime) >= 4, "the bots did not get going"
            one.kill()
            bots.join(timeout=300)
            assert not bots.is_alive()
            assert [(r.index, r.error) for r in results if not r.completed] == []
            # The survivor serves every request now.
            assert len(set(_instances(admin, 4))) == 1
    each_completed_once(runtime, 6)
