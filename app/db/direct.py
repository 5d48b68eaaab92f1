"""Core statements of the request path, run on the driver's cursor.

SQLAlchemy's execution of a compiled Core statement (its execution context, events, cursor
result and the dialect's hooks) costs 60 µs of CPU per statement on SQLite and 110 µs on
PostgreSQL (psycopg) beside the driver's own 4-50 µs (`python -m analysis.bench_statements`),
and a participant's answer runs about eight. A `Direct` statement is compiled once per
dialect and per set of parameter names; each run applies SQLAlchemy's own bind and result
processors (the column types: UTC datetimes, JSON) and the columns' Python-side defaults,
then executes on the transaction's own driver connection, so it sees and is part of
everything the session did before it. It never flushes the session: use it where a
`Connection.execute` would do.

A driver error is raised as SQLAlchemy raises it (`OperationalError`, `IntegrityError`, ...,
which the web layer answers), and a connection the database dropped is invalidated, as
SQLAlchemy's own execution would.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

from sqlalchemy import Column
from sqlalchemy.engine import Dialect
from sqlalchemy.exc import DBAPIError, NoResultFound
from sqlalchemy.orm import Session
from sqlalchemy.sql import ClauseElement, Executable
from sqlalchemy.sql.compiler import SQLCompiler

Params = Mapping[str, Any]
_row_type: Callable[..., type[tuple[Any, ...]]] = namedtuple  # its fields known at run time


@dataclass(frozen=True)
class _Bind:
    """One bound value of a compiled statement: from the parameter `key`, or (`key` None) the
    value built into the statement, already processed."""

    name: str  # as the SQL names it
    key: str | None
    process: Callable[[Any], Any] | None
    fixed: Any = None


@dataclass
class _Plan:
    """A statement compiled for one dialect and one set of parameter names (its result
    processors found at its first run: some depend on the type the driver reports)."""

    sql: str
    compiled: SQLCompiler
    positional: bool  # the driver takes a tuple in the binds' order (else a dict by name)
    binds: tuple[_Bind, ...]
    defaults: tuple[tuple[str, Callable[[], Any]], ...]  # columns filled in when not given
    row: type[tuple[Any, ...]] | None  # the result rows' type; None: returns no rows
    dialect: Dialect
    results: tuple[Callable[[Any], Any] | None, ...] | None = None

    def values(self, params: Params) -> Any:
        """The driver's parameters: each bind's value (the parameter of its key, or the value
        built into the statement), through its type's bind processor."""
        if self.defaults:
            params = dict(params)
            for key, default in self.defaults:
                if key not in params:
                    params[key] = default()
        out = [
            b.fixed
            if b.key is None
            else (params[b.key] if b.process is None else b.process(params[b.key]))
            for b in self.binds
        ]
        if self.positional:
            return tuple(out)
        return {b.name: v for b, v in zip(self.binds, out, strict=True)}

    def rows(self, fetched: list[Any], description: Sequence[Any]) -> list[Any]:
        assert self.row is not None
        procs = self.results
        if procs is None:
            columns = self.compiled._result_columns
            procs = self.results = tuple(
                c.type._cached_result_processor(self.dialect, d[1])
                for c, d in zip(columns, description, strict=True)
            )
        if not any(procs):
            return [self.row(*r) for r in fetched]
        return [
            self.row(*(v if p is None else p(v) for p, v in zip(procs, r, strict=True)))
            for r in fetched
        ]


def _default(column: Column[Any], which: str) -> Callable[[], Any]:
    d = getattr(column, which)
    if d.is_callable:
        fn = d.arg
        return lambda: fn(None)  # SQLAlchemy wraps a no-argument default to take a context
    if d.is_scalar:
        value = d.arg
        return lambda: value
    raise TypeError(f"column {column.key}: a {which} SQLAlchemy cannot compute in Python")


