"""Bringing a study up: migrate the database, load and prepare the study, record it in `studies`.

`build_runtime` does all the slow work (planning, recording) before a server accepts anyone;
the web layer only reads what it built.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import logging
import os
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

import app.core.recordings as viewer_pkg
from app.core.errors import ConfigError
from app.db.migrate import upgrade
from app.db.models import Study, utcnow
from app.db.session import make_engine, make_sessionmaker, transaction
from app.db.studies import study_by_key
from app.preparation.adaptive_jobs import Dispatcher
from app.preparation.prepare import prepare_study
from app.preparation.science import ScienceCheck, checkable
from app.settings import Settings
from app.study.flow import StudyContext, log
from app.study.pages.registry import PAGES
from app.study.prepared import PreparedStudy
from app.study.study_file import StudyConfig, load_study_config, production_problems

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StudyRuntime:
    """A running study: storage and everything prepared for requests.

    Attributes:
        settings: the server's settings.
        engine: the database engine.
        sessions: session factory (each request runs in one transaction).
        context: the study as requests see it.
        cache_dir: where sequences and recordings are cached.
        science: the robots' science check (None when the settings turn it off, or for a
            pre-study).
    """

    settings: Settings
    engine: Engine
    sessions: sessionmaker[Session]
    context: StudyContext
    cache_dir: Path
    science: ScienceCheck | None = None

    @property
    def prepared(self) -> PreparedStudy:
        """The prepared study."""
        return self.context.prepared


def renderer_version(config_dir: Path) -> str:
    """Names the recordings' renderer: viser's version, the viewer's code and its style file."""
    # From the package's metadata: importing viser would slow every server's start
    # (docs/benchmarks.md, "Start-up and imports").
    h = hashlib.sha256(importlib.metadata.version("viser").encode())
    for path in sorted(Path(viewer_pkg.__file__).parent.glob("*.py")):
        h.update(path.read_bytes())
    style = config_dir / "params" / "viewer.toml"
    if style.is_file():
        h.update(style.read_bytes())
    return h.hexdigest()[:16]


def _study_row(sessions: sessionmaker[Session], config: StudyConfig) -> int:
    """The `studies` row for this config (created, or its snapshot updated and logged)."""
    with transaction(sessions) as s:
        row = study_by_key(s, config.id)
        snapshot = config.model_dump(mode="json")
        if row is None:
            row = Study(
                key=config.id, title=config.title, config_sha256=config.sha256, config=snapshot
            )
            s.add(row)
            s.flush()
            log(s, "study_created", study_id=row.id, config_sha256=config.sha256)
        elif row.config_sha256 != config.sha256:
            log(
                s,
                "study_config_changed",
                study_id=row.id,
                old=row.config_sha256,
                new=config.sha256,
            )
            row.config_sha256 = config.sha256
            row.config = snapshot
            row.title = config.title
            row.updated_at = utcnow()
        return row.id


def adaptive_dispatcher(runtime: StudyRuntime) -> Dispatcher | None:
    """The adaptive condition's planner for one server process (not started), or None when
    the study does not list the condition."""
    if "adaptive" not in runtime.context.config.design.conditions:
        return None
    workers = runtime.settings.adaptive_workers or os.cpu_count() or 1
    return Dispatcher(runtime.sessions, runtime.context, workers=workers)


def build_runtime(settings: Settings) -> StudyRuntime:
    """Migrate, load and prepare the configured study (slow the first time: it plans).

    Raises:
        ConfigError: the study file (or a robot it names) is invalid.
    """
    config = load_study_config(settings.study_config_path)
    if settings.is_production:
        problems = production_problems(config)
        if problems:
            where = settings.study_config_path
            raise ConfigError("\n".join(f"{where}: {line} (production)" for line in problems))
    cache_dir = settings.cache_dir
    # The database first: one it cannot open or write stops the start in a second, not after
    # minutes of planning with the random pool's processes left running.
    upgrade(settings.database_url)
    prepared = prepare_study(
        config,
        config_dir=settings.config_dir,
        cache_dir=cache_dir,
        renderer_version=renderer_version(settings.config_dir),
        show_progress=settings.show_progress,
        workers=settings.prepare_workers,
    )
    engine = make_engine(
        settings.database_url,
        busy_timeout_ms=settings.sqlite_busy_timeout_ms,
        pool_size=settings.pool_size,
        max_overflow=settings.db_max_overflow,
        synchronous_commit=settings.db_synchronous_commit,
    )
    sessions = make_sessionmaker(engine)
    study_id = _study_row(sessions, config)
    context = StudyContext(config=config, prepared=prepared, study_id=study_id, registry=PAGES)
    science = None
    if settings.science_check and checkable(config):
        science = ScienceCheck.for_study(
            config,
            {rid: r.robot for rid, r in prepared.robots.items()},
            config_dir=settings.config_dir,
            cache_dir=cache_dir,
        )
        science.start()
    return StudyRuntime(
        settings=settings,
        engine=engine,
        sessions=sessions,
        context=context,
        cache_dir=cache_dir,
        science=science,
    )
