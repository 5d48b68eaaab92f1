"""`python -m analysis.choose_tables` as a user runs it, on the test study."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image

from analysis.simulate import study_layouts
from app.core.robots.model import load_robot
from app.core.robots.truth import reachability
from app.study.study_file import load_study_config
from tests.analysis.cli import run_module
from tests.conftest import TEST_CACHE, dump_toml, small_study_data


def test_it_writes_a_study_whose_tables_favour_belief(tmp_path: Path) -> None:
    study = tmp_path / "study.toml"
    study.write_text(dump_toml(small_study_data()))
    out, report, figure = tmp_path / "chosen.toml", tmp_path / "r.json", tmp_path / "t.png"
    args = ["--study", str(study), "--out", str(out), "--users", "4", "--burn-in", "30"]
    run = run_module(
        "analysis.choose_tables",
        *args,
        "--cache-dir",
        str(TEST_CACHE),
        "--json",
        str(report),
        "--figure",
        str(figure),
        "--quiet",
    )
    assert run.returncode == 0, run.stderr
    assert f"wrote {out}" in run.stdout
    before, after = load_study_config(study), load_study_config(out)
    assert after.model_dump(exclude={"source_path", "robots"}) == before.model_dump(
        exclude={"source_path", "robots"}
    )
    robots = [load_robot(r.id) for r in after.robots]
    tables = study_layouts(robots, out)  # the server's own check: on the grid, half reachable
    data = json.loads(report.read_text())
    for robot in robots:
        got = data["robots"][robot.id]
        chosen = got["chosen"]
        assert [o["reachable"] for o in chosen["objects"]].count(True) == 2
        assert reachability(robot).reachable.ravel()[tables[robot.id]].sum() == 2
        assert set(chosen["reward"]) == {"belief", "static", "random"}
        assert set(chosen["gaps"]) == {"static", "random"}
        # Chosen for the gap: on the people it was chosen on, no smaller than the old table's.
        own = got["chosen_on_its_own_people"]
        assert min(own["gaps"].values()) >= min(got["current"]["gaps"].values()) - 1e-9
        xy = np.array([[o["x"], o["y"]] for o in chosen["objects"]])
        apart = np.linalg.norm(xy[:, None] - xy[None], axis=-1)[np.triu_indices(4, 1)]
        assert apart.min() >= 3 * robot.grid.cell_size - 1e-9
    with Image.open(figure) as im:
        assert im.size[0] > 800


def test_bad_arguments_name_the_option(tmp_path: Path) -> None:
    study = tmp_path / "study.toml"
    study.write_text(dump_toml(small_study_data()))
    same = run_module("analysis.choose_tables", "--study", str(study), "--out", str(study))
    assert same.returncode == 2 and "--out" in same.stderr and "Traceback" not in same.stderr
    few = run_module(
        "analysis.choose_tables",
        "--study",
        str(study),
        "--out",
        str(tmp_path / "x.toml"),
        "--users",
        "1",
    )
    assert few.returncode == 2 and "--users" in few.stderr
    assert not (tmp_path / "x.toml").exists()
