"""The engine and its two kinds of transaction: reads and writes.

A read transaction takes no lock: on SQLite (WAL mode) a deferred `BEGIN` reads one snapshot
while a writer commits; on PostgreSQL it is `READ ONLY`. A write transaction on SQLite starts
with `BEGIN IMMEDIATE`, taking the database's write lock up front, so two requests cannot both
read "cell X is least filled" and then both write, and a writer never fails to upgrade from a
reader halfway through. SQLite writers queue on locks of their own before `BEGIN IMMEDIATE`
rather than in SQLite's busy handler, which polls with sleeps of up to 100 ms (so with two server
processes the write lock would sit free while both slept): within one process on a first-come,
first-served lock, then between processes on a `flock` beside the database (`<file>-writer.lock`,
waited for in the kernel, freed by it when its process dies). The busy timeout still applies to
anyone else writing (a migration, a `sqlite3` shell). On PostgreSQL writes run concurrently
under row locks.

Every wait is bounded: the pool's checkout, SQLite's lock (`busy_timeout_ms`), PostgreSQL's
lock and statement time-outs. A request that runs out of time fails with `OperationalError`
or `sqlalchemy.exc.TimeoutError`, which the web layer answers with 503 and `Retry-After`.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import os
import sqlite3
import threading
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import Connection, Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.exc import DBAPIError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

READ = "calibrate_read"
"""Execution option that makes a transaction a read (no write lock, read-only)."""
_BOOKKEEPING = "calibrate_bookkeeping"
_PG_READ_ONLY = "postgresql_readonly"
"""SQLAlchemy's option for psycopg's `read_only`: it begins with `BEGIN READ ONLY` (one round
trip, not a `BEGIN` and a `SET TRANSACTION`); other databases ignore it."""
_READ_OPTIONS = {READ: True, _PG_READ_ONLY: True}


def is_sqlite(url: str) -> bool:
    """Whether a database URL names SQLite."""
    return make_url(url).get_backend_name() == "sqlite"


def is_postgresql(url: str) -> bool:
    """Whether a database URL names PostgreSQL."""
    return make_url(url).get_backend_name() == "postgresql"


class _FifoLock:
    """A lock granted in arrival order, with a time-out (`threading.Lock` is not fair)."""

    def __init__(self) -> None:
        self._cond = threading.Condition(threading.Lock())
        self._next = 0  # the ticket the next arrival draws
        self._serving = 0  # the ticket that holds the lock (or may take it)
        self._abandoned: set[int] = set()  # tickets whose holder gave up waiting
        self._held = False

    def acquire(self, timeout: float) -> bool:
        with self._cond:
            ticket = self._next
            self._next += 1
            if self._cond.wait_for(lambda: self._serving == ticket, timeout=timeout):
                self._held = True
                return True
            self._abandoned.add(ticket)
            self._skip_abandoned()
            return False

    def release(self) -> None:
        with self._cond:
            if not self._held:  # a second release must not let two writers in at once
                return
            self._held = False
            self._serving += 1
            self._skip_abandoned()

    def _skip_abandoned(self) -> None:
        while self._serving in self._abandoned:
            self._abandoned.discard(self._serving)
            self._serving += 1
        self._cond.notify_all()


class _FileLock:
    """The database's writer lock between server processes: `flock` on a file beside it.

    Only the thread that holds its process's `_FifoLock` asks for it, so one open file per
    process suffices. A blocked `flock` cannot time out, so a thread of its own waits in it
    (outside the interpreter's lock, woken by the kernel the moment the other process lets
    go, unlike a poll); a writer that gives up leaves that wait running, and the next writer
    of the process takes over what it brings. The kernel frees the lock when its process dies,
    so a `kill -9` never leaves it held.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        self._cond = threading.Condition(threading.Lock())
        self._fd: int | None = None
        self._pid = 0
        self._held = False  # this process holds the file lock
        self._wanted = False  # a writer waits for it
        self._waiting = False  # the waiter thread is blocked in flock

    def _descriptor(self) -> int:
        if self._fd is None or self._pid != os.getpid():  # a forked child opens its own
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
            self._pid = os.getpid()
            self._held = self._wanted = self._waiting = False
        return self._fd

    def acquire(self, timeout: float) -> bool:
        with self._cond:
            fd = self._descriptor()
            if not self._held and not self._waiting:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    self._held = True
                except BlockingIOError:
                    self._waiting = True
                    threading.Thread(
                        target=self._wait, args=(fd,), name="sqlite-writer-lock", daemon=True
                    ).start()
            self._wanted = True
            got = self._cond.wait_for(lambda: self._held, timeout=timeout)
            self._wanted = False
            return got

    def _wait(self, fd: int) -> None:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with self._cond:
            self._waiting = False
            if self._wanted:
                self._held = True
                self._cond.notify_all()
            else:  # its writer gave up and no other came: the other process may have it
                fcntl.flock(fd, fcntl.LOCK_UN)

    def release(self) -> None:
        with self._cond:
            if self._held and self._pid == os.getpid() and self._fd is not None:
                self._held = False
                fcntl.flock(self._fd, fcntl.LOCK_UN)


