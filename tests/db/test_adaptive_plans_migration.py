"""Migration 0009 adds the adaptive plans and each demonstration's source without touching the
demonstrations already shown, and its downgrade gives them back as they were (SQLite and
PostgreSQL)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from alembic import command
from sqlalchemy import Engine, create_engine, inspect, text
from sqlalchemy.exc import IntegrityError

from app.db.migrate import alembic_config

pytestmark = pytest.mark.both_databases

WHEN = "2026-12-16 08:00:00.000000"


def _insert(engine: Engine, table: str, **row: Any) -> None:
    cols = ", ".join(f'"{k}"' for k in row)
    marks = ", ".join(f":{k}" for k in row)
    with engine.begin() as conn:
        conn.execute(text(f"INSERT INTO {table} ({cols}) VALUES ({marks})"), row)


def _study_at_0008(url: str) -> Engine:
    """A 0008 database with one participant, one assignment and two demonstrations shown."""
    command.upgrade(alembic_config(url), "0008")
    engine = create_engine(url)
    _insert(engine, "studies", id=1, key="s", title="t", config_sha256="0" * 64,
            config="{}", created_at=WHEN, updated_at=WHEN)  # fmt: skip
    _insert(engine, "participants", id=1, public_id="p1", study_id=1, token_sha256="a" * 64,
            pool="live", platform="prolific", status="started", config_sha256="0" * 64,
            page_plan="[]", page_index=0, started_at=WHEN, last_seen_at=WHEN)  # fmt: skip
    _insert(engine, "assignments", id=1, participant_id=1, position=1, robot_id="robot_a",
            condition="belief", sequence_seed=0, estimation_mode="drawing",
            created_at=WHEN)  # fmt: skip
    for d in (1, 2):
        _insert(engine, "demonstrations_shown", id=d, assignment_id=1, index=d - 1,
                recording=f"{d:032x}.json", duration_s=2.0, target_x=0.1, target_y=0.2,
                created_at=WHEN)  # fmt: skip
    return engine


def _demonstrations(engine: Engine) -> list[tuple[Any, ...]]:
    with engine.connect() as conn:
        return [
            tuple(r)
            for r in conn.execute(
                text('SELECT id, assignment_id, "index", recording FROM demonstrations_shown')
            )
        ]


def test_upgrade_keeps_old_demonstrations_and_downgrade_gives_them_back(
    new_database_url: Callable[[str], str],
) -> None:
    url = new_database_url("old")
    engine = _study_at_0008(url)
    before = _demonstrations(engine)
    cfg = alembic_config(url)
    command.upgrade(cfg, "0009")
    assert "adaptive_plans" in inspect(engine).get_table_names()
    assert _demonstrations(engine) == before
    with engine.connect() as conn:
        sources = conn.execute(
            text("SELECT source, adaptive_plan_id FROM demonstrations_shown")
        ).all()
    assert [tuple(r) for r in sources] == [(None, None), (None, None)]
    _insert(engine, "drawings", id=1, assignment_id=1, trial=1, demonstration_id=1,
            mode="drawing", iou=0.5, n_selected=3, created_at=WHEN)  # fmt: skip
    plan = {"assignment_id": 1, "drawing_id": 1, "inputs": "{}", "created_at": WHEN,
            "deadline_at": WHEN}  # fmt: skip
    _insert(engine, "adaptive_plans", id=1, index=1, status="pending", **plan)
    with pytest.raises(IntegrityError):  # one plan per demonstration
        _insert(engine, "adaptive_plans", id=2, index=1, status="pending", **plan)
    with pytest.raises(IntegrityError):  # demonstration 0 is belief's, never planned
        _insert(engine, "adaptive_plans", id=3, index=0, status="pending", **plan)
    with pytest.raises(IntegrityError):
        _insert(engine, "adaptive_plans", id=4, index=2, status="waiting", **plan)
    with engine.begin() as conn:
        conn.execute(text("UPDATE demonstrations_shown SET source = 'fallback', "
                          "adaptive_plan_id = 1 WHERE id = 2"))  # fmt: skip
    command.downgrade(cfg, "0008")
    assert "adaptive_plans" not in inspect(engine).get_table_names()
    columns = {c["name"] for c in inspect(engine).get_columns("demonstrations_shown")}
    assert not {"source", "adaptive_plan_id"} & columns
    assert _demonstrations(engine) == before
    command.upgrade(cfg, "head")
    engine.dispose()
