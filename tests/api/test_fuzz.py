"""Schemathesis over the OpenAPI schema, once as a participant (their token) and once as the
experimenter (the dashboard cookie): no answer is a 5xx, and every answer fits the schema
(status code documented, content type, body, headers). Negative cases (bodies and parameters
that break the schema) must be refused with a 4xx.

Bounded and deterministic: a fixed number of examples per operation, derandomized, so the
run takes the same requests each time; on SQLite, and on PostgreSQL when the suite has one.
"""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis.checks import (
    content_type_conformance,
    negative_data_rejection,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from sqlalchemy.engine import make_url

from app.admin.auth import COOKIE_NAME
from app.main import create_app
from app.settings import Settings
from app.study.runtime import build_runtime
from tests.conftest import (
    BACKENDS,
    POSTGRES_URL,
    _postgres_admin,
    dump_toml,
    small_study_data,
)
from tests.participant import Participant
from tests.server import serving

PASSWORD = "a-long-test-password"
EXAMPLES = 10
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
    response_headers_conformance,
    negative_data_rejection,
]
FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=list(HealthCheck),
)


class Target:
    """The served app, a participant's token and a logged-in dashboard cookie."""

    def __init__(self, url: str, schema: dict[str, Any], token: str, cookie: str) -> None:
        self.url = url
        self.schema = schema
        self.token = token
        self.cookie = cookie


@pytest.fixture(scope="module", params=BACKENDS)
def database(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[str]:
    """A new database of each backend (PostgreSQL refuses what SQLite stores: NUL, big ids)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path_factory.mktemp('fuzz') / 'fuzz.db'}"
        return
    if not POSTGRES_URL:
        message = "no PostgreSQL server: set CALIBRATE_TEST_POSTGRES_URL (scripts/test.sh does)"
        pytest.fail(message)
    name = f"calibrate_fuzz_{secrets.token_hex(6)}"
    with _postgres_admin(POSTGRES_URL) as conn:
        conn.exec_driver_sql(f'CREATE DATABASE "{name}"')
    yield make_url(POSTGRES_URL).set(database=name).render_as_string(hide_password=False)
    with _postgres_admin(POSTGRES_URL) as conn:
        conn.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@contextmanager
def _served(
    folder: Path, planner_cache: Path, database: str, data: dict[str, Any]
) -> Iterator[tuple[Target, Participant]]:
    study = folder / "study.toml"
    study.write_text(dump_toml(data))
    runtime = build_runtime(
        Settings(
            database_url=database,
            study_config=study,
            cache_dir=planner_cache,
            show_progress=False,
            admin_password=PASSWORD,
            # the fuzzer's wrong passwords must not lock its own login out
            admin_max_failures=10_000,
            adaptive_workers=1,
        )
    )
    app = create_app(runtime=runtime)
    with serving(app) as url, httpx.Client(base_url=url, timeout=30) as c:
        p = Participant(c)
        assert p.enter().status_code == 200
        assert c.post("/api/admin/session", json={"password": PASSWORD}).status_code == 200
        yield Target(url, app.openapi(), p.token, c.cookies[COOKIE_NAME]), p
    runtime.engine.dispose()


@pytest.fixture(scope="module")
def target(
    tmp_path_factory: pytest.TempPathFactory, planner_cache: Path, database: str
) -> Iterator[Target]:
    folder = tmp_path_factory.mktemp("fuzz")
    with _served(folder, planner_cache, database, small_study_data()) as (served, _):
        yield served


@pytest.fixture(scope="module")
def adaptive_target(
    tmp_path_factory: pytest.TempPathFactory,
    planner_cache: Path,
    database: str,
    quick_planner: Path,
) -> Iterator[Target]:
    """An adaptive participant on the calibration page, its first motion watched: where the
    estimates between motions are taken (each valid one planned, by the quick planner)."""
    data = small_study_data()
    data["id"] = "fuzz-adaptive"
    data["design"].update(conditions=["adaptive"], planner_params=str(quick_planner))
    folder = tmp_path_factory.mktemp("fuzz-adaptive")
    with _served(folder, planner_cache, database, data) as (served, p):
        c = p.go_to("calibration")["content"]
        p.watch(0, c["demonstrations"][0]["duration_s"] * c["min_watch_fraction"])
        yield served


def _schema(target: Target) -> schemathesis.BaseSchema:
    schema = schemathesis.openapi.from_dict(target.schema)
    # The credentials are the test's (below), not a parameter to fuzz: leaving them out is the
    # 401 that tests/api/test_anonymous.py covers.
    schema.config.generation.update(with_security_parameters=False)
    return schema


@pytest.fixture(scope="module")
def api(target: Target) -> schemathesis.BaseSchema:
    return _schema(target)


@pytest.fixture(scope="module")
def adaptive_api(adaptive_target: Target) -> schemathesis.BaseSchema:
    return _schema(adaptive_target)


# The operations are chosen here, on the fixture's lazy schema: schemathesis runs a fixture's
# schema with the lazy schema's filters only, so a filter applied inside the fixture is lost.
# Not the dashboard, and not the login (its wrong passwords are the lock-out's business).
participants = schemathesis.pytest.from_fixture("api").exclude(path_regex="^/api/admin")
adaptive = schemathesis.pytest.from_fixture("adaptive_api").include(
    path_regex="^/api/participant/demonstrations"
)
# Logging out would end the fuzzer's own session.
experimenter = (
    schemathesis.pytest.from_fixture("api")
    .include(path_regex="^/api/admin")
    .exclude(method="DELETE", path="/api/admin/session")
)


FuzzCase = schemathesis.Case[Any]


def _call(case: FuzzCase, target: Target, headers: dict[str, str]) -> None:
    # negative_data_rejection judges only the negative cases (schema-breaking input)
    case.call_and_validate(base_url=target.url, headers=headers, checks=CHECKS)


@participants.parametrize()
@FUZZ
def test_the_participant_api_holds_its_schema(case: FuzzCase, target: Target) -> None:
    _call(case, target, {"Authorization": f"Bearer {target.token}"})


@experimenter.parametrize()
@FUZZ
def test_the_dashboard_api_holds_its_schema(case: FuzzCase, target: Target) -> None:
    _call(case, target, {"Cookie": f"{COOKIE_NAME}={target.cookie}"})


@adaptive.parametrize()
@FUZZ
def test_the_adaptive_estimates_hold_their_schema(case: FuzzCase, adaptive_target: Target) -> None:
    _call(case, adaptive_target, {"Authorization": f"Bearer {adaptive_target.token}"})
