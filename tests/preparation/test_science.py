"""The science check of a study's robots (issue #31): simulated through the planner's cache as
the power analysis simulates, judged, and kept per robot and fingerprint."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.core.robots.model import load_robot
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.preparation.science import CheckSettings, check_robot, fingerprint, verdict_path
from app.study.study_file import load_study_config
from tests.conftest import DEFAULT_STUDY, dump_toml, private_cache, small_study_data


@pytest.fixture
def cache(planner_cache: Path, tmp_path: Path) -> Path:
    return private_cache(planner_cache, tmp_path / "cache")


def test_the_test_studys_robots_are_flagged_at_two_demonstrations(
    tmp_path: Path, cache: Path
) -> None:
    """At T = 2 belief's second demonstration is all it adds: its people are nearly one person
    and it does not beat static by more than the floor, on either robot."""
    path = tmp_path / "study.toml"
    path.write_text(dump_toml(small_study_data()))
    config = load_study_config(path)
    for rcfg in config.robots:
        verdict, kept = check_robot(config, rcfg.id, config_dir=DEFAULT_CONFIG_DIR, cache_dir=cache)
        assert not kept and verdict.T == 2
        assert verdict.deterministic and not verdict.ok
        iou = {c.baseline: c for c in verdict.comparisons if c.measure == "iou"}
        assert not iou["static"].beats
        assert [c.condition for c in verdict.conditions] == ["belief", "static", "random"]
        assert any("deterministic" in w for w in verdict.warnings())
        assert any(
            "belief does not beat static" in w and " on IoU at T = 2" in w
            for w in verdict.warnings()
        )
        again, kept = check_robot(config, rcfg.id, config_dir=DEFAULT_CONFIG_DIR, cache_dir=cache)
        assert kept and again == verdict


def test_the_fingerprint_follows_what_the_verdict_depends_on(tmp_path: Path) -> None:
    data = small_study_data()
    path = tmp_path / "study.toml"
    path.write_text(dump_toml(data))
    config = load_study_config(path)
    robot = load_robot("robot_a", DEFAULT_CONFIG_DIR)
    base = fingerprint(config, robot)
    assert fingerprint(config, robot) == base
    assert fingerprint(config, robot, CheckSettings(people=21)) != base
    data["design"]["demonstrations"] = 3
    path.write_text(dump_toml(data))
    assert fingerprint(load_study_config(path), robot) != base
    assert verdict_path(tmp_path, "robot_a", base).name == f"robot_a-{base[:16]}.json"


def test_robot_b_passes_at_the_shipped_studys_four_demonstrations(cache: Path) -> None:
    """The shipped study (T = 4): robot B's simulated people differ and belief beats both
    baselines; (robot A's static and the PR2's belief and static are nearly one person, and
    the PR2's belief is below static on query-point IoU: docs/benchmarks.md)."""
    config = load_study_config(DEFAULT_STUDY)
    verdict, _ = check_robot(config, "robot_b", config_dir=DEFAULT_CONFIG_DIR, cache_dir=cache)
    assert verdict.T == 4
    assert verdict.ok, verdict.warnings()
