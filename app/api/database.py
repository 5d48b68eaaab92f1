"""How a request reaches the database: in one worker thread, in one short transaction.

A request's whole database work (finding the participant, the action, the answer) runs in a
single call on a worker thread, in one transaction, so no lock and no pooled connection is
ever held while the request waits for a thread. Threads are handed out by two limiters, one
for reads and one for writes, sized so their threads never wait for a pooled connection; a
request waits for its limiter on the event loop (costing no thread), and one that cannot get
its turn within `db_wait_seconds` is answered 503 with `Retry-After` instead of hanging.

Reads take no write lock. A read may touch two bookkeeping columns (when a participant was
last seen, how often a page was loaded); those are collected, summed, and written in one
small write every `touch_interval_s` instead of one write lock per page view. A read that
needs anything else written (the first view of a page creates its demonstrations or its
game) runs again as a write.
"""

from __future__ import annotations

import asyncio
import datetime as dt
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any, TypeVar

import anyio
import anyio.to_thread
from sqlalchemy import Table, bindparam, event, inspect, select, update
from sqlalchemy.orm import Session

from app.db.models import PageVisit, Participant
from app.db.session import read_transaction, transaction
from app.study.runtime import StudyRuntime

T = TypeVar("T")
logger = logging.getLogger(__name__)


class DatabaseBusyError(Exception):
    """The database could not take the request in time; the client should retry."""

    def __init__(self, retry_after_s: int) -> None:
        super().__init__("the server is busy; nothing was stored, please retry")
        self.retry_after_s = retry_after_s


class _NeedsWriteError(Exception):
    """A read tried to store something."""


_TOUCHED = {Participant: {"last_seen_at"}, PageVisit: {"loads"}}


def _refuse_flush(session: Session, _context: Any, _instances: Any) -> None:
    raise _NeedsWriteError


def _touches(session: Session) -> tuple[dict[int, dt.datetime], Counter[int]] | None:
    """What a read changed, if only bookkeeping (None: it changed something else)."""
    if session.new or session.deleted:
        return None
    seen: dict[int, dt.datetime] = {}
    loads: Counter[int] = Counter()
    for obj in session.dirty:
        allowed = _TOUCHED.get(type(obj))
        if allowed is None:
            return None
        state = inspect(obj)
        for attr in state.attrs:
            history = attr.history
            if not history.has_changes():
                continue
            if attr.key not in allowed:
                return None
            if isinstance(obj, Participant):
                seen[obj.id] = obj.last_seen_at
            elif isinstance(obj, PageVisit):
                if len(history.deleted) != 1 or len(history.added) != 1:
                    return None
                loads[obj.id] += int(history.added[0]) - int(history.deleted[0])
    return seen, loads


