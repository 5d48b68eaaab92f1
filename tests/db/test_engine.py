"""The engine's two kinds of transaction as the database sees them, and its PostgreSQL settings."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from sqlalchemy import Engine, text
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker

from app.db.migrate import upgrade
from app.db.models import Event
from app.db.session import (
    make_engine,
    make_sessionmaker,
    read_connection,
    read_transaction,
    transaction,
)


@contextmanager
def one_connection(database_url: str) -> Iterator[tuple[Engine, sessionmaker[Session]]]:
    """The migrated database through an engine of one pooled connection, and its sessions:
    every transaction of the test then runs on that same connection."""
    upgrade(database_url)
    engine = make_engine(database_url, pool_size=1, max_overflow=0)
    try:
        yield engine, make_sessionmaker(engine)
    finally:
        engine.dispose()


@pytest.mark.both_databases
def test_reads_cannot_write_and_writes_after_them_can(database_url: str) -> None:
    with one_connection(database_url) as (engine, sessions):
        with transaction(sessions) as s:
            s.execute(text("CREATE TABLE probe (n INTEGER)"))
        for _ in range(2):  # the one pooled connection, read then write, twice
            if engine.dialect.name == "postgresql":
                with read_transaction(sessions) as s:
                    assert s.execute(text("SHOW transaction_read_only")).scalar() == "on"
                with read_connection(engine) as conn:
                    assert conn.execute(text("SHOW transaction_read_only")).scalar() == "on"
                    with pytest.raises(DBAPIError, match="read-only"):
                        conn.execute(text("INSERT INTO probe VALUES (1)"))
            with transaction(sessions) as s:
                if engine.dialect.name == "postgresql":
                    assert s.execute(text("SHOW transaction_read_only")).scalar() == "off"
                s.execute(text("INSERT INTO probe VALUES (1)"))
        with read_connection(engine) as conn:
            assert conn.execute(text("SELECT count(*) FROM probe")).scalar() == 2


@pytest.mark.postgresql_only
def test_reads_leave_the_connections_prepared_statements_alone(database_url: str) -> None:
    # psycopg prepares a statement at its fifth run on a connection and forgets them all at
    # a rollback (deallocating them on the server): reads commit instead.
    with one_connection(database_url) as (engine, sessions):
        with transaction(sessions) as s:
            s.execute(text("CREATE TABLE probe (n INTEGER)"))
        for n in range(8):
            with transaction(sessions) as s:
                s.execute(text("INSERT INTO probe VALUES (:n)"), {"n": n})
            with read_transaction(sessions) as s:
                assert s.execute(text("SELECT count(*) FROM probe")).scalar() == n + 1
            with read_connection(engine) as conn:
                conn.execute(text("SELECT 1"))
        with read_connection(engine) as conn:
            prepared = conn.execute(text("SELECT statement FROM pg_prepared_statements"))
            assert any("INSERT INTO probe" in p for p in prepared.scalars())


@pytest.mark.both_databases
def test_a_read_that_fails_or_leaves_something_pending_stores_nothing(database_url: str) -> None:
    with one_connection(database_url) as (_engine, sessions):
        with read_transaction(sessions) as s:
            s.add(Event(kind="probe", data={}))  # a commit would store it (or fail, read-only)
        with pytest.raises(DBAPIError), read_transaction(sessions) as s:
            s.execute(text("SELECT * FROM no_such_table"))  # PostgreSQL: the transaction aborts
        with read_transaction(sessions) as s:  # the same connection, usable again
            assert s.execute(text("SELECT count(*) FROM events")).scalar() == 0


@pytest.mark.both_databases
def test_commits_wait_for_the_disk_unless_told_not_to(database_url: str) -> None:
    upgrade(database_url)
    for durable, expected in ((True, "on"), (False, "off")):
        engine = make_engine(database_url, synchronous_commit=durable)
        with read_connection(engine) as conn:
            if engine.dialect.name == "postgresql":
                assert conn.execute(text("SHOW synchronous_commit")).scalar() == expected
            else:  # WAL mode with synchronous=NORMAL, whatever was asked for PostgreSQL
                assert conn.execute(text("PRAGMA synchronous")).scalar() == 1
        engine.dispose()
