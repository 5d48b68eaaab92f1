"""Shared fixtures: a small test study, a real SQLite file per test, the app and a live server.

The test study has two robots (Robot A with query points, Robot B with drawing), T = 2, a random
pool of 3 and a short required watch time, so a whole participant takes seconds. Planned
sequences and recordings are cached under `.calibrate_cache/tests` (or
`$CALIBRATE_TEST_CACHE`) and shared by every test; the first run plans them.
"""

from __future__ import annotations

import copy
import os
import socket
import threading
import time
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn
from fastapi import FastAPI

from app.main import create_app
from app.robots.config import DEFAULT_CONFIG_DIR
from app.settings import Settings
from app.study.runtime import StudyRuntime, build_runtime

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STUDY = DEFAULT_CONFIG_DIR / "study.toml"
TEST_CACHE = Path(os.environ.get("CALIBRATE_TEST_CACHE", REPO / ".calibrate_cache" / "tests"))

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
    data["calibration"] = {"min_watch_fraction": 0.1, "clock_slack_seconds": 0.0}
    robots = {r["id"]: r for r in data["robots"]}
    data["robots"] = [
        {**robots["robot_a"], "estimation": "query_points"},
        {**robots["robot_b"], "estimation": "drawing"},
    ]
    data["recruitment"].update(completion_code="TESTCODE1")
    data["attention_check"].update(robot_position=2)
    return data


@pytest.fixture(scope="session")
def planner_cache() -> Path:
    """Planned sequences and recordings shared by the whole test session (and later runs)."""
    TEST_CACHE.mkdir(parents=True, exist_ok=True)
    return TEST_CACHE


@pytest.fixture
def study_data() -> StudyData:
    """A fresh copy of the test study's data, to edit before `make_runtime`."""
    return copy.deepcopy(small_study_data())


@pytest.fixture
def make_runtime(tmp_path: Path, planner_cache: Path) -> Iterator[Callable[..., StudyRuntime]]:
    """Build a runtime for a study (default: the test study) on a new SQLite file."""
    made: list[StudyRuntime] = []

    def make(data: StudyData | None = None, name: str = "study", **settings: Any) -> StudyRuntime:
        path = tmp_path / f"{name}.toml"
        path.write_text(dump_toml(data if data is not None else small_study_data()))
        s = Settings(
            database_url=f"sqlite:///{tmp_path / (name + '.db')}",
            study_config=path,
            cache_dir=planner_cache,
            show_progress=False,
            **settings,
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.fixture
def live_server(app: FastAPI) -> Iterator[str]:
    """The real server (uvicorn on 127.0.0.1, a free port) for `app`; yields its URL."""
    port = _free_port()
    server = uvicorn.Server(
        uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", access_log=False)
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    for _ in range(200):
        if server.started:
            break
        time.sleep(0.05)
    else:
        raise RuntimeError("the test server did not start")
    yield f"http://127.0.0.1:{port}"
    server.should_exit = True
    thread.join(timeout=10)


@pytest.fixture
def client(live_server: str) -> Iterator[httpx.Client]:
    """An HTTP client for the live test server."""
    with httpx.Client(base_url=live_server, timeout=30) as c:
        yield c
