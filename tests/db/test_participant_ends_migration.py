"""Migration 0007 adds a participant's time-out and device changes, and its downgrade keeps the
participants table's constraints (on SQLite and PostgreSQL)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from alembic import command
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.exc import IntegrityError

from app.db.migrate import alembic_config

WHEN = "2026-12-14 10:00:00.000000"
PARTICIPANT = {
    "study_id": 1,
    "pool": "live",
    "platform": "prolific",
    "status": "started",
    "config_sha256": "0" * 64,
    "page_plan": "[]",
    "page_index": 0,
    "started_at": WHEN,
    "last_seen_at": WHEN,
}


def _insert(engine: Engine, table: str, **row: Any) -> None:
    cols = ", ".join(f'"{k}"' for k in row)
    marks = ", ".join(f":{k}" for k in row)
    with engine.begin() as conn:
        conn.execute(text(f"INSERT INTO {table} ({cols}) VALUES ({marks})"), row)


@pytest.mark.both_databases
def test_0007_up_and_down_keeps_participants_and_their_constraints(
    new_database_url: Callable[[str], str],
) -> None:
    url = new_database_url("db")
    cfg = alembic_config(url)
    command.upgrade(cfg, "0006")
    engine = create_engine(url)
    try:
        _insert(engine, "studies", id=1, key="s", title="t", config_sha256="0" * 64,
                config="{}", created_at=WHEN, updated_at=WHEN)  # fmt: skip
        _insert(engine, "participants", id=1, public_id="p1", token_sha256="a" * 64,
                **PARTICIPANT)  # fmt: skip
        command.upgrade(cfg, "0007")
        with engine.connect() as conn:
            row = conn.execute(
                text("SELECT device_changes, timed_out_at FROM participants WHERE id = 1")
            ).one()
        assert tuple(row) == (0, None)
        command.downgrade(cfg, "0006")
        with engine.connect() as conn:
            assert conn.execute(text("SELECT public_id FROM participants")).scalars().all() == [
                "p1"
            ]
        with pytest.raises(IntegrityError):
            _insert(engine, "participants", id=2, public_id="p2", token_sha256="b" * 64,
                    **{**PARTICIPANT, "status": "bogus"})  # fmt: skip
        with pytest.raises(IntegrityError):
            _insert(engine, "participants", id=3, public_id="p1", token_sha256="c" * 64,
                    **PARTICIPANT)  # fmt: skip
    finally:
        engine.dispose()
