"""The client address (the login lock-out's key) comes from X-Forwarded-For only when the
request comes from a trusted proxy: nobody resets a lock-out by inventing the header, and
behind a trusted proxy participants and experimenters are not lumped together."""

from __future__ import annotations

from collections.abc import Callable

import httpx

from app.main import create_app
from app.study.runtime import StudyRuntime
from tests.server import serving

PASSWORD = "a-long-test-password"


def _login(c: httpx.Client, password: str, client: str) -> int:
    r = c.post(
        "/api/admin/session", json={"password": password}, headers={"X-Forwarded-For": client}
    )
    return r.status_code


def test_a_forged_forwarded_header_does_not_reset_the_lockout(
    make_runtime: Callable[..., StudyRuntime],
) -> None:
    runtime = make_runtime(admin_password=PASSWORD, admin_max_failures=3)
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        assert [_login(c, "nope", f"10.0.0.{i}") for i in range(3)] == [401] * 3
        assert _login(c, PASSWORD, "10.0.0.99") == 429


def test_behind_a_trusted_proxy_each_forwarded_client_has_its_own_count(
    make_runtime: Callable[..., StudyRuntime],
) -> None:
    runtime = make_runtime(
        admin_password=PASSWORD, admin_max_failures=3, trusted_proxies="127.0.0.1"
    )
    with serving(create_app(runtime=runtime)) as url, httpx.Client(base_url=url) as c:
        assert [_login(c, "nope", "203.0.113.7") for _ in range(3)] == [401] * 3
        assert _login(c, PASSWORD, "203.0.113.7") == 429
        assert _login(c, PASSWORD, "198.51.100.20") == 200
