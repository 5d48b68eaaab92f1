"""Shared fixtures: a small test study, a real database per test, the app and a live server.

Databases: a SQLite file per test; a test marked `both_databases` runs a second time on a new
database of the PostgreSQL server named by `CALIBRATE_TEST_POSTGRES_URL` (scripts/test.sh
starts one). Without that server such a run fails, naming the setting.

The test study has two robots (Robot A with query points, Robot B with drawing), T = 2, a random
pool of 3 and a short required watch time (3 % of each motion), so a whole participant takes
seconds. Planned sequences and recordings are cached under `.calibrate_cache/tests` (or
`$CALIBRATE_TEST_CACHE`) and shared by every test; the first run plans them. Chromium plays
each motion in real time, so the browser tests' studies plan 1 s motions (`short_motions`).
"""

from __future__ import annotations

import copy
import math
import os
import secrets
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi import FastAPI
from playwright.sync_api import Browser, sync_playwright
from sqlalchemy import Connection, create_engine
from sqlalchemy.engine import make_url

from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.main import create_app
from app.server.runtime import StudyRuntime, build_runtime
from app.settings import Settings
from tests.analysis.cli import run_module
from tests.browser import launch_chromium
from tests.live_server import serving

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STUDY = DEFAULT_CONFIG_DIR / "study.toml"
# Every server a test starts would also simulate its robots' science check in a process of its
# own: off unless a test asks for it (tests/preparation/test_science.py, tests/dashboard).
os.environ.setdefault("CALIBRATE_SCIENCE_CHECK", "false")
TEST_CACHE = Path(os.environ.get("CALIBRATE_TEST_CACHE", REPO / ".calibrate_cache" / "tests"))
POSTGRES_URL = os.environ.get("CALIBRATE_TEST_POSTGRES_URL")
BACKENDS = ("sqlite", "postgresql")

StudyData = dict[str, Any]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v)} as TOML")


def dump_toml(data: StudyData) -> str:
    """A TOML document for `data` (top-level scalars first, then one table per dict)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def small_study_data() -> StudyData:
    """The default study, shrunk for tests."""
    with DEFAULT_STUDY.open("rb") as fh:
        data = tomllib.load(fh)
    data["id"] = "test-study"
    data["design"].update(demonstrations=2, random_pool_size=3, robot_order="random")
    # 3 % of a motion (0.2 s of the 6.8 s ones): the server still times every play, but an HTTP
    # participant or bot sleeps little; tests of the watch-time check set their own fraction.
    data["calibration"] = {"min_watch_fraction": 0.03, "clock_slack_seconds": 0.0}
    robots = {r["id"]: r for r in data["robots"]}
    data["robots"] = [
        {**robots["robot_a"], "estimation": "query_points"},
        {**robots["robot_b"], "estimation": "drawing"},
    ]
    data["recruitment"].update(completion_code="TESTCODE1")
    # One attention check (robot 2's ratings) keeps the test study short; tests of the
    # exclusion rules add the second.
    data["attention_checks"] = [{**data["attention_checks"][0], "robot_position": 2}]
    data["exclusion"].update(min_completion_minutes=0)  # a test participant takes seconds
    return data


# The files that take longest (docs/benchmarks.md: the sums of a quiet run's --junitxml times),
# longest first. They are handed out first
# (pyproject.toml turns off xdist's ordering by number of tests), so the short files fill in
# the end and the workers finish together instead of one running a long file on its own.
LONGEST_FIRST = (
    "tests/preparation/test_adaptive_jobs.py",
    "tests/server/test_reverse_proxy.py",
    "tests/test_processes.py",
    "tests/analysis/test_power.py",
    "tests/server/test_fuzz_dashboard.py",
    "tests/e2e/test_adaptive.py",
    "tests/analysis/test_report.py",
    "tests/server/test_fuzz_participant.py",
    "tests/server/test_fuzz_adaptive.py",
    "tests/e2e/test_accessibility.py",
    "tests/e2e/test_csp.py",
    "tests/analysis/test_pipeline.py",
    "tests/e2e/test_participant.py",
    "tests/server/test_concurrency.py",
    "tests/analysis/test_simulate.py",
    "tests/analysis/test_new_robot.py",
    "tests/e2e/test_drafts.py",
    "tests/analysis/test_bench_server.py",
    "tests/dashboard/test_adaptive_results.py",
    "tests/core/recordings/test_browser.py",
    "tests/fitting/test_pipeline.py",
    "tests/e2e/test_accessibility_default.py",
    "tests/fitting/test_study_drawings.py",
    "tests/server/test_flow.py",
    "tests/fitting/test_mrf.py",
    "tests/server/test_bots.py",
    "tests/analysis/test_fit_belief.py",
    "tests/e2e/test_accessibility_prestudy.py",
    "tests/dashboard/test_e2e.py",
    "tests/e2e/test_offline.py",
    "tests/e2e/test_pr2_view.py",
    "tests/e2e/test_refused_browser.py",
    "tests/e2e/test_prestudy.py",
    "tests/dashboard/test_api.py",
    "tests/dashboard/test_adaptive_bots.py",
    "tests/e2e/test_exclusion_rules.py",
    "tests/server/test_input_bounds.py",
    "tests/server/test_bad_input.py",
    "tests/study/test_arrival.py",
)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "both_databases: run the test on SQLite and on PostgreSQL")
    config.addinivalue_line(
        "markers", "postgresql_only: run the test on PostgreSQL only (what SQLite does not have)"
    )


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The longest files first (`LONGEST_FIRST`), each file's tests in their own order."""
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.partition("::")[0], len(rank)))


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "database_backend" not in metafunc.fixturenames:
        return
    if metafunc.definition.get_closest_marker("postgresql_only"):
        metafunc.parametrize("database_backend", ["postgresql"], indirect=True)
    elif metafunc.definition.get_closest_marker("both_databases"):
        metafunc.parametrize("database_backend", BACKENDS, indirect=True)


