"""Direct statements give what SQLAlchemy's own execution gives, on both databases."""

from __future__ import annotations

import datetime as dt
import secrets
from collections.abc import Iterator

import pytest
from sqlalchemy import bindparam, insert, select, text, update
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from app.db.direct import Direct
from app.db.migrate import upgrade
from app.db.models import Event, Study, table_of, utcnow
from app.db.session import make_engine, make_sessionmaker, read_transaction, transaction

_events, _studies = table_of(Event), table_of(Study)
_ADD_EVENT = Direct(insert(_events))
_ADD_STUDY = Direct(insert(_studies).returning(_studies.c.id, _studies.c.created_at))
_EVENT_CORE = select(_events.c.id, _events.c.kind, _events.c.data, _events.c.created_at).where(
    _events.c.study_id == bindparam("sid")
)
_EVENT = Direct(_EVENT_CORE)
_RENAME = Direct(update(_studies).where(_studies.c.id == bindparam("sid")))
_RULES = Direct(select(_studies.c.config["exclusion"]).where(_studies.c.id == bindparam("sid")))


@pytest.fixture
def sessions(database_url: str) -> Iterator[sessionmaker[Session]]:
    upgrade(database_url)
    engine = make_engine(database_url, pool_size=1, max_overflow=0)
    yield make_sessionmaker(engine)
    engine.dispose()


def _study(s: Session, **config: object) -> int:
    key = secrets.token_hex(4)
    row = _ADD_STUDY.run(s, {"key": key, "title": "t", "config_sha256": "x", "config": config})
    first = row.first()
    assert first is not None and first.created_at.tzinfo == dt.UTC
    sid: int = first.id
    return sid


@pytest.mark.both_databases
def test_rows_read_back_as_sqlalchemys_own_execution_reads_them(
    sessions: sessionmaker[Session],
) -> None:
    with transaction(sessions) as s:
        sid = _study(s, exclusion={"min_seconds": 3})
        data = {"a": [1, 2.5, None], "b": {"c": "é"}}
        _ADD_EVENT.run(s, {"study_id": sid, "kind": "x", "data": data})
        _ADD_EVENT.run_many(s, [{"study_id": sid, "kind": k, "data": {}} for k in "yz"])
        direct = _EVENT.run(s, {"sid": sid}).all()
        core = s.connection().execute(_EVENT_CORE, {"sid": sid}).all()
        assert [tuple(r) for r in direct] == [tuple(r) for r in core]
        assert [r.kind for r in direct] == ["x", "y", "z"] and direct[0].data == data
        # the column's Python default was filled in, as a UTC time
        assert direct[0].created_at.tzinfo == dt.UTC
        assert abs(direct[0].created_at - utcnow()) < dt.timedelta(minutes=1)
        assert _RULES.run(s, {"sid": sid}).scalar_one() == {"min_seconds": 3}
        assert _RENAME.run(s, {"sid": sid, "title": "renamed"}).rowcount == 1
    with read_transaction(sessions) as s:  # committed with the session's transaction
        assert s.scalar(select(Study.title).where(Study.id == sid)) == "renamed"
        assert len(_EVENT.run(s, {"sid": sid}).all()) == 3


@pytest.mark.both_databases
def test_a_statement_sees_what_the_session_wrote_before_it_and_rolls_back_with_it(
    sessions: sessionmaker[Session],
) -> None:
    with pytest.raises(RuntimeError), transaction(sessions) as s:
        s.add(Study(key="orm", title="t", config_sha256="x", config={}))
        s.flush()
        sid = s.scalar(select(Study.id).where(Study.key == "orm"))
        _ADD_EVENT.run(s, {"study_id": sid, "kind": "x", "data": {}})
        assert _EVENT.run(s, {"sid": sid}).first() is not None
        raise RuntimeError("the request failed")
    with read_transaction(sessions) as s:
        assert s.scalar(select(Study.id).where(Study.key == "orm")) is None
        assert s.execute(text("SELECT count(*) FROM events")).scalar() == 0


@pytest.mark.both_databases
def test_a_driver_error_is_sqlalchemys_error_and_the_connection_goes_on(
    sessions: sessionmaker[Session],
) -> None:
    with transaction(sessions) as s:
        sid = _study(s)
    with pytest.raises(IntegrityError, match="append-only"), transaction(sessions) as s:
        _RENAME.run(s, {"sid": sid, "title": "ok"})
        _ADD_EVENT.run(s, {"study_id": sid, "kind": "x", "data": {}})
        Direct(update(_events)).run(s, {"kind": "changed"})  # the log refuses
    with pytest.raises(IntegrityError), transaction(sessions) as s:
        _ADD_STUDY.run(s, {"key": "dup", "title": "t", "config_sha256": "x", "config": {}})
        _ADD_STUDY.run(s, {"key": "dup", "title": "t", "config_sha256": "x", "config": {}})
    with transaction(sessions) as s:  # the one pooled connection, after both failures
        assert s.scalar(select(Study.title).where(Study.id == sid)) == "t"
        assert _EVENT.run(s, {"sid": sid}).all() == []


def test_a_list_of_values_is_refused_when_the_statement_is_built_for_a_dialect(
    sessions: sessionmaker[Session],
) -> None:
    many = Direct(select(_events.c.id).where(_events.c.id.in_(bindparam("ids", expanding=True))))
    with transaction(sessions) as s, pytest.raises(TypeError, match="rendered at execution"):
        many.run(s, {"ids": [1, 2]})


@pytest.mark.postgresql_only  # a SQLite database has no server that can drop a connection
def test_a_dropped_connection_is_invalidated_and_the_next_transaction_reconnects(
    sessions: sessionmaker[Session],
) -> None:
    with transaction(sessions) as s:
        sid = _study(s)
        backend = s.execute(text("SELECT pg_backend_pid()")).scalar()
    admin = make_engine(str(sessions.kw["bind"].url.render_as_string(hide_password=False)))
    with admin.connect() as conn:
        conn.execute(text("SELECT pg_terminate_backend(:p)"), {"p": backend})
        conn.commit()
    admin.dispose()
    with pytest.raises(OperationalError) as failed, transaction(sessions) as s:
        _EVENT.run(s, {"sid": sid})
    assert failed.value.connection_invalidated
    with transaction(sessions) as s:
        assert _EVENT.run(s, {"sid": sid}).all() == []
        assert s.execute(text("SELECT pg_backend_pid()")).scalar() != backend
