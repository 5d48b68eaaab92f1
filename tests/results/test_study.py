"""The study's robots as the results name them (app.results.study)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from app.results.study import design_from_snapshot, robot_names
from app.robots.config import DEFAULT_CONFIG_DIR
from tests.results.synthetic import default_config


def test_the_robots_names_come_from_their_files_alone(tmp_path: Path) -> None:
    (tmp_path / "robots").mkdir()
    for rid in ("robot_a", "robot_b"):  # the files without their URDFs: nothing is loaded
        text = (DEFAULT_CONFIG_DIR / "robots" / f"{rid}.toml").read_text()
        (tmp_path / "robots" / f"{rid}.toml").write_text(text.replace('name = "', 'name = "New '))
    design = dataclasses.replace(
        design_from_snapshot(default_config()), robots=("robot_b", "robot_a")
    )
    assert robot_names(design, tmp_path) == {"robot_b": "New Robot B", "robot_a": "New Robot A"}