@pytest.fixture
def database_backend(request: pytest.FixtureRequest) -> str:
    """ "sqlite", or "postgresql" for the second run of a `both_databases` test."""
    backend: str = getattr(request, "param", "sqlite")
    if backend == "postgresql" and not POSTGRES_URL:
        message = "no PostgreSQL server: set CALIBRATE_TEST_POSTGRES_URL (scripts/test.sh does)"
        pytest.fail(message)
    return backend


@pytest.fixture
def new_database_url(database_backend: str, tmp_path: Path) -> Iterator[Callable[[str], str]]:
    """`make(name)`: the URL of an empty database of this test's backend (the same for the
    same name); PostgreSQL databases are dropped after the test."""
    made: dict[str, str] = {}

    def make(name: str = "db") -> str:
        if name in made:
            return made[name]
        if database_backend == "sqlite":
            made[name] = f"sqlite:///{tmp_path / (name + '.db')}"
            return made[name]
        assert POSTGRES_URL is not None
        base = make_url(POSTGRES_URL)
        db = f"calibrate_test_{secrets.token_hex(6)}"
        with _postgres_admin(POSTGRES_URL) as conn:
            conn.exec_driver_sql(f'CREATE DATABASE "{db}"')
        made[name] = base.set(database=db).render_as_string(hide_password=False)
        return made[name]

    yield make
    if database_backend == "postgresql" and made:
        assert POSTGRES_URL is not None
        with _postgres_admin(POSTGRES_URL) as conn:
            for url in made.values():
                conn.exec_driver_sql(
                    f'DROP DATABASE IF EXISTS "{make_url(url).database}" WITH (FORCE)'
                )


@contextmanager
def _postgres_admin(url: str) -> Iterator[Connection]:
    """An autocommit connection to the server's `postgres` database."""
    engine = create_engine(make_url(url).set(database="postgres"), isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as conn:
            yield conn
    finally:
        engine.dispose()


@pytest.fixture
def database_url(new_database_url: Callable[[str], str]) -> str:
    """An empty database of the test's backend."""
    return new_database_url("db")


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """Debian's Chromium under Playwright, one per test module (tests/browser.py)."""
    with sync_playwright() as p:
        b = launch_chromium(p)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="session")
