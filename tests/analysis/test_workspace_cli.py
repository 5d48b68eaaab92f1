"""`python -m analysis.workspace` as a user runs it."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from PIL import Image

from tests.analysis.cli import run_module


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return run_module("analysis.workspace", *args)


def test_writes_a_real_png(tmp_path: Path) -> None:
    out = tmp_path / "a.png"
    proc = _run("--robot", "robot_a", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 300 and img.shape[1] > 300
    # the reachable-cell green is drawn, and so is more than one colour
    green = (np.abs(img.astype(int) - [0x9F, 0xD4, 0xA3]).sum(axis=2) < 12).mean()
    assert green > 0.05
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20


def test_json_has_the_documented_keys() -> None:
    proc = _run("--robot", "pr2", "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert set(data) == {
        "robot",
        "cell_size",
        "origin",
        "shape",
        "reachable",
        "n_reachable",
        "query_points",
    }
    rows, cols = data["shape"]
    assert len(data["reachable"]) == rows and all(len(r) == cols for r in data["reachable"])
    assert sum(map(sum, data["reachable"])) == data["n_reachable"] > 0
    assert len(data["query_points"]) == 25
    assert set(data["query_points"][0]) == {"id", "x", "y", "reachable"}


def test_unknown_robot_is_a_clear_error() -> None:
    proc = _run("--robot", "r2d2", "--json")
    assert proc.returncode == 2
    assert "unknown robot 'r2d2'" in proc.stderr
    assert "Traceback" not in proc.stderr