def make_engine(
    url: str,
    *,
    busy_timeout_ms: int = 15_000,
    pool_size: int = 20,
    max_overflow: int = 10,
    pool_timeout_s: float = 10.0,
    statement_timeout_ms: int = 30_000,
    synchronous_commit: bool = True,
) -> Engine:
    """An engine for `url`, configured for concurrent use by the study server.

    Args:
        busy_timeout_ms: longest wait for a lock (SQLite's write lock, a PostgreSQL row lock).
        pool_size: connections kept open; `max_overflow` more are opened under a burst.
        pool_timeout_s: longest wait for a pooled connection.
        statement_timeout_ms: PostgreSQL only: longest a statement may run.
        synchronous_commit: PostgreSQL only: whether a commit waits for its WAL record to
            reach the disk. Off, a crash of the PostgreSQL server or its machine (not of this
            server) may lose the last moments' commits, the database still consistent: the
            trade SQLite's WAL mode with `synchronous=NORMAL` makes.
    """
    pool_args: dict[str, Any] = {
        "pool_size": pool_size,
        "max_overflow": max_overflow,
        "pool_timeout": pool_timeout_s,
    }
    if not is_sqlite(url):
        connect_args: dict[str, Any] = {}
        if is_postgresql(url):
            # No request may wait forever on a lock or keep a transaction open while idle.
            connect_args["options"] = (
                f"-c lock_timeout={int(busy_timeout_ms)} "
                f"-c statement_timeout={int(statement_timeout_ms)} "
                "-c idle_in_transaction_session_timeout=60000"
                + ("" if synchronous_commit else " -c synchronous_commit=off")
            )
        # No ping at each checkout: it is a round trip more for every transaction (a tenth of an
        # answer's). A connection the database dropped (say it restarted) fails the request
        # that finds it, which is answered 503 and retried, and SQLAlchemy then replaces every
        # connection pooled before.
        engine = create_engine(url, connect_args=connect_args, **pool_args)

        @event.listens_for(engine, "begin")
        def _on_begin_server(connection: Connection) -> None:
            options = connection.get_execution_options()
            if options.get(READ) and not options.get(_PG_READ_ONLY):
                connection.exec_driver_sql("SET TRANSACTION READ ONLY")

        return engine

    memory = make_url(url).database in (None, "", ":memory:")
    engine = create_engine(
        url,
        connect_args={"check_same_thread": False, "timeout": busy_timeout_ms / 1000},
        **({} if memory else pool_args),
    )
    write_lock = _FifoLock()
    database = make_url(url).database
    file_lock = None if memory or database is None else _FileLock(f"{database}-writer.lock")
    timeout_s = busy_timeout_ms / 1000

    def _take_locks() -> bool:
        start = time.monotonic()
        if not write_lock.acquire(timeout_s):
            return False
        if file_lock is None or file_lock.acquire(timeout_s - (time.monotonic() - start)):
            return True
        write_lock.release()
        return False

    def _give_locks() -> None:
        if file_lock is not None:
            file_lock.release()
        write_lock.release()

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy's "begin" event below issue BEGIN, not the sqlite3 module.
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        if not memory:
            cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    def _begin(connection: Connection, statement: str) -> None:
        # On the driver's connection: through SQLAlchemy's execution (its events, a cursor
        # result) it cost every transaction a statement's overhead for two words.
        try:
            connection.connection.driver_connection.execute(statement)  # type: ignore[union-attr]
        except sqlite3.Error as exc:
            raise DBAPIError.instance(statement, (), exc, sqlite3.Error) from exc

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Connection) -> None:
        if connection.get_execution_options().get(READ):
            _begin(connection, "BEGIN")
            return
        if not _take_locks():
            raise OperationalError(
                "BEGIN IMMEDIATE", {}, Exception("database is locked (waited for the writer)")
            )
        connection.info["calibrate_write_lock"] = True
        try:
            _begin(connection, "BEGIN IMMEDIATE")
        except BaseException:
            # SQLAlchemy may already have rolled back (and so released) for the failed BEGIN.
            if connection.info.pop("calibrate_write_lock", False):
                _give_locks()
            raise

    def _on_end(connection: Connection) -> None:
        if connection.info.pop("calibrate_write_lock", False):
            _give_locks()

    event.listen(engine, "commit", _on_end)
    event.listen(engine, "rollback", _on_end)

    @event.listens_for(engine, "checkin")
    def _on_checkin(_dbapi_connection: Any, record: Any) -> None:
        # A connection returned without commit or rollback (an invalidated one) gives the lock
        # back too, so no writer waits for a transaction that no longer exists.
        if record.info.pop("calibrate_write_lock", False):
            _give_locks()

    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    """Sessions that keep loaded objects usable after commit (responses are built after it)."""
    return sessionmaker(engine, expire_on_commit=False)