def planner_cache() -> Path:
    """Planned sequences and recordings shared by the whole test session (and later runs)."""
    TEST_CACHE.mkdir(parents=True, exist_ok=True)
    return TEST_CACHE


def private_cache(planner_cache: Path, folder: Path) -> Path:
    """A cache folder of a test's own whose planned demonstrations and recordings are the
    shared cache's (linked, not copied), for what a test writes into the cache (e.g. a power
    analysis's latest report, a science check's verdict) to stay in the test."""
    folder.mkdir(parents=True, exist_ok=True)
    for part in planner_cache.iterdir():
        if part.name not in ("power", "science"):
            (folder / part.name).symlink_to(part, target_is_directory=part.is_dir())
    return folder


SHORT_MOTION_S = 1.0
"""The browser tests' motions (s). Chromium plays each in real time: with the viewer's holds
before and after it, a play takes 3.8 s instead of 6.8 s."""


QUICK_PLANNER = {"N": 25, "n_candidates": 4}
"""Waypoints and candidate pairs of the planner in the adaptive condition's tests (the
default's 60-70 and 10): it plans while those tests wait, so each step takes a fraction of the
time, by the same code (T = 3 needs 3 candidates)."""


def planner_file(tmp_path_factory: pytest.TempPathFactory, name: str, **update: Any) -> Path:
    """The robots' planner file (`study_config/params/remp.toml`) with `update` in every
    robot's table. The sequence cache is keyed by the parameters, so a study planned with it
    is planned once into the test cache like any other."""
    with (DEFAULT_CONFIG_DIR / "params" / "remp.toml").open("rb") as fh:
        tables = tomllib.load(fh)
    for table in tables.values():
        table.update(update)
    path = tmp_path_factory.mktemp(name) / "remp.toml"
    path.write_text(dump_toml(tables))
    return path


