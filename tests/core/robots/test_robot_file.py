"""Robot files: validation errors name the field."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from app.core.errors import ConfigError, UnknownRobotError
from app.core.robots.model import build_robot, load_robot
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR, docs_section, load_robot_config


def _copy_robot(tmp_path: Path, robot_id: str, edit: tuple[str, str] | None = None) -> Path:
    robots = tmp_path / "robots"
    robots.mkdir(exist_ok=True)
    src = DEFAULT_CONFIG_DIR / "robots"
    for f in src.glob(f"{robot_id}.*"):
        shutil.copy(f, robots / f.name)
    path = robots / f"{robot_id}.toml"
    if edit:
        text = path.read_text()
        assert edit[0] in text, edit[0]
        path.write_text(text.replace(edit[0], edit[1]))
    return path


def test_default_robots_load() -> None:
    for rid in ["robot_a", "robot_b", "pr2"]:
        assert load_robot(rid).id == rid


def test_unknown_robot_lists_the_known_ones() -> None:
    with pytest.raises(UnknownRobotError, match="known robots: pr2, robot_a, robot_b"):
        load_robot("robot_z")


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("cell_size = 0.01", "cell_size = -0.01"), "grid.cell_size"),
        (("shape = [31, 42]", "shape = [31]"), "grid.shape"),
        (("neutral = [1.20, 1.40]", "neutral = [1.20]"), "(top level)"),
        (('ee_link = "hand"\n', ""), "ee_link"),
        (("u_axis = [1.0, 0.0, 0.0]", "u_axis = [2.0, 0.0, 0.0]"), "plane"),
        (('name = "Robot A"', 'name = "Robot A"\ncolour = "red"'), "colour"),
    ],
)
def test_bad_fields_are_named(tmp_path: Path, edit: tuple[str, str], field: str) -> None:
    path = _copy_robot(tmp_path, "robot_a", edit)
    with pytest.raises(ConfigError, match=re.escape(f"field '{field}")):
        load_robot_config(path)


def test_bad_toml_says_so(tmp_path: Path) -> None:
    path = _copy_robot(tmp_path, "robot_a", ("[grid]", "[grid"))
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_robot_config(path)


def test_joint_names_are_checked_against_the_urdf(tmp_path: Path) -> None:
    path = _copy_robot(tmp_path, "robot_a", ('["shoulder", "elbow"]', '["shoulder", "wrist"]'))
    with pytest.raises(ConfigError, match="field 'moving_joints'"):
        build_robot(load_robot_config(path))


def test_neutral_outside_limits_is_refused(tmp_path: Path) -> None:
    path = _copy_robot(tmp_path, "robot_a", ("neutral = [1.20, 1.40]", "neutral = [1.20, 3.00]"))
    with pytest.raises(ConfigError, match=r"field 'neutral'.*outside the joint limits"):
        build_robot(load_robot_config(path))


def test_missing_urdf_is_refused(tmp_path: Path) -> None:
    path = _copy_robot(tmp_path, "robot_a", ('urdf = "robot_a.urdf"', 'urdf = "nowhere.urdf"'))
    with pytest.raises(ConfigError, match="URDF file not found"):
        build_robot(load_robot_config(path))


def test_the_guide_documents_every_field() -> None:
    guide = (Path(__file__).resolve().parents[3] / "docs" / "own-robot.md").read_text()
    assert docs_section() in guide, "paste `python -m app.core.robots.robot_file` into the guide"
    rows = re.findall(r"^\| `([\w.]+)` \| [^|]+ \| (.*) \|$", docs_section(), flags=re.M)
    assert len(rows) > 25
    assert all(meaning and meaning != "None" for _, meaning in rows), rows
