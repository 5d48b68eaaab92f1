"""Preparing a study: the first sequences before `prepare_study` returns, the random pool in
worker processes behind it, only ready seeds offered, every recording on disk and readable, a
restart served from the cache without starting a worker (or loading a mesh), a robot whose
camera hides what the participant must see refused before any worker starts, and `/healthz`
saying how far it got.
"""

from __future__ import annotations

import dataclasses
import gzip
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest

import app.preparation.prepare as prepare_module
from app.core.errors import ConfigError, PlanningError
from app.core.planning.baselines import Baselines
from app.core.planning.cache import SequenceCache
from app.core.planning.provenance import ResolvedPlannerParams
from app.core.recordings import read_motion
from app.core.robots.model import load_robot
from app.preparation.prepare import Job, _claim, prepare_study
from app.server.runtime import StudyRuntime, renderer_version
from app.study.prepared import Inputs, PreparedStudy, RobotStatus, SequenceStore, Skipped
from app.study.study_file import StudyConfig, load_study_config
from tests.conftest import (
    DEFAULT_STUDY,
    UR5_POOL,
    UR5_UNPLANNABLE,
    dump_toml,
    planner_file,
    small_study_data,
)

CONFIG_DIR = DEFAULT_STUDY.parent
POOL = 3


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> StudyConfig:
    path = tmp_path_factory.mktemp("study") / "study.toml"
    path.write_text(dump_toml(small_study_data()))
    return load_study_config(path)


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory, planner_cache: Path) -> Path:
    """A cache holding the shared test cache's belief and static plans (planned once per test
    session) but no recordings and no random sequence past seed 0, so the pool is work."""
    root = tmp_path_factory.mktemp("cache")
    shared = planner_cache / "sequences"
    if shared.is_dir():
        shutil.copytree(shared, root / "sequences")
        for path in (root / "sequences").rglob("random-*"):
            if "-seed0-" not in path.name:
                path.unlink()
    return root


def _prepare(study: StudyConfig, cache: Path, **kw: object) -> PreparedStudy:
    return prepare_study(
        study,
        config_dir=CONFIG_DIR,
        cache_dir=cache,
        renderer_version=renderer_version(CONFIG_DIR),
        show_progress=False,
        workers=1,
        **kw,  # type: ignore[arg-type]
    )


def _recordings(prepared: PreparedStudy) -> set[str]:
    return {d.recording for r in prepared.robots.values() for s in r.sequences.values() for d in s}


def test_the_pool_is_prepared_behind_the_first_sequences(study: StudyConfig, cache: Path) -> None:
    prepared = _prepare(study, cache)
    for rid, robot in prepared.robots.items():
        # Ready before returning: belief, static and the first random sequence.
        assert {("belief", 0), ("static", 0), ("random", 0)} <= set(robot.sequences), rid
        assert 0 in prepared.ready_seeds(rid)
        assert (prepared.recordings_dir / robot.model).is_file()
    assert prepared.background is not None
    assert prepared.background.wait(timeout=300)
    status = prepared.status()
    assert status.done and status.error is None and status.seconds is not None
    for rid, robot in prepared.robots.items():
        assert prepared.ready_seeds(rid) == list(range(POOL))
        assert status.robots[rid].sequences == status.robots[rid].expected == 2 + POOL
        for seq in robot.sequences.values():
            assert len(seq) == study.design.demonstrations
            for demo in seq:
                rec = read_motion((prepared.recordings_dir / f"{demo.recording}.gz").read_bytes())
                assert rec["robot"] == rid and rec["model"] == robot.model
                assert rec["duration"] == pytest.approx(demo.duration_s)


