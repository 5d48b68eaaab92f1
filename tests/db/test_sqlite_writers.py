"""Writers of several processes on one SQLite file: they take turns on the file lock beside the
database (`app.db.session._FileLock`), lose nothing, never wedge, and a lock that cannot be had
in time fails the transaction (answered 503 by the web layer) instead of hanging."""

from __future__ import annotations

import fcntl
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import threading
import time
from multiprocessing.synchronize import Event as ProcessEvent
from pathlib import Path

import pytest
from sqlalchemy import text
from sqlalchemy.exc import OperationalError

from app.db.session import make_engine, make_sessionmaker, read_connection, transaction

WRITES = 150
THREADS = 3


def _setup(url: str) -> None:
    engine = make_engine(url)
    with engine.begin() as conn:
        conn.execute(text("CREATE TABLE counter (n INTEGER NOT NULL)"))
        conn.execute(text("INSERT INTO counter VALUES (0)"))
        conn.execute(text("CREATE TABLE rows (n INTEGER PRIMARY KEY, writer TEXT NOT NULL)"))
    engine.dispose()


def _writer(url: str, name: str, start: ProcessEvent) -> None:
    """`THREADS` threads of one process, each `WRITES` read-modify-writes of the counter."""
    engine = make_engine(url, busy_timeout_ms=60_000)
    sessions = make_sessionmaker(engine)
    start.wait()

    def work(t: int) -> None:
        for _ in range(WRITES):
            with transaction(sessions) as s:
                # Read, think, write: two writers interleaving here would store one n twice.
                n = s.execute(text("SELECT n FROM counter")).scalar_one()
                s.execute(text("UPDATE counter SET n = :n"), {"n": n + 1})
                s.execute(text("INSERT INTO rows VALUES (:n, :w)"), {"n": n + 1, "w": f"{name}{t}"})

    threads = [threading.Thread(target=work, args=(t,)) for t in range(THREADS)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    engine.dispose()


def test_two_processes_writing_one_file_lose_nothing_and_never_wedge(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'w.db'}"
    _setup(url)
    ctx = mp.get_context("spawn")  # as uvicorn starts its workers
    start = ctx.Event()
    procs = [ctx.Process(target=_writer, args=(url, name, start)) for name in "ab"]
    for p in procs:
        p.start()
    start.set()
    for p in procs:
        p.join(timeout=300)  # a wedge would hang here; the writes take a second or two
    assert [p.exitcode for p in procs] == [0, 0]
    engine = make_engine(url)
    with engine.connect() as conn:
        total = 2 * THREADS * WRITES
        assert conn.execute(text("SELECT n FROM counter")).scalar_one() == total
        ns = conn.execute(text("SELECT n FROM rows ORDER BY n")).scalars().all()
        assert ns == list(range(1, total + 1))
        q = text("SELECT substr(writer, 1, 1), count(*) FROM rows GROUP BY 1")
        by = {w: k for w, k in conn.execute(q)}
        assert by == {"a": THREADS * WRITES, "b": THREADS * WRITES}
    engine.dispose()


_HOLDER = """
import fcntl, os, sys
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o600)
fcntl.flock(fd, fcntl.LOCK_EX)
print("held", flush=True)
sys.stdin.read()
"""


def _hold(lock_path: Path) -> subprocess.Popen[str]:
    """Another process holding the writer lock until its standard input closes."""
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(lock_path)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout is not None and holder.stdout.readline() == "held\n"
    return holder


def _free_for_others(lock_path: Path) -> bool:
    """Whether a third process could take the writer lock now."""
    fd = os.open(lock_path, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    finally:
        os.close(fd)  # closing frees a lock taken here
    return True


def test_a_held_lock_fails_the_write_in_time_and_is_not_kept_by_who_gave_up(
    tmp_path: Path,
) -> None:
    db = tmp_path / "h.db"
    url = f"sqlite:///{db}"
    _setup(url)
    lock_path = Path(f"{db}-writer.lock")
    engine = make_engine(url, busy_timeout_ms=300)
    sessions = make_sessionmaker(engine)
    holder = _hold(lock_path)
    try:
        with pytest.raises(OperationalError, match="locked"), transaction(sessions) as s:
            s.execute(text("UPDATE counter SET n = n + 1"))
        # Reads never wait for the writer lock.
        with read_connection(engine) as conn:
            assert conn.execute(text("SELECT n FROM counter")).scalar_one() == 0
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
        assert holder.stdout is not None
        holder.stdout.close()
    # The process that gave up still waited in the kernel; what it then got, it gives back.
    deadline = time.monotonic() + 30
    while not _free_for_others(lock_path) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert _free_for_others(lock_path)
    with transaction(sessions) as s:
        s.execute(text("UPDATE counter SET n = n + 1"))
    with engine.connect() as conn:
        assert conn.execute(text("SELECT n FROM counter")).scalar_one() == 1
    engine.dispose()


def test_a_writer_waiting_for_a_killed_holder_goes_on(tmp_path: Path) -> None:
    db = tmp_path / "k.db"
    url = f"sqlite:///{db}"
    _setup(url)
    engine = make_engine(url, busy_timeout_ms=60_000)
    sessions = make_sessionmaker(engine)
    holder = _hold(Path(f"{db}-writer.lock"))
    done = threading.Event()

    def write() -> None:
        with transaction(sessions) as s:
            s.execute(text("UPDATE counter SET n = n + 1"))
        done.set()

    writer = threading.Thread(target=write, daemon=True)
    writer.start()
    assert not done.wait(0.2)  # waiting for the holder
    os.kill(holder.pid, signal.SIGKILL)  # the kernel frees the lock of a dead process
    holder.wait(timeout=30)
    for pipe in (holder.stdin, holder.stdout):
        assert pipe is not None
        pipe.close()
    assert done.wait(30)
    with engine.connect() as conn:
        assert conn.execute(text("SELECT n FROM counter")).scalar_one() == 1
    engine.dispose()
