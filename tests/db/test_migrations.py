"""The migrations build exactly the models' schema, and the database keeps its promises."""

from __future__ import annotations

import datetime as dt
import os
import subprocess
import sys
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import create_engine, inspect, select, text
from sqlalchemy.exc import IntegrityError, OperationalError

from app.db.migrate import REPO_ROOT, current_revision, head_revision, upgrade
from app.db.models import Base, Event, Study
from app.db.session import make_engine, make_sessionmaker, transaction

pytestmark = pytest.mark.both_databases


def test_models_and_migrations_agree(database_url: str) -> None:
    url = database_url
    upgrade(url)
    engine = create_engine(url)
    with engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        diff = compare_metadata(ctx, Base.metadata)
    engine.dispose()
    assert diff == []


def test_alembic_command_line_upgrades_the_configured_database(database_url: str) -> None:
    url = database_url
    env = {**os.environ, "CALIBRATE_DATABASE_URL": url}
    done = subprocess.run(
        [sys.executable, "-m", "alembic", "upgrade", "head"],
        cwd=REPO_ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    engine = create_engine(url)
    assert {"participants", "events", "moves"} <= set(inspect(engine).get_table_names())
    assert current_revision(engine) == head_revision(url)
    engine.dispose()


def test_upgrade_is_idempotent_and_downgrade_removes_everything(database_url: str) -> None:
    from alembic import command

    from app.db.migrate import alembic_config

    url = database_url
    upgrade(url)
    upgrade(url)
    command.downgrade(alembic_config(url), "base")
    engine = create_engine(url)
    assert set(inspect(engine).get_table_names()) == {"alembic_version"}
    if engine.dialect.name == "postgresql":
        with engine.connect() as c:
            q = "SELECT count(*) FROM pg_proc WHERE proname = 'events_append_only'"
            left = c.scalar(text(q))
        assert left == 0, "the append-only trigger's function outlived the downgrade"
    engine.dispose()


def test_the_event_log_is_append_only(database_url: str) -> None:
    url = database_url
    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    with transaction(sessions) as s:
        s.add(Event(kind="test", data={"a": 1}))
    with (
        pytest.raises((IntegrityError, OperationalError), match="append-only"),
        transaction(sessions) as s,
    ):
        s.execute(text("UPDATE events SET kind = 'changed'"))
    with (
        pytest.raises((IntegrityError, OperationalError), match="append-only"),
        transaction(sessions) as s,
    ):
        s.execute(text("DELETE FROM events"))
    with engine.connect() as conn:
        assert conn.execute(text("SELECT kind FROM events")).scalars().all() == ["test"]
    engine.dispose()


def test_sqlite_runs_in_wal_mode_with_a_busy_timeout(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 't.db'}"
    upgrade(url)
    engine = make_engine(url, busy_timeout_ms=4321)
    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA busy_timeout")).scalar() == 4321
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
    engine.dispose()


def test_datetimes_come_back_in_utc(database_url: str) -> None:
    url = database_url
    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    with transaction(sessions) as s:
        s.add(Study(key="k", title="t", config_sha256="0" * 64, config={}))
    with sessions() as s:
        row = s.scalars(select(Study)).one()
        assert row.created_at.utcoffset() == dt.timedelta(0)
    engine.dispose()
