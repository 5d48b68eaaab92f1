"""`python -m analysis.simulate` as a user runs it (a tiny run on the cheapest robot)."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
from PIL import Image

from analysis import simulate
from app.core.planning.provenance import resolve_planner_params
from app.core.robots.model import load_robot
from tests.analysis.cli import run_module

TINY = ["--robots", "robot_b", "--max-T", "2", "--users", "3", "--games", "90", "--candidates", "2"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return run_module("analysis.simulate", *args)


def test_tiny_run_writes_every_output_and_is_reproducible(tmp_path: Path) -> None:
    cache = str(tmp_path / "cache")
    first = _run(*TINY, "--cache-dir", cache, "--out", str(tmp_path / "a"))
    assert first.returncode == 0, first.stderr
    assert "T = 2:" in first.stdout
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert {(s["condition"], s["T"]) for s in summary} == {
        (c, t) for c in ("belief", "static", "random") for t in (1, 2)
    }
    for s in summary:
        assert set(s) == {
            "robot",
            "condition",
            "T",
            "iou_mean",
            "iou_se",
            "reward_mean",
            "reward_se",
        }
        assert s["robot"] == "robot_b"
        assert 0.0 <= s["iou_mean"] <= 1.0
        assert -2.0 * 4 <= s["reward_mean"] <= 2.0  # 4 objects: at worst 4 idle steps
    with (tmp_path / "a" / "simulation.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * 2 * 3
    assert (
        sum(int(r["n_games"]) for r in rows if r["T"] == "1" and r["condition"] == "belief") == 90
    )
    run = json.loads((tmp_path / "a" / "run.json").read_text())
    assert run["human"]["robot_b"]["combine"] == "nearest"
    mixing = run["robots"]["robot_b"]["mixing"]
    assert set(mixing) == {"belief", "static", "random"} and set(mixing["belief"]) == {"1", "2"}
    check = mixing["belief"]["2"]
    assert set(check["iou_mean"]) == {"field", "zeros", "ones", "random"}
    assert 0.0 <= check["iou_spread_mean"] <= check["iou_spread_max"] <= 1.0
    assert 1 <= check["distinct_maps"] <= 3 and 0.0 <= check["flip_share"] <= 0.5
    for name in ("iou.png", "reward.png", "mixing.png"):
        img = np.asarray(Image.open(tmp_path / "a" / name).convert("RGB"))
        assert img.shape[0] > 200 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    # a second run reads the planned sequences from the cache and gives the same numbers
    second = _run(*TINY, "--cache-dir", cache, "--out", str(tmp_path / "b"))
    assert second.returncode == 0, second.stderr
    assert json.loads((tmp_path / "b" / "summary.json").read_text()) == summary


def test_two_processes_give_the_numbers_of_one(tmp_path: Path) -> None:
    # without the adaptive condition there are no adaptive tasks to share out
    cache = str(tmp_path / "cache")
    two = _run(*TINY, "--jobs", "2", "--cache-dir", cache, "--out", str(tmp_path / "a"))
    assert two.returncode == 0, two.stderr
    one = _run(*TINY, "--cache-dir", cache, "--out", str(tmp_path / "b"))
    assert one.returncode == 0, one.stderr
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert {s["condition"] for s in summary} == {"belief", "static", "random"}
    assert json.loads((tmp_path / "b" / "summary.json").read_text()) == summary


def test_the_sum_rule_from_a_parameter_file_or_the_switch(tmp_path: Path) -> None:
    cache = str(tmp_path / "cache")
    params = tmp_path / "human.toml"
    params.write_text("[robot_b]\nsigma_d = 0.03\ntau_d = 0.02\ncombine = 'sum'\n")
    d = {k: str(tmp_path / k) for k in "fsn"}
    by_file = _run(*TINY, "--cache-dir", cache, "--human-params", str(params), "--out", d["f"])
    by_switch = _run(*TINY, "--cache-dir", cache, "--combine", "sum", "--out", d["s"])
    nearest = _run(*TINY, "--cache-dir", cache, "--out", d["n"])
    for proc in (by_file, by_switch, nearest):
        assert proc.returncode == 0, proc.stderr
    out = {k: json.loads(Path(v, "summary.json").read_text()) for k, v in d.items()}
    run = json.loads(Path(d["f"], "run.json").read_text())
    assert run["human"]["robot_b"]["combine"] == "sum"
    # the file holds Table II's 2-link values, so it is the switch's run exactly
    assert out["f"] == out["s"] and out["s"] != out["n"]


def test_bad_options_are_clear_errors(tmp_path: Path) -> None:
    proc = _run("--robots", "robot_b", "--users", "0", "--out", str(tmp_path))
    assert proc.returncode == 2 and "--users must be at least 1" in proc.stderr
    proc = _run("--robots", "r2d2", "--out", str(tmp_path))
    assert proc.returncode == 2 and "unknown robot 'r2d2'" in proc.stderr
    assert "Traceback" not in proc.stderr
    proc = _run("--robots", "robot_b", "--conditions", "wild", "--out", str(tmp_path))
    assert proc.returncode == 2 and "invalid choice: 'wild'" in proc.stderr


ADAPTIVE = ["--robots", "robot_b", "--max-T", "3", "--users", "3", "--games", "60"]
ADAPTIVE += ["--candidates", "4"]


def test_the_adaptive_condition_beside_belief(tmp_path: Path) -> None:
    cache = str(tmp_path / "cache")
    conditions = ["--conditions", "belief", "adaptive"]
    one = _run(*ADAPTIVE, *conditions, "--cache-dir", cache, "--out", str(tmp_path / "a"))
    assert one.returncode == 0, one.stderr
    assert "robot_b  adaptive IoU" in one.stdout
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert {(s["condition"], s["T"]) for s in summary} == {
        (c, t) for c in ("belief", "adaptive") for t in (1, 2, 3)
    }
    with (tmp_path / "a" / "simulation.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert sum(r["condition"] == "adaptive" for r in rows) == 3 * 3
    run = json.loads((tmp_path / "a" / "run.json").read_text())
    assert run["settings"]["conditions"] == ["belief", "adaptive"]
    record = run["robots"]["robot_b"]["adaptive"]
    assert len(record["belief_pairs"]) == 3 and set(record["by_T"]) == {"2", "3"}
    for t, step in record["by_T"].items():
        assert sum(step["pair_counts"].values()) == 3
        assert step["belief_pair"] == record["belief_pairs"][int(t) - 1]
        assert 0.0 <= step["same_pair_as_belief"] <= 1.0 and 0.0 <= step["marks_iou_mean"] <= 1
        # never a pair the person has seen: not belief's first, which everyone saw first
        assert str(record["belief_pairs"][0]) not in step["pair_counts"]
    assert set(run["robots"]["robot_b"]["mixing"]) == {"belief", "adaptive"}
    for name in ("adaptive.png", "adaptive_maps.png"):
        img = np.asarray(Image.open(tmp_path / "a" / name).convert("RGB"))
        assert img.shape[0] > 200 and len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    # the people's sequences do not depend on how many processes plan them
    two = _run(
        *ADAPTIVE, *conditions, "--jobs", "2", "--cache-dir", cache, "--out", str(tmp_path / "b")
    )
    assert two.returncode == 0, two.stderr
    assert json.loads((tmp_path / "b" / "summary.json").read_text()) == summary
    alone = _run(
        *ADAPTIVE, "--conditions", "adaptive", "--cache-dir", cache, "--out", str(tmp_path / "c")
    )
    assert alone.returncode == 0, alone.stderr
    only = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert only == [s for s in summary if s["condition"] == "adaptive"]


def test_an_adaptive_person_sees_belief_first_then_new_pairs() -> None:
    settings = simulate.Settings(
        robots=("robot_b",),
        max_t=3,
        users=1,
        games=1,
        burn_in=30,
        seed=0,
        quick=False,
        candidates=4,
        conditions=("adaptive",),
    )
    params = simulate.run_params(resolve_planner_params([load_robot("robot_b")]), 4)
    (task,) = simulate.plan_tasks(settings, params)
    belief = simulate.plan_task(task)
    (person,) = simulate.adapt_tasks(settings, params, [belief])
    result = simulate.adapt_task(person)
    np.testing.assert_array_equal(result.paths[0], belief.paths[0])
    assert result.candidates[0] == belief.candidates[0]
    assert len(set(result.candidates)) == 3 and len(result.paths) == 3
    assert len(result.marks_iou) == len(result.predicted_mismatch) == len(result.marks) == 2


def test_the_baselines_are_planned_as_asked_and_recorded(tmp_path: Path) -> None:
    cache = str(tmp_path / "cache")
    d = {k: str(tmp_path / k) for k in "du"}
    default = _run(*TINY, "--conditions", "random", "--cache-dir", cache, "--out", d["d"])
    asked = ["--conditions", "static", "random", "--static-pairs", "shared", "--random", "uniform"]
    uniform = _run(*TINY, *asked, "--cache-dir", cache, "--out", d["u"])
    for proc in (default, uniform):
        assert proc.returncode == 0, proc.stderr
    runs = {k: json.loads((tmp_path / k / "run.json").read_text())["settings"] for k in "du"}
    assert (runs["d"]["static_pairs"], runs["d"]["random"]) == ("own", "traversal")
    assert (runs["u"]["static_pairs"], runs["u"]["random"]) == ("shared", "uniform")

    def random_iou(k: str) -> list[float]:
        summary = json.loads((tmp_path / k / "summary.json").read_text())
        return [s["iou_mean"] for s in summary if s["condition"] == "random"]

    assert random_iou("d") != random_iou("u")
    bad = _run(*TINY, "--random", "zigzag", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "--random" in bad.stderr and "zigzag" in bad.stderr