def _plan(statement: Executable, dialect: Dialect, keys: tuple[str, ...]) -> _Plan:
    # No implicit RETURNING of the new row's key (PostgreSQL's): only what the statement asks.
    dml = getattr(statement, "is_dml", False) and not getattr(statement, "_returning", ())
    element = cast(ClauseElement, statement)
    compiled = element.compile(dialect=dialect, column_keys=list(keys), for_executemany=dml)
    assert isinstance(compiled, SQLCompiler)
    if compiled.literal_execute_params or compiled.post_compile_params:
        raise TypeError("a statement with values rendered at execution is not a Direct one")
    prefetch = [*(("default", c) for c in compiled.insert_prefetch)]
    prefetch += [("onupdate", c) for c in compiled.update_prefetch]
    defaults = tuple((c.key, _default(c, which)) for which, c in prefetch)
    processors = cast(dict[str, Callable[[Any], Any]], compiled._bind_processors)
    escaped: Mapping[str, str] = compiled.escaped_bind_names or {}
    given = set(keys) | {key for key, _ in defaults}
    by_name: dict[str, _Bind] = {}
    for bind, name in compiled.bind_names.items():
        process = processors.get(name)
        sql_name = escaped.get(name, name)
        if bind.key in given:
            by_name[name] = _Bind(sql_name, bind.key, process)
        elif bind.required or bind.callable is not None:
            raise TypeError(f"the statement needs the parameter {bind.key!r}; given {sorted(keys)}")
        else:
            value = bind.effective_value
            by_name[name] = _Bind(
                sql_name, None, None, value if process is None else process(value)
            )
    order = compiled.positiontup if compiled.positional else list(by_name)
    binds = tuple(by_name[n] for n in order or ())
    row: type[tuple[Any, ...]] | None = None
    if compiled._result_columns:
        columns = [c.keyname for c in compiled._result_columns]
        row = _row_type("Row", columns, rename=True)
    return _Plan(
        sql=compiled.string,
        compiled=compiled,
        positional=compiled.positional,
        binds=binds,
        defaults=defaults,
        row=row,
        dialect=dialect,
    )


class Rows:
    """A Direct statement's result: its rows (tuples with the columns' names), all fetched."""

    def __init__(self, rows: list[Any], rowcount: int) -> None:
        self._rows = rows
        self.rowcount = rowcount

    def __iter__(self) -> Iterator[Any]:
        return iter(self._rows)

    def all(self) -> list[Any]:
        return list(self._rows)

    def first(self) -> Any | None:
        return self._rows[0] if self._rows else None

    def scalar_one(self) -> Any:
        if len(self._rows) != 1:
            raise NoResultFound(f"expected one row, got {len(self._rows)}")
        return self._rows[0][0]


class Direct:
    """A Core statement (built once, at import) that runs on the driver's cursor."""

    def __init__(self, statement: Executable) -> None:
        self.statement = statement
        self._plans: dict[tuple[Any, ...], _Plan] = {}

    def _plan_for(self, dialect: Dialect, keys: tuple[str, ...]) -> _Plan:
        # Keyed by what the SQL depends on, not the dialect object: a process may hold engines
        # of both databases (the tests do).
        key = (dialect.name, dialect.driver, dialect.server_version_info, keys)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = _plan(self.statement, dialect, keys)
        return plan

    def run(self, session: Session, params: Params | None = None) -> Rows:
        """The statement with `params`, in `session`'s transaction (begun if it is not)."""
        params = params or {}
        conn = session.connection()
        plan = self._plan_for(conn.dialect, tuple(sorted(params)))
        values = plan.values(params)
        return self._execute(conn, plan, lambda cur: cur.execute(plan.sql, values), values)

    def run_many(self, session: Session, rows: Sequence[Params]) -> None:
        """The statement once per row of `rows` (every row with the same keys), in one call."""
        if not rows:
            return
        conn = session.connection()
        plan = self._plan_for(conn.dialect, tuple(sorted(rows[0])))
        values = [plan.values(r) for r in rows]
        self._execute(conn, plan, lambda cur: cur.executemany(plan.sql, values), values)

    def _execute(self, conn: Any, plan: _Plan, call: Callable[[Any], Any], values: Any) -> Rows:
        dialect = conn.dialect
        proxied = conn.connection
        cursor = _cursor(proxied)
        try:
            call(cursor)
            fetched = [] if plan.row is None else plan.rows(cursor.fetchall(), cursor.description)
            return Rows(fetched, cursor.rowcount)
        except dialect.loaded_dbapi.Error as exc:
            proxied.info.pop(_CURSOR, None)
            gone = dialect.is_disconnect(exc, proxied.dbapi_connection, cursor)
            if gone:
                conn.invalidate(exc)
            raise DBAPIError.instance(
                plan.sql,
                values,
                exc,
                dialect.loaded_dbapi.Error,
                connection_invalidated=gone,
                dialect=dialect,
            ) from exc


_CURSOR = "calibrate_direct_cursor"


def _cursor(proxied: Any) -> Any:
    """The driver connection's cursor for Direct statements, made once per connection (making
    and closing one per statement cost psycopg a third of a select)."""
    driver = proxied.driver_connection
    kept = proxied.info.get(_CURSOR)
    if kept is None or kept[0] is not driver:
        kept = proxied.info[_CURSOR] = (driver, driver.cursor())
    return kept[1]
