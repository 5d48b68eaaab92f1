"""The server's own address comes from its settings (`public_url`; in development the address
it listens on), never from a request's `Host`: the dashboard's links, redirects and the
dashboard's Origin check; and `/healthz` shows the server's folders to an experimenter only
(issue 11)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from pydantic import ValidationError

from app.main import create_app
from app.server.runtime import StudyRuntime
from app.settings import Settings
from tests.conftest import StudyData
from tests.live_server import serving
from tests.study.test_ends import PROLIFIC_CODES

PASSWORD = "a-long-test-password"
EVIL = {"Host": "evil.example"}
PUBLIC = "https://study.example.org"


def _login(c: httpx.Client, **headers: str) -> None:
    r = c.post("/api/admin/session", json={"password": PASSWORD}, headers=headers)
    assert r.status_code == 200, r.text


def test_health_shows_the_server_folders_to_an_experimenter_only(
    make_runtime: Callable[..., StudyRuntime], planner_params: Path | None
) -> None:
    runtime = make_runtime(admin_password=PASSWORD)
    cache = str(runtime.cache_dir)
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        public = c.get("/healthz")
        assert public.status_code == 200
        body = public.json()
        assert body["status"] == "ok" and body["planner"]["robots"]
        assert body["planner"]["cache_dir"] is None
        assert body["planner"]["parameters"]
        assert all(
            p["file"] is None and p["sha256"] for p in body["planner"]["parameters"].values()
        )
        assert cache not in public.text and str(Path(cache).resolve()) not in public.text
        assert "/" not in public.text.replace("\\/", "")  # no path of any kind
        _login(c)
        full = c.get("/healthz").json()
        assert full["planner"]["cache_dir"] == cache
        assert all(Path(p["file"]).is_absolute() for p in full["planner"]["parameters"].values())
        # ... and which server process answered (host:pid), for the experimenter only.
        assert body["instance"] is None and full["instance"].endswith(f":{os.getpid()}")
        assert {**full, "planner": None, "instance": None} == {**body, "planner": None}


def test_the_control_page_links_to_the_servers_own_address(
    make_runtime: Callable[..., StudyRuntime],
) -> None:
    runtime = make_runtime(admin_password=PASSWORD)
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        _login(c)
        control = c.get("/api/admin/control", headers=EVIL)
        assert control.status_code == 200, control.text
        # Development: the address the server listens on.
        assert control.json()["entry_link"].startswith(f"{url}/?PROLIFIC_PID=")
        assert f"--url {url} " in control.json()["bots_command"]
        assert "evil" not in control.text

    runtime = make_runtime(admin_password=PASSWORD, public_url=PUBLIC + "/")
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        _login(c)
        control = c.get("/api/admin/control", headers=EVIL).json()
        assert control["entry_link"].startswith(f"{PUBLIC}/?PROLIFIC_PID=")
        assert f"--url {PUBLIC} " in control["bots_command"]


def test_a_redirect_does_not_name_the_requests_host(
    make_runtime: Callable[..., StudyRuntime],
) -> None:
    runtime = make_runtime(admin_password=PASSWORD)
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        for path in ("/healthz/", "/api/study/", "/admin/", "/admin/overview", "/docs"):
            r = c.get(path, headers=EVIL)
            location = r.headers.get("location")
            if r.is_redirect:
                assert location is not None and location.startswith("/"), (path, location)
                assert not location.startswith("//"), (path, location)
            assert "evil" not in (location or ""), (path, location)


@pytest.mark.parametrize(
    "origin",
    [
        "https://127.0.0.1:{port}",  # another scheme
        "http://127.0.0.1:1",  # another port
        "http://localhost.evil.example:{port}",
        "http://127.0.0.1:{port}.evil.example",
        "http://127.0.0.1",
    ],
)
def test_the_dashboard_origin_check_compares_scheme_host_and_port(
    make_runtime: Callable[..., StudyRuntime], origin: str
) -> None:
    runtime = make_runtime(admin_password=PASSWORD)
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        port = url.rsplit(":", 1)[1]
        foreign = {"Origin": origin.format(port=port)}
        r = c.post("/api/admin/session", json={"password": PASSWORD}, headers=foreign)
        assert r.status_code == 403, (foreign, r.text)
        # The server's own origin, whatever Host the request names.
        _login(c, Origin=url, **EVIL)
        _login(c, Origin=url.replace("127.0.0.1", "localhost"))


def test_with_a_public_url_only_its_origin_is_the_dashboards(
    make_runtime: Callable[..., StudyRuntime],
) -> None:
    runtime = make_runtime(admin_password=PASSWORD, public_url=PUBLIC)
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        for origin in (url, "http://study.example.org", "https://study.example.org:8443"):
            r = c.post(
                "/api/admin/session", json={"password": PASSWORD}, headers={"Origin": origin}
            )
            assert r.status_code == 403, origin
        _login(c, Origin=PUBLIC)
        _login(c, Origin="https://STUDY.example.org:443")


def test_production_needs_a_public_url(
    make_runtime: Callable[..., StudyRuntime], study_data: StudyData
) -> None:
    with pytest.raises(ValidationError, match="CALIBRATE_PUBLIC_URL"):
        Settings(environment="production", admin_password=PASSWORD)
    for bad in ("study.example.org", "ftp://study.example.org", "https://", "https://x.org/?a=1"):
        with pytest.raises(ValidationError, match="public_url"):
            Settings(public_url=bad)
    assert Settings(public_url="https://x.org/").public_url == "https://x.org"
    assert Settings(host="::1", port=9000).base_url == "http://[::1]:9000"
    for field in ("researcher", "institution", "ethics_approval", "payment", "withdrawal"):
        study_data["consent"][field] = f"The real {field}"
    study_data["consent"].pop("contact")
    study_data["recruitment"]["prolific"] = PROLIFIC_CODES
    study_data["recruitment"]["allow_anonymous"] = False
    live = make_runtime(
        study_data, environment="production", admin_password=PASSWORD, public_url=PUBLIC
    )
    assert live.settings.base_url == PUBLIC
