"""What one request-path statement costs the server's CPU: SQLAlchemy's execution, a Direct
statement (`app.db.direct`) and the driver alone, on the same database in the same run.

    python -m analysis.bench_statements [--database-url URL] [--statements 3000]

On a migrated database (a temporary SQLite file unless `--database-url` names one, which it
migrates), runs a participant's two commonest statements `--statements` times each in one
write transaction: the answer's submission lookup (a select by an index that finds nothing)
and its event (an insert with a JSON column and a default time), each three ways, and prints
the process's CPU microseconds per statement and the ratios. The inserted events are rolled
back.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
from collections.abc import Callable
from pathlib import Path

from sqlalchemy import bindparam, insert, select

from analysis._cli import run_cli
from app.db.direct import Direct
from app.db.migrate import upgrade
from app.db.models import Event, Submission, table_of, utcnow
from app.db.session import make_engine, make_sessionmaker

_submissions, _events = table_of(Submission), table_of(Event)
_LOOKUP = select(_submissions.c.request_sha256, _submissions.c.response).where(
    _submissions.c.participant_id == bindparam("pid"), _submissions.c.client_id == bindparam("cid")
)
_EVENT = insert(_events)


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _per_call(fn: Callable[[int], object], n: int) -> float:
    """CPU microseconds per call of `fn`, after a warm-up."""
    for i in range(min(n, 200)):
        fn(i)
    start = _cpu()
    for i in range(n):
        fn(i)
    return (_cpu() - start) / n * 1e6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analysis.bench_statements", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--database-url", help="the database to use (default: a SQLite file)")
    parser.add_argument("--statements", type=int, default=3000, help="of each kind, each way")
    args = parser.parse_args(argv)
    if args.statements < 1:
        parser.error("--statements must be at least 1")
    with tempfile.TemporaryDirectory(prefix="calibrate-statements-") as tmp:
        url = args.database_url or f"sqlite:///{Path(tmp) / 'bench.db'}"
        upgrade(url)
        engine = make_engine(url)
        sessions = make_sessionmaker(engine)
        lookup, event = Direct(_LOOKUP), Direct(_EVENT)
        row = {"study_id": None, "participant_id": None, "kind": "bench", "page_key": None}
        postgres = engine.dialect.name == "postgresql"
        raw_lookup = "SELECT request_sha256, response FROM submissions WHERE participant_id = " + (
            "%s AND client_id = %s" if postgres else "? AND client_id = ?"
        )
        raw_event = "INSERT INTO events (kind, data, created_at) VALUES " + (
            "(%s, %s, %s)" if postgres else "(?, ?, ?)"
        )
        figures: dict[str, dict[str, float]] = {}
        with sessions() as session, session.begin():
            conn = session.connection()
            cursor = conn.connection.driver_connection.cursor()  # type: ignore[union-attr]

            def raw(sql: str, params: tuple[object, ...]) -> object:
                cursor.execute(sql, params)
                return cursor.fetchall() if cursor.description else None

            def stamp() -> str:
                return utcnow().replace(tzinfo=None).isoformat(sep=" ")

            n = args.statements
            figures["lookup"] = {
                "sqlalchemy": _per_call(
                    lambda i: conn.execute(_LOOKUP, {"pid": i, "cid": "x"}).first(), n
                ),
                "direct": _per_call(
                    lambda i: lookup.run(session, {"pid": i, "cid": "x"}).first(), n
                ),
                "driver": _per_call(lambda i: raw(raw_lookup, (i, "x")), n),
            }
            figures["event"] = {
                "sqlalchemy": _per_call(
                    lambda i: conn.execute(_EVENT, {**row, "data": {"i": i}}), n
                ),
                "direct": _per_call(lambda i: event.run(session, {**row, "data": {"i": i}}), n),
                "driver": _per_call(
                    lambda i: raw(raw_event, ("bench", json.dumps({"i": i}), stamp())), n
                ),
            }
            session.rollback()
        engine.dispose()
    print(f"{engine.dialect.name}, {args.statements} statements of each kind each way")
    print("statement  SQLAlchemy (us CPU)  Direct  driver  SQLAlchemy/Direct  Direct/driver")
    for name, f in figures.items():
        print(
            f"{name:<9}  {f['sqlalchemy']:>8.1f}  {f['direct']:>8.1f}  {f['driver']:>6.1f}"
            f"  {f['sqlalchemy'] / f['direct']:>6.2f}  {f['direct'] / f['driver']:>6.2f}"
        )
    return 0


if __name__ == "__main__":
    run_cli(main)
