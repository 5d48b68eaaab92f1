"""`python -m analysis.new_robot` as a user runs it, then a study on the folder it wrote."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from analysis.bots import run_bots
from app.core.robots.scaffold import dump_toml
from app.main import create_app
from app.server.runtime import build_runtime
from app.settings import Settings
from tests.analysis.cli import run_module
from tests.live_server import serving

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


def _scaffold(out: Path, *extra: str) -> tuple[int, str, str]:
    proc = run_module(
        "analysis.new_robot",
        *("--urdf", UR5, "--hand", "ee_link", "--id", "ur5", "--out", str(out)),
        *extra,
    )
    return proc.returncode, proc.stdout, proc.stderr


def _shrink(folder: Path) -> Path:
    """The written study with T = 2, a pool of 2 and short plays, as the test study is."""
    data = tomllib.loads((folder / "study.toml").read_text())
    data["design"].update(demonstrations=2, random_pool_size=2)
    data["calibration"] = {"min_watch_fraction": 0.03, "clock_slack_seconds": 0.0}
    data["exclusion"]["min_completion_minutes"] = 0
    path = folder / "small.toml"
    path.write_text(dump_toml(data))
    remp = folder / "params" / "remp.toml"
    remp.write_text(remp.read_text().replace("duration = 5.0", "duration = 2.0"))
    return path


@pytest.fixture(scope="module")
def ur5(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The folder the command wrote for the UR5 (10 cm cells: a quick truth), and its output
    (with the science check, on a cache of its own)."""
    out = tmp_path_factory.mktemp("new_robot") / "ur5_study"
    cache = str(out.parent / "cache")
    code, stdout, stderr = _scaffold(
        out, "--table-height", "0.0", "--cell-size", "0.1", "--cache-dir", cache
    )
    assert code == 0, stderr
    return out, stdout


def test_it_prints_its_choices_and_draws_the_workspace(ur5: tuple[Path, str]) -> None:
    out, stdout = ur5
    assert "copied from 'pr2'" in stdout and "neutral:" in stdout and "check:" in stdout
    img = np.asarray(Image.open(out / "ur5_workspace.png").convert("RGB"))
    green = (np.abs(img.astype(int) - [0x9F, 0xD4, 0xA3]).sum(axis=2) < 12).mean()
    assert green > 0.05


def test_it_says_whether_the_copied_parameters_carry_the_science(
    ur5: tuple[Path, str],
) -> None:
    """The PR2's parameters on the UR5: every simulated person draws the same map."""
    _, stdout = ur5
    check = stdout.split("science check (", 1)[1].split("next:", 1)[0]
    assert "ur5's simulated people at T = 4" in check
    rows = {line.split()[0] for line in check.splitlines()[2:5]}
    assert rows == {"belief", "static", "random"}
    assert "WARNING:" in check
    assert "- robot ur5: the simulated human is (nearly) deterministic" in check
    assert "python -m analysis.fit_belief" in check
    assert "Does the science carry over to your robot" in check


def test_the_science_check_can_be_skipped(tmp_path: Path) -> None:
    code, stdout, stderr = _scaffold(
        tmp_path / "x", "--table-height", "0.0", "--cell-size", "0.1", "--no-science-check"
    )
    assert code == 0, stderr
    assert "science check" not in stdout and "next:" in stdout


def test_the_analyses_find_the_robot_in_its_folder(ur5: tuple[Path, str]) -> None:
    out, _ = ur5
    for args, env in [
        (("--config-dir", str(out)), {}),
        ((), {"CALIBRATE_STUDY_CONFIG": str(out / "study.toml")}),
    ]:
        proc = run_module("analysis.workspace", "--robot", "ur5", "--json", *args, env=env)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["shape"] == [24, 24]


def test_bots_complete_the_study_it_wrote(ur5: tuple[Path, str], tmp_path: Path) -> None:
    out, _ = ur5
    settings = Settings(
        database_url=f"sqlite:///{tmp_path / 'study.db'}",
        study_config=_shrink(out),
        cache_dir=tmp_path / "cache",
        show_progress=False,
        prepare_workers=1,
        entry_limit_per_address=0,
    )
    assert settings.config_dir == out
    runtime = build_runtime(settings)
    try:
        with serving(create_app(runtime=runtime)) as url:
            results = run_bots(url, 2, concurrency=2, watch_fraction=0.03)
    finally:
        runtime.engine.dispose()
    assert [r.error for r in results] == [None, None]
    assert all(r.completed for r in results)
    assert all("robot1.collaboration" in r.pages for r in results)


def test_the_server_names_the_folder_of_an_unknown_robot(tmp_path: Path) -> None:
    folder = tmp_path / "elsewhere"
    (folder / "robots").mkdir(parents=True)
    study = tomllib.loads((Path("study_config") / "study.toml").read_text())
    study["robots"] = [{**study["robots"][0], "id": "ur5"}]
    study["attention_checks"] = [{**study["attention_checks"][0], "robot_position": 1}]
    (folder / "study.toml").write_text(dump_toml(study))
    proc = run_module(
        "app",
        "--study-config",
        str(folder / "study.toml"),
        env={"CALIBRATE_DATABASE_URL": f"sqlite:///{tmp_path / 'x.db'}"},
        timeout=60,
    )
    assert proc.returncode == 2
    assert "unknown robot 'ur5'" in proc.stderr
    assert str(folder / "robots") in proc.stderr


def test_bad_input_is_one_line_naming_the_option(tmp_path: Path) -> None:
    code, _, stderr = _scaffold(tmp_path / "x", "--table-height", "0.0", "--hand", "gripper")
    assert code == 2
    assert stderr.startswith("error: --hand: the URDF has no link 'gripper'")
    assert "Traceback" not in stderr
    code, _, stderr = _scaffold(tmp_path / "x")
    assert code == 2 and stderr.startswith("error: --table-height: not given")
    assert not (tmp_path / "x").exists()


def test_the_simulation_and_the_power_analysis_run_on_its_folder(
    ur5: tuple[Path, str], tmp_path: Path
) -> None:
    out, _ = ur5
    study, cache = _shrink(out), str(tmp_path / "cache")
    sim = run_module(
        "analysis.simulate",
        *("--robots", "ur5", "--max-T", "2", "--users", "3", "--games", "60"),
        *("--candidates", "2", "--layouts-from", str(study), "--cache-dir", cache),
        *("--out", str(tmp_path / "sim")),
    )
    assert sim.returncode == 0, sim.stderr
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert {(s["robot"], s["condition"]) for s in summary} == {
        ("ur5", c) for c in ("belief", "static", "random")
    }
    power = run_module(
        "analysis.power",
        *("--study", str(study), "--quick", "--jobs", "1", "--cache-dir", cache),
        *("--out", str(tmp_path / "power")),
    )
    assert power.returncode == 0, power.stderr
    report = json.loads((tmp_path / "power" / "power.json").read_text())
    assert set(report["effects"]) == {"ur5", "all"}
