"""`analysis.plot_demos` and `analysis.bench_planner` as a user runs them."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from PIL import Image

from tests.analysis.cli import run_module


def _run(module: str, *args: str, cache: Path) -> subprocess.CompletedProcess[str]:
    return run_module(module, *args, env={"CALIBRATE_CACHE_DIR": str(cache)})


def test_plot_demos_draws_a_sequence(tmp_path: Path) -> None:
    out = tmp_path / "demos.png"
    proc = _run(
        "analysis.plot_demos",
        *["--robot", "robot_b", "--condition", "random", "--T", "3", "--out"],
        str(out),
        cache=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[1] > 3 * img.shape[0] / 2  # three panels side by side
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20
    # the sequence went through the cache
    assert list((tmp_path / "sequences" / "robot_b").glob("random-T3-*.json.gz"))


def test_plot_demos_rejects_bad_arguments(tmp_path: Path) -> None:
    proc = _run(
        "analysis.plot_demos",
        *["--robot", "robot_b", "--condition", "wild", "--out"],
        str(tmp_path / "x.png"),
        cache=tmp_path,
    )
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
    proc = _run(
        "analysis.plot_demos",
        *["--robot", "nobody", "--condition", "belief", "--out"],
        str(tmp_path / "x.png"),
        cache=tmp_path,
    )
    assert proc.returncode == 2 and "unknown robot 'nobody'" in proc.stderr


def test_bench_planner_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = _run(
        "analysis.bench_planner",
        *["--quick", "--robots", "robot_b", "--json"],
        str(out),
        cache=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())
    assert [r["condition"] for r in rows] == ["belief", "static", "random"]
    for r in rows:
        assert {
            "robot",
            "condition",
            "solve_ms_median",
            "solve_ms_max",
            "endpoint_error_max_m",
            "limit_violations",
            "iou_by_T",
        } <= set(r)
        assert len(r["iou_by_T"]) == 6
        assert r["limit_violations"] == 0
        assert r["endpoint_error_max_m"] <= 1e-3
    assert "belief / static" in proc.stdout