@contextmanager
def transaction(factory: sessionmaker[Session]) -> Iterator[Session]:
    """A session in one write transaction: committed on success, rolled back on any error."""
    with factory() as session, session.begin():
        yield session


@contextmanager
def read_transaction(factory: sessionmaker[Session]) -> Iterator[Session]:
    """A session in one read-only transaction (one snapshot; no write lock).

    Autoflush is off: nothing pending is ever sent to the database from here. The transaction
    ends with a commit, which has nothing to store, unless something is pending or the work
    failed: then it is rolled back. (psycopg forgets a connection's prepared statements at each
    rollback and deallocates them on the server, a round trip more; a read that rolled back
    left the next writes on its connection to be parsed and planned afresh.)
    """
    with factory() as session:
        session.autoflush = False
        session.info[READ] = True
        session.connection(execution_options=_READ_OPTIONS)
        try:
            yield session
        except BaseException:
            session.rollback()
            raise
        if session.new or session.dirty or session.deleted:
            session.rollback()
        else:
            session.commit()


def is_read(session: Session) -> bool:
    """Whether `session` runs a read transaction (from `read_transaction`)."""
    return bool(session.info.get(READ))


@contextmanager
def read_connection(engine: Engine) -> Iterator[Connection]:
    """A connection whose transaction only reads (no write lock, e.g. for a health check);
    committed at the end, as `read_transaction` says why (rolled back if the work fails)."""
    with engine.connect() as conn:
        yield conn.execution_options(**_READ_OPTIONS)
        conn.commit()


@dataclass
class Bookkeeping:
    """What a request noted about a participant that is written later, summed with other
    requests' (when they were last seen, how often a page was loaded): a page view then
    needs no write at all. Whoever runs the transaction writes it (`app.server.runner`, by
    `app.db.bookkeeping`).

    Attributes:
        seen: participant row id -> when last seen.
        loads: (participant row id, page key) -> loads.
    """

    seen: dict[int, dt.datetime] = field(default_factory=dict)
    loads: Counter[tuple[int, str]] = field(default_factory=Counter)


def bookkeeping(session: Session) -> Bookkeeping:
    """The bookkeeping `session`'s request has noted so far."""
    kept: Bookkeeping | None = session.info.get(_BOOKKEEPING)
    if kept is None:
        kept = session.info[_BOOKKEEPING] = Bookkeeping()
    return kept
