"""The study file: the default loads, and every mistake is refused with the field's name."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from app.core.errors import ConfigError
from app.study.pages.registry import PAGES
from app.study.plan import page_plan, parse_page_key
from app.study.study_file import (
    DEFAULT_LIKERT_STATEMENTS,
    load_study_config,
    parse_study_config,
)
from tests.conftest import DEFAULT_STUDY, dump_toml, small_study_data


def _data() -> dict[str, Any]:
    return copy.deepcopy(small_study_data())


def test_the_default_study_follows_the_protocol() -> None:
    cfg = load_study_config(DEFAULT_STUDY)
    assert [r.id for r in cfg.robots] == ["robot_a", "robot_b", "pr2"]
    assert cfg.design.conditions == ["belief", "static", "random"]
    assert cfg.design.demonstrations == 4
    assert cfg.design.random_pool_size == 100
    assert cfg.design.robot_order == "random"
    assert tuple(cfg.likert.statements) == DEFAULT_LIKERT_STATEMENTS
    assert len(cfg.likert.labels) == 7
    assert all(r.collaboration and len(r.collaboration.objects) == 4 for r in cfg.robots)
    assert len(cfg.attention_checks) == 2 and cfg.comprehension is not None
    assert (cfg.planning.static_pairs, cfg.planning.random) == ("own", "traversal")


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["robots"][0].update(estimation="paint"), "robots.0.estimation"),
        (lambda d: d["design"].update(demonstrations=0), "design.demonstrations"),
        (lambda d: d["design"].update(conditions=["belief", "telepathy"]), "design.conditions.1"),
        (lambda d: d["design"].update(colour="red"), "design.colour"),
        (lambda d: d["likert"].update(labels=["a", "b"]), "likert"),
        (lambda d: d["recruitment"].update(platform="craigslist"), "recruitment.platform"),
        (lambda d: d["recruitment"].update(redirect_url="http://x"), "recruitment.redirect_url"),
        (lambda d: d["texts"].pop("consent"), "texts.consent"),
        (lambda d: d["pages"].update(before=["demographics", "consent"]), "pages"),
        (lambda d: d["attention_checks"][0].update(robot_position=9), "(top level)"),
        (lambda d: d["robots"][0]["collaboration"]["objects"].pop(), "robots.0.collaboration"),
        (lambda d: d.setdefault("planning", {}).update(random="zigzag"), "planning.random"),
        (
            lambda d: d.setdefault("planning", {}).update(static_pairs="mine"),
            "planning.static_pairs",
        ),
        (lambda d: d.setdefault("planning", {}).update(traversal=True), "planning.traversal"),
    ],
)
def test_a_bad_field_is_named(edit: Any, field: str) -> None:
    data = _data()
    edit(data)
    with pytest.raises(ConfigError) as err:
        parse_study_config(data, "study.toml")
    assert f"field '{field}" in str(err.value)


def test_the_baselines_setting_names_its_choices() -> None:
    data = _data()
    data.pop("planning", None)
    assert parse_study_config(data).planning.static_pairs == "own"
    data["planning"] = {"static_pairs": "belief's", "random": "uniform"}
    with pytest.raises(ConfigError) as err:
        parse_study_config(data, "study.toml")
    assert "field 'planning.static_pairs'" in str(err.value)
    assert "'own' or 'shared'" in str(err.value)
    data["planning"] = {"static_pairs": "shared", "random": "uniform"}
    cfg = parse_study_config(data)
    assert (cfg.planning.static_pairs, cfg.planning.random) == ("shared", "uniform")
    assert cfg.sha256 != parse_study_config(_data()).sha256  # recorded with each participant


def test_prolific_needs_a_completion_code() -> None:
    data = _data()
    del data["recruitment"]["completion_code"]
    with pytest.raises(ConfigError, match="completion_code"):
        parse_study_config(data)


def test_a_broken_file_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    path.write_text("id = [unclosed")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_study_config(path)
    with pytest.raises(ConfigError, match="file not found"):
        load_study_config(tmp_path / "missing.toml")


def test_the_test_study_round_trips_through_toml(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(dump_toml(_data()))
    cfg = load_study_config(path)
    assert cfg.source_path == path
    assert [r.estimation for r in cfg.robots] == ["query_points", "drawing"]


def test_the_page_plan_lists_every_page_once() -> None:
    cfg = parse_study_config(_data())
    plan = page_plan(cfg)
    assert plan[:4] == ["browser_check", "consent", "demographics", "instructions"]
    assert plan[4:8] == [f"robot1.{k}" for k in cfg.pages.per_robot]
    assert plan[-2:] == ["debrief", "complete"]
    assert len(plan) == len(set(plan)) == 4 + 4 * len(cfg.robots) + 2
    ref = parse_page_key("robot2.ratings", PAGES)
    assert (ref.kind, ref.robot_position) == ("ratings", 2)
    with pytest.raises(ValueError):
        parse_page_key("robotx.ratings", PAGES)
    with pytest.raises(ValueError):
        parse_page_key("admin", PAGES)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["adaptive"].update(deadline_seconds=-1), "adaptive.deadline_seconds"),
        (lambda d: d["adaptive"].update(deadline_seconds=3600), "adaptive.deadline_seconds"),
        (lambda d: d["adaptive"].update(deadline="soon"), "adaptive.deadline"),
        (lambda d: d["design"].update(demonstrations=1), "at least 2"),
        (
            lambda d: d["pages"].update(per_robot=["estimation", "ratings"]),
            "pages.per_robot has none",
        ),
    ],
)
def test_the_adaptive_condition_is_checked(edit: Any, message: str) -> None:
    data = _data()
    data["design"]["conditions"] = ["belief", "adaptive"]
    data["adaptive"] = {"deadline_seconds": 5}
    edit(data)
    with pytest.raises(ConfigError, match=message):
        parse_study_config(data, "study.toml")


def test_the_adaptive_condition_is_listed_with_a_deadline() -> None:
    data = _data()
    data["design"]["conditions"] = ["belief", "static", "random", "adaptive"]
    assert parse_study_config(data).adaptive.deadline_seconds == 10.0  # the default
    data["adaptive"] = {"deadline_seconds": 0}
    cfg = parse_study_config(data)
    assert cfg.design.conditions[-1] == "adaptive" and cfg.adaptive.deadline_seconds == 0