def test_a_restart_reads_the_cache_without_starting_a_worker(
    study: StudyConfig, cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = _prepare(study, cache, background=False)

    def no_pool(workers: int) -> None:
        raise AssertionError("a worker was started for a cached study")

    def no_meshes(robot: object) -> None:
        raise AssertionError("meshes were loaded for a robot already checked and recorded")

    monkeypatch.setattr(prepare_module, "_pool", no_pool)
    monkeypatch.setattr(prepare_module, "load_model_urdf", no_meshes)
    again = _prepare(study, cache)
    assert again.background is None and again.status().done
    assert _recordings(again) == _recordings(first)
    for rid in again.robots:
        assert again.ready_seeds(rid) == list(range(POOL))


def test_a_random_seed_that_cannot_be_planned_is_left_out(
    ur5_study: Path, planner_cache: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """Issue 31: the UR5's seed 6 is an InfeasibleProblemError. Planned behind the open server
    (the background) and before it opens (the foreground: `background=False`), it is left out
    and reported; the pool goes on, and the robot is complete without it."""
    config, folder = load_study_config(ur5_study), ur5_study.parent
    kw: dict[str, object] = {
        "config_dir": folder,
        "cache_dir": planner_cache,
        "renderer_version": renderer_version(folder),
        "show_progress": False,
        "workers": 2,
    }
    behind = prepare_study(config, **kw)  # type: ignore[arg-type]
    assert behind.background is not None and behind.background.wait(timeout=600)
    before = prepare_study(config, background=False, **kw)  # type: ignore[arg-type]
    assert before.background is None
    plannable = [s for s in range(UR5_POOL) if s != UR5_UNPLANNABLE]
    for prepared, skipped in ((behind, behind.background.skipped), (before, before.skipped)):
        assert [(k.robot_id, k.seed) for k in skipped] == [("ur5", UR5_UNPLANNABLE)]
        assert skipped[0].reason.startswith(
            "InfeasibleProblemError: ur5: could not meet the constraints"
        )
        status = prepared.status()
        assert status.done and status.error is None
        assert status.skipped == tuple(skipped)
        assert prepared.ready_seeds("ur5") == plannable
        n = 2 + len(plannable)  # belief and static
        assert status.robots["ur5"] == RobotStatus(
            sequences=n, expected=n, random_ready=len(plannable), skipped=1
        )
    assert f"random seed {UR5_UNPLANNABLE} of ur5 cannot be planned" in caplog.text

    # Had the first seed been the one left out, the server would open with the next plannable
    # seed ready (planned before opening), and refuse to open with none.
    assert before.inputs is not None
    robot = before.robots["ur5"]
    store = SequenceStore()
    for key in (("belief", 0), ("static", 0)):
        store.add(key, robot.sequences[key])
    robots = {"ur5": dataclasses.replace(robot, sequences=store)}
    first = [Skipped("ur5", 0, "InfeasibleProblemError: as if")]
    later = [
        Job("ur5", "random", UR5_UNPLANNABLE),
        Job("ur5", "random", 1),
        Job("ur5", "random", 2),
    ]
    with ThreadPoolExecutor(1) as threads:  # the worker processes' code, in this process
        prepare_module._first_random(threads, before.inputs, robots, later, first, UR5_POOL)
        assert robots["ur5"].ready_seeds() == [1]
        assert later == [Job("ur5", "random", 2)]  # left to the background
        assert [k.seed for k in first] == [0, UR5_UNPLANNABLE]
        store = SequenceStore()
        robots = {"ur5": dataclasses.replace(robot, sequences=store)}
        with pytest.raises(ConfigError, match=r"none of the 7 seeds of ur5's random pool"):
            prepare_module._first_random(
                threads,
                before.inputs,
                robots,
                [Job("ur5", "random", UR5_UNPLANNABLE)],
                [Skipped("ur5", 0, "InfeasibleProblemError: as if")],
                UR5_POOL,
            )


def test_a_belief_sequence_that_cannot_be_planned_still_stops_the_study(
    tmp_path_factory: pytest.TempPathFactory, tmp_path: Path
) -> None:
    """Only a random seed is left out: without belief's sequence the study cannot run. One
    candidate pair cannot make T = 2 demonstrations (random plans without candidates)."""
    data = small_study_data()
    data["design"]["planner_params"] = str(
        planner_file(tmp_path_factory, "one_candidate", n_candidates=1)
    )
    path = tmp_path / "study.toml"
    path.write_text(dump_toml(data))
    with pytest.raises(PlanningError, match="at least as many candidate pairs"):
        _prepare(load_study_config(path), tmp_path / "cache")


def test_recordings_are_small(study: StudyConfig, cache: Path) -> None:
    prepared = _prepare(study, cache, background=False)
    for name in _recordings(prepared):
        data = (prepared.recordings_dir / f"{name}.gz").read_bytes()
        assert len(data) < 8_000
        gzip.decompress(data)


def test_healthz_reports_what_is_prepared(live_server: str, runtime: StudyRuntime) -> None:
    planner = httpx.get(f"{live_server}/healthz", timeout=30).json()["planner"]
    assert planner["ok"] and planner["error"] is None
    assert set(planner["preparation"]) == set(runtime.prepared.robots)
    for robot in planner["preparation"].values():
        assert robot["ready"] == robot["expected"] == 2 + POOL
        assert robot["random_ready"] == POOL
    assert planner["pool_ready"] is True


def test_a_job_claimed_by_a_live_process_is_left_to_it(tmp_path: Path) -> None:
    inputs = Inputs(
        config_dir=CONFIG_DIR,
        cache_dir=tmp_path,
        recordings_dir=tmp_path / "recordings",
        renderer_version="v",
        T=2,
        designed={},
        fields={},
        params=ResolvedPlannerParams(robots={}),
    )
    job = Job("robot_a", "random", 5)
    mine = _claim(inputs, job)
    assert mine is not None and mine.read_text() == str(os.getpid())
    assert _claim(inputs, job) is None  # held by a live process (this one)
    # A claim whose process has gone is taken over.
    done = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        check=True,
        capture_output=True,
        text=True,
    )
    mine.write_text(done.stdout.strip())
    again = _claim(inputs, job)
    assert again == mine and again.read_text() == str(os.getpid())


def test_an_adaptive_study_prepares_belief_with_its_candidates(
    tmp_path: Path, planner_cache: Path
) -> None:
    data = small_study_data()
    data["design"].update(conditions=["adaptive"])
    path = tmp_path / "study.toml"
    path.write_text(dump_toml(data))
    prepared = prepare_study(
        load_study_config(path),
        config_dir=CONFIG_DIR,
        cache_dir=planner_cache,
        renderer_version=renderer_version(CONFIG_DIR),
        show_progress=False,
        workers=1,
    )
    status = prepared.status()
    assert status.done
    for rid, r in prepared.robots.items():
        assert sorted(r.sequences) == [("belief", 0), ("static", 0)]
        assert r.sequence("adaptive", 0) == r.sequences[("belief", 0)]
        candidates = [d.candidate for d in r.sequence("belief", 0)]
        assert all(c is not None for c in candidates) and len(set(candidates)) == len(candidates)
        assert {d.candidate for d in r.sequences[("static", 0)]} == {None}
        assert status.robots[rid].sequences == status.robots[rid].expected == 2
    assert prepared.inputs is not None and prepared.inputs.adaptive


def test_the_study_file_says_how_static_is_planned(tmp_path: Path, planner_cache: Path) -> None:
    targets = {}
    for pairs in ("own", "shared"):
        data = small_study_data()
        data["design"].update(conditions=["static"])
        data["planning"] = {"static_pairs": pairs}
        path = tmp_path / f"{pairs}.toml"
        path.write_text(dump_toml(data))
        prepared = _prepare(load_study_config(path), planner_cache)
        assert prepared.inputs is not None and prepared.inputs.baselines.static_pairs == pairs
        for rid, r in prepared.robots.items():
            assert sorted(r.sequences) == [("static", 0)]
            targets[pairs, rid] = [d.target for d in r.sequences[("static", 0)]]
            params = prepared.inputs.params.params(rid)
            robot = load_robot(rid, CONFIG_DIR)
            cache = SequenceCache(planner_cache)
            planned = cache.get(robot, "static", 2, 0, params, Baselines(static_pairs=pairs))
            assert targets[pairs, rid] == [tuple(map(float, d.target)) for d in planned.demos]
            if pairs == "shared":
                belief = cache.get(robot, "belief", 2, 0, params)
                assert [tuple(map(float, d.target)) for d in belief.demos] == targets[pairs, rid]
    # robot_b's second-best pair under the prior is not the one belief shows second
    assert targets["own", "robot_b"] != targets["shared", "robot_b"]


def test_a_camera_hiding_a_query_point_is_refused_before_any_worker_starts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    config = tmp_path / "config"
    for folder in ("robots", "params"):
        shutil.copytree(CONFIG_DIR / folder, config / folder)
    viewer = config / "params" / "viewer.toml"
    named = "hidden_query_points = [[0.035, 0.090], [-0.035, 0.145]]\n"
    assert named in viewer.read_text()
    viewer.write_text(viewer.read_text().replace(named, ""))
    path = config / "study.toml"
    path.write_text(dump_toml(small_study_data()))

    def no_pool(workers: int) -> None:
        raise AssertionError("a worker was started for a refused study")

    monkeypatch.setattr(prepare_module, "_pool", no_pool)
    with pytest.raises(ConfigError) as err:
        prepare_study(
            load_study_config(path),
            config_dir=config,
            cache_dir=tmp_path / "cache",
            renderer_version=renderer_version(config),
            show_progress=False,
        )
    assert str(err.value).splitlines() == [
        f"{viewer}: field 'robot_a': robot robot_a: query point (0.035, 0.090) is hidden by the "
        "robot at rest from the camera",
        f"{viewer}: field 'robot_a': robot robot_a: query point (-0.035, 0.145) is hidden by the "
        "robot at rest from the camera; move the camera ([robot_a.camera]) or the table "
        "([robot_a.surface]), or the query points in the robot file",
    ]