class Touches:
    """Bookkeeping collected from reads, waiting to be written (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._seen: dict[int, dt.datetime] = {}
        self._loads: Counter[int] = Counter()
        self._since: float | None = None

    def add(self, seen: dict[int, dt.datetime], loads: Counter[int]) -> None:
        if not seen and not loads:
            return
        with self._lock:
            for pid, t in seen.items():
                if pid not in self._seen or self._seen[pid] < t:
                    self._seen[pid] = t
            self._loads.update(loads)
            if self._since is None:
                self._since = time.monotonic()

    def due(self, interval_s: float) -> bool:
        with self._lock:
            return self._since is not None and time.monotonic() - self._since >= interval_s

    def take(self) -> tuple[dict[int, dt.datetime], Counter[int]]:
        with self._lock:
            seen, loads = self._seen, self._loads
            self._seen, self._loads, self._since = {}, Counter(), None
            return seen, loads

    def put_back(self, seen: dict[int, dt.datetime], loads: Counter[int]) -> None:
        self.add(seen, loads)


def write_touches(session: Session, seen: dict[int, dt.datetime], loads: Counter[int]) -> None:
    """Store collected bookkeeping (ids in order, so concurrent writers lock rows alike)."""
    p, v = Participant.__table__, PageVisit.__table__
    assert isinstance(p, Table) and isinstance(v, Table)
    conn = session.connection()
    if seen:
        conn.execute(
            update(p)
            .where(p.c.id == bindparam("pid"), p.c.last_seen_at < bindparam("t"))
            .values(last_seen_at=bindparam("t")),
            [{"pid": k, "t": seen[k]} for k in sorted(seen)],
        )
    if loads:
        conn.execute(
            update(v).where(v.c.id == bindparam("vid")).values(loads=v.c.loads + bindparam("n")),
            [{"vid": k, "n": loads[k]} for k in sorted(loads)],
        )


class RequestDatabase:
    """Runs requests' database work (one per app; see the module's docstring)."""

    def __init__(self, runtime: StudyRuntime) -> None:
        s = runtime.settings
        self.runtime = runtime
        self.read_threads = s.db_read_threads
        self.write_threads = s.write_threads
        self.wait_s = s.db_wait_seconds
        self.touch_interval_s = s.touch_interval_seconds
        self.touches = Touches()
        self._limiters: tuple[Any, anyio.CapacityLimiter, anyio.CapacityLimiter, Any] | None
        self._limiters = None
        self._flushing: asyncio.Task[None] | None = None

    def _get_limiters(self) -> tuple[anyio.CapacityLimiter, anyio.CapacityLimiter, Any]:
        # Made on the running loop (a test may serve one app from several loops in turn).
        loop = asyncio.get_running_loop()
        if self._limiters is None or self._limiters[0] is not loop:
            self._limiters = (
                loop,
                anyio.CapacityLimiter(self.read_threads),
                anyio.CapacityLimiter(self.write_threads),
                anyio.CapacityLimiter(self.read_threads + self.write_threads),
            )
        return self._limiters[1], self._limiters[2], self._limiters[3]

    async def _run(self, writes: bool, work: Callable[[], T]) -> T:
        reads_l, writes_l, threads = self._get_limiters()
        limiter = writes_l if writes else reads_l
        try:
            with anyio.fail_after(self.wait_s):
                await limiter.acquire()
        except TimeoutError:
            raise DatabaseBusyError(retry_after_s=max(1, round(self.wait_s / 4))) from None
        try:
            return await anyio.to_thread.run_sync(work, limiter=threads)
        finally:
            limiter.release()

    async def write(self, fn: Callable[[Session], T]) -> T:
        """`fn` in one write transaction (committed when it returns, rolled back on error)."""

        def work() -> T:
            with transaction(self.runtime.sessions) as session:
                return fn(session)

        return await self._run(True, work)

    async def read(self, fn: Callable[[Session], T]) -> T:
        """`fn` in one read transaction, or again as a write when it has to store something."""

        def work() -> list[T]:  # [] when it must run again as a write
            with read_transaction(self.runtime.sessions) as session:
                event.listen(session, "before_flush", _refuse_flush)
                try:
                    result = fn(session)
                except _NeedsWriteError:
                    return []
                touched = _touches(session)
                if touched is None:
                    return []
            self.touches.add(*touched)
            return [result]

        done = await self._run(False, work)
        if not done:
            return await self.write(fn)
        if self.touches.due(self.touch_interval_s) and self._flushing is None:
            self._flushing = asyncio.get_running_loop().create_task(self.flush_touches())
        return done[0]

    async def flush_touches(self) -> None:
        """Write the collected bookkeeping now (a failure keeps it for the next time)."""
        try:
            seen, loads = self.touches.take()
            if not seen and not loads:
                return
            try:
                await self.write(lambda s: write_touches(s, seen, loads))
            except Exception:  # the next flush tries again; a page view must not fail for it
                logger.warning("could not store page-view bookkeeping; will retry", exc_info=True)
                self.touches.put_back(seen, loads)
        finally:
            self._flushing = None

    def flush_touches_now(self) -> None:
        """The same, from a thread with no event loop (at shut-down)."""
        seen, loads = self.touches.take()
        if seen or loads:
            with transaction(self.runtime.sessions) as s:
                write_touches(s, seen, loads)


def participant_lock(token_sha256: str) -> Any:
    """The statement that locks a participant's row for the rest of a write transaction.

    PostgreSQL: two requests of one participant then run one after the other, each reading
    what the one before committed. `FOR NO KEY UPDATE` does not conflict with the key-share
    locks that foreign-key checks take. SQLite's write lock already serialises writers.
    """
    return (
        select(Participant.id)
        .where(Participant.token_sha256 == token_sha256)
        .with_for_update(key_share=True)
    )
