"""The robot scaffold on the UR5 of example-robot-data, into a folder outside the repository."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.core.errors import ConfigError, UnknownRobotError
from app.core.recordings.style import load_viewer_config
from app.core.robots.model import load_robot
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR, robot_config_path
from app.core.robots.scaffold import ScaffoldRequest, ScaffoldResult, scaffold_robot
from app.core.robots.truth import reach_points
from app.core.robots.urdf import resolve_uri
from app.core.toml_files import read_toml
from app.settings import Settings
from app.study.study_file import load_study_config

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


def _request(out: Path, **changes: object) -> ScaffoldRequest:
    fields: dict[str, object] = {
        "urdf": UR5,
        "hand": "ee_link",
        "robot_id": "ur5",
        "out_dir": out,
        "table_height": 0.0,
        "cell_size": 0.1,  # 24 x 24 cells: the ground truth in a second
    }
    fields.update(changes)
    return ScaffoldRequest(**fields)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def ur5(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ScaffoldResult]:
    out = tmp_path_factory.mktemp("ur5_study")
    return out, scaffold_robot(_request(out))


def test_the_robot_loads_from_the_new_folder(ur5: tuple[Path, ScaffoldResult]) -> None:
    out, result = ur5
    robot = load_robot("ur5", out)
    assert robot.config.source_path == out / "robots" / "ur5.toml" == result.robot_file
    assert robot.config.moving_joints[:3] == [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
    ]
    # the wrist roll turns the hand about its own axis only: held
    assert robot.config.fixed_joints == {"wrist_3_joint": 0.0}
    assert robot.config.plane.constrain_to_plane
    assert not out.is_relative_to(DEFAULT_CONFIG_DIR.parent)


def test_the_rest_pose_puts_the_hand_on_the_plane(ur5: tuple[Path, ScaffoldResult]) -> None:
    robot = load_robot("ur5", ur5[0])
    height = robot.hand_plane(robot.neutral[None])[0, 2]
    assert abs(height) < robot.config.plane.plane_tolerance / 10
    assert robot.chain.within_limits(robot.neutral[None])[0]


def test_the_grid_frames_the_reachable_area(ur5: tuple[Path, ScaffoldResult]) -> None:
    robot = load_robot("ur5", ur5[0])
    ok, _, _ = reach_points(robot, robot.grid.centres().reshape(-1, 2))
    reachable = ok.reshape(robot.grid.shape)
    assert 0.3 < reachable.mean() < 0.8
    # a margin: the outer ring of cells is out of reach
    assert not (reachable[0].any() or reachable[-1].any())
    assert not (reachable[:, 0].any() or reachable[:, -1].any())


def test_the_study_has_one_robot_and_a_half_reachable_table(
    ur5: tuple[Path, ScaffoldResult],
) -> None:
    out, result = ur5
    study = load_study_config(out / "study.toml")
    assert [r.id for r in study.robots] == ["ur5"]
    table = study.robots[0].collaboration
    assert table is not None
    objects = table.objects
    ok, _, _ = reach_points(load_robot("ur5", out), np.array([(o.x, o.y) for o in objects]))
    assert len(objects) == 4 and int(ok.sum()) == 2
    for key, text in study.texts.model_dump().items():
        assert "three" not in (text or ""), key
    assert result.template == "pr2"


def test_the_query_points_are_of_both_kinds(ur5: tuple[Path, ScaffoldResult]) -> None:
    robot = load_robot("ur5", ur5[0])
    qp = robot.config.query_points
    ok, _, _ = reach_points(robot, np.array([(x, y) for y in qp.y for x in qp.x]))
    assert 0.25 < ok.mean() < 0.75


def test_the_tables_are_copied_from_the_template(ur5: tuple[Path, ScaffoldResult]) -> None:
    out, _ = ur5
    for name in ("remp.toml", "simulated_human.toml", "viewer.toml"):
        source = read_toml(DEFAULT_CONFIG_DIR / "params" / name)
        assert read_toml(out / "params" / name) == {"ur5": source["pr2"]}
    assert set(load_viewer_config(out)) == {"ur5"}


def test_the_server_settings_read_robots_beside_the_study(
    ur5: tuple[Path, ScaffoldResult], monkeypatch: pytest.MonkeyPatch
) -> None:
    out, _ = ur5
    monkeypatch.delenv("CALIBRATE_CONFIG_DIR", raising=False)
    assert Settings(study_config=out / "study.toml").config_dir == out
    assert Settings(study_config=out / "study.toml", config_dir=DEFAULT_CONFIG_DIR).config_dir == (
        DEFAULT_CONFIG_DIR
    )
    # a study file beside no robots/ folder keeps the repository's robots
    assert Settings(study_config=out / "robots" / "x.toml").config_dir == DEFAULT_CONFIG_DIR


def test_unknown_robot_names_the_folder_searched(ur5: tuple[Path, ScaffoldResult]) -> None:
    out, _ = ur5
    with pytest.raises(UnknownRobotError) as err:
        robot_config_path("ur6", out)
    assert str(out / "robots") in str(err.value)
    assert "known robots: ur5" in str(err.value)


def test_a_second_scaffold_into_the_folder_is_refused(ur5: tuple[Path, ScaffoldResult]) -> None:
    with pytest.raises(ConfigError, match=r"^--id: .*ur5\.toml exists already"):
        scaffold_robot(_request(ur5[0]))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"hand": "gripper"}, r"^--hand: the URDF has no link 'gripper'; its links: .*ee_link"),
        ({"table_height": 3.0}, r"^--table-height: the hover plane z = 3.1 m .* reach"),
        ({"table_height": None}, r"^--table-height: not given"),
        ({"robot_id": "UR5"}, r"^--id: 'UR5' must be lower case"),
        ({"urdf": "/no/such/robot.urdf"}, r"^--urdf: no file /no/such/robot.urdf"),
        ({"urdf": "package://no-such-package/x.urdf"}, r"no installed Python package"),
        ({"plane": (0, 0, 0.1) + (1, 0, 0) * 2}, r"^--plane and --table-height|^--plane: give"),
        (
            {"table_height": None, "plane": (0, 0, 0, 1, 0, 0, 1, 1, 0)},
            r"^--plane: plane: field '\(top level\)': .*unit vectors",
        ),
    ],
)
def test_bad_input_is_refused_naming_the_option(
    tmp_path: Path, changes: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        scaffold_robot(_request(tmp_path, **changes))
    assert not (tmp_path / "robots").exists() and not (tmp_path / "study.toml").exists()


def test_package_uris_resolve_in_installed_packages() -> None:
    path = resolve_uri(UR5, Path("."))
    assert path.is_file() and "cmeel.prefix" in str(path)
    with pytest.raises(ConfigError, match="write package://NAME/path"):
        resolve_uri("package://example-robot-data", Path("."))


def test_a_planar_arm_keeps_its_own_plane(tmp_path: Path) -> None:
    urdf = str(DEFAULT_CONFIG_DIR / "robots" / "robot_a.urdf")
    plane = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    request = _request(tmp_path, urdf=urdf, hand="hand", robot_id="arm", table_height=None)
    result = scaffold_robot(replace(request, plane=plane, cell_size=None))
    robot = load_robot("arm", tmp_path)
    assert robot.config.moving_joints == ["shoulder", "elbow"]
    assert not robot.config.plane.constrain_to_plane  # it cannot leave the plane anyway
    assert robot.grid.cell_size == 0.01 and result.template == "robot_a"
    assert abs(robot.hand_plane(robot.neutral[None])[0, 2]) < 1e-9
