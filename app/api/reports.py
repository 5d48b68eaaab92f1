"""The dashboard's whole-study reads, computed in a process of their own.

The overview reads every participant of the study with all they did: hundreds of
milliseconds of Python at a launch, and more as the study grows; the results page's figures
also fit their statistics, seconds more. Run in the server process,
that computation holds the interpreter's lock in 5 ms turns, and every participant's request
waits for a turn at each database call it makes: measured at 300 participants at once, one
dashboard refreshing every 5 s raised their p99 from 114 ms to 790 ms. Here it runs in one
spawned process per server process (its imports take a few seconds, so it is started with the
server), which reads the database through its own read-only engine and sends back the result;
the server's thread only waits. A report process that dies is started again for the next
request.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Literal, TypeVar

from sqlalchemy import Engine
from sqlalchemy.orm import Session

from app.children import leave_with_parent
from app.results.compute import Overview, compute_overview, compute_results
from app.results.curves import compute_curves
from app.results.data import Inclusion, StudyData, load_study
from app.results.db import make_read_engine
from app.results.study import robot_names

if TYPE_CHECKING:  # the figures' module imports matplotlib: in the report process, on use
    from app.results.figures import ImageFormat

T = TypeVar("T")
FigureName = Literal["results", "iou-vs-reward", "iou-curve"]
"""The results page's figures drawn from the whole study."""
REPORT_TIMEOUT_S = 300.0
"""Longest a request waits for its report (a study far larger than any crowd launch's)."""

_pool: ProcessPoolExecutor | None = None
_pool_lock = threading.Lock()
_engines: dict[tuple[str, int], Engine] = {}
"""The report process's engines, by database URL and busy timeout (no pool: nothing stays
open between reports)."""


def _noop() -> None:
    """Submitted when the process is started, so it imports everything at once."""


def _report_pool() -> ProcessPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=leave_with_parent,
                initargs=(os.getpid(),),
            )
            _pool.submit(_noop)
        return _pool


def start_reports() -> None:
    """Start this server process's report process now, not at the first report."""
    _report_pool()


def run_report(fn: Callable[..., T], *args: object) -> T:
    """`fn(*args)` in the report process (`fn` a module-level function); blocks the caller.

    Raises:
        TimeoutError: no result within `REPORT_TIMEOUT_S`.
    """
    pool = _report_pool()
    try:
        return pool.submit(fn, *args).result(timeout=REPORT_TIMEOUT_S)
    except BrokenProcessPool:  # the process died (killed, out of memory): once more, afresh
        _forget(pool)
        return _report_pool().submit(fn, *args).result(timeout=REPORT_TIMEOUT_S)


def _forget(pool: ProcessPoolExecutor) -> None:
    global _pool
    with _pool_lock:
        if _pool is pool:
            _pool = None


def _session(database_url: str, busy_timeout_ms: int) -> Session:
    key = (database_url, busy_timeout_ms)
    engine = _engines.get(key)
    if engine is None:
        if len(_engines) >= 8:  # a test run's many databases: keep only the latest
            _engines.pop(next(iter(_engines))).dispose()
        engine = _engines[key] = make_read_engine(database_url, busy_timeout_ms=busy_timeout_ms)
    return Session(engine)


def _study(database_url: str, busy_timeout_ms: int, study_id: int) -> StudyData:
    """Every participant of the study, from one snapshot of the database."""
    with _session(database_url, busy_timeout_ms) as session, session.begin():
        return load_study(session, study_id, hand_paths=False)


def overview_report(
    database_url: str,
    busy_timeout_ms: int,
    config_dir: Path,
    study_id: int,
    inclusion: Inclusion,
    target_per_cell: int | None,
) -> Overview:
    """The study's overview from one snapshot of the database (in the report process), its
    robots named as in their files under `config_dir`."""
    data = _study(database_url, busy_timeout_ms, study_id)
    return compute_overview(data, inclusion, target_per_cell, robot_names(data.design, config_dir))


def figure_report(
    database_url: str,
    busy_timeout_ms: int,
    config_dir: Path,
    study_id: int,
    inclusion: Inclusion,
    name: FigureName,
    fmt: ImageFormat,
) -> bytes:
    """The results page's figure `name` as `fmt` bytes, from one snapshot of the database (in
    the report process: the results fit a mixed model per measure, seconds of Python)."""
    from app.results.figures import correlation_figure, curve_figure, figure_bytes, results_figure

    data = _study(database_url, busy_timeout_ms, study_id)
    names = robot_names(data.design, config_dir)
    if name == "iou-curve":
        return figure_bytes(curve_figure(compute_curves(data, inclusion, names)), fmt)
    results = compute_results(data, inclusion, names)
    fig = results_figure(results) if name == "results" else correlation_figure(results)
    return figure_bytes(fig, fmt)