@pytest.fixture(scope="session")
def short_motions(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robots' planner file with every motion `SHORT_MOTION_S` long. The planner places
    the same waypoints whatever the duration (it only times them)."""
    return planner_file(tmp_path_factory, "short_motions", duration=SHORT_MOTION_S)


@pytest.fixture(scope="session")
def quick_planner(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robots' planner file with `QUICK_PLANNER` (for the adaptive condition's tests)."""
    return planner_file(tmp_path_factory, "quick_planner", **QUICK_PLANNER)


@pytest.fixture(scope="session")
def quick_short_motions(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`quick_planner` with `short_motions`' motions (the adaptive condition in Chromium)."""
    return planner_file(
        tmp_path_factory, "quick_short_motions", duration=SHORT_MOTION_S, **QUICK_PLANNER
    )


UR5_URDF = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
UR5_POOL = 7
UR5_UNPLANNABLE = 6
"""The seed of `ur5_study`'s random pool the planner cannot plan."""


@pytest.fixture(scope="session")
def ur5_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Issue 31's robot: the study file of the UR5 folder `analysis.new_robot` writes (its
    default 5 cm cells, as a user runs it), shrunk to T = 2, a random pool of `UR5_POOL` and
    short plays, planned with the planner's projection onto the plane unlimited
    (`onto_plane_max_step = inf`, the planner before 4c9f40c): random seed `UR5_UNPLANNABLE`
    then cannot be planned, its second move an InfeasibleProblemError (the hand leaves the
    plane between waypoints): a real planner failure on a short pool. Its sequences go to the
    shared test cache like any other (the cache is keyed by the robot's content, not its
    folder); a seed left out is planned again by each preparation, as the planner caches no
    failure."""
    out = tmp_path_factory.mktemp("ur5") / "ur5_study"
    proc = run_module(
        "analysis.new_robot",
        *("--urdf", UR5_URDF, "--hand", "ee_link", "--id", "ur5", "--name", "Robot U"),
        *("--table-height", "0.0", "--no-science-check", "--out", str(out)),
    )
    assert proc.returncode == 0, proc.stderr
    data = tomllib.loads((out / "study.toml").read_text())
    data["id"] = "ur5-study"
    remp = tomllib.loads((out / "params" / "remp.toml").read_text())
    remp["ur5"]["onto_plane_max_step"] = math.inf
    (out / "unlimited_remp.toml").write_text(dump_toml({"ur5": remp["ur5"]}))
    data["design"].update(
        demonstrations=2, random_pool_size=UR5_POOL, planner_params="unlimited_remp.toml"
    )
    data["calibration"] = {"min_watch_fraction": 0.03, "clock_slack_seconds": 0.0}
    data["exclusion"]["min_completion_minutes"] = 0
    (out / "study.toml").write_text(dump_toml(data))
    return out / "study.toml"


@contextmanager
def prepared_ur5_runtime(
    study: Path, planner_cache: Path, folder: Path, **settings: Any
) -> Iterator[StudyRuntime]:
    """The server's runtime on the `ur5_study` (SQLite in `folder`), once its random pool's
    background preparation is done (the unplannable seed left out); disposed after."""
    runtime = build_runtime(
        Settings(
            database_url=f"sqlite:///{folder / 'study.db'}",
            study_config=study,
            cache_dir=planner_cache,
            show_progress=False,
            prepare_workers=2,
            **settings,
        )
    )
    try:
        background = runtime.prepared.background
        assert background is not None and background.wait(timeout=600)
        yield runtime
    finally:
        runtime.engine.dispose()


@pytest.fixture
def planner_params() -> Path | None:
    """The planner file of every study `make_runtime` builds (`design.planner_params`) unless
    the study names its own; None: each robot's own file. tests/e2e gives `short_motions`."""
    return None


@pytest.fixture
def study_data() -> StudyData:
    """A fresh copy of the test study's data, to edit before `make_runtime`."""
    return copy.deepcopy(small_study_data())


@pytest.fixture
def make_runtime(
    tmp_path: Path,
    planner_cache: Path,
    new_database_url: Callable[[str], str],
    planner_params: Path | None,
) -> Iterator[Callable[..., StudyRuntime]]:
    """Build a runtime for a study (default: the test study) on a new database (the same
    database again for the same `name`), planned with `planner_params` when given."""
    made: list[StudyRuntime] = []

    def make(data: StudyData | None = None, name: str = "study", **settings: Any) -> StudyRuntime:
        study = data if data is not None else small_study_data()
        if planner_params is not None and "planner_params" not in study["design"]:
            study = {**study, "design": {**study["design"], "planner_params": str(planner_params)}}
        path = tmp_path / f"{name}.toml"
        path.write_text(dump_toml(study))
        s = Settings(
            database_url=new_database_url(name),
            study_config=path,
            cache_dir=planner_cache,
            show_progress=False,
            # Every test participant comes from 127.0.0.1: the limit's own tests set it.
            **{"entry_limit_per_address": 0, **settings},
        )
        rt = build_runtime(s)
        made.append(rt)
        return rt

    yield make
    for rt in made:
        rt.engine.dispose()


@pytest.fixture
def runtime(make_runtime: Callable[..., StudyRuntime]) -> StudyRuntime:
    """The test study on a fresh database."""
    return make_runtime()


@pytest.fixture
def app(runtime: StudyRuntime) -> FastAPI:
    """The web application over `runtime`."""
    return create_app(runtime=runtime)


@pytest.fixture
def live_server(app: FastAPI) -> Iterator[str]:
    """The real server (uvicorn on 127.0.0.1, a free port) for `app`; yields its URL."""
    with serving(app) as url:
        yield url


@pytest.fixture
def client(live_server: str) -> Iterator[httpx.Client]:
    """An HTTP client for the live test server."""
    with httpx.Client(base_url=live_server, timeout=30) as c:
        yield c
