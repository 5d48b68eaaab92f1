"""Liveness and readiness: the database answers and the study is prepared."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel
from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError

from app import __version__
from app.api.deps import RuntimeDep
from app.db.migrate import current_revision, head_revision

router = APIRouter(tags=["health"])


class DatabaseHealth(BaseModel):
    """The database's state."""

    ok: bool
    revision: str | None
    head: str | None


class PlannerHealth(BaseModel):
    """What was prepared before the server opened."""

    ok: bool
    cache_dir: str
    robots: list[str]
    sequences: int
    recordings: int


class Health(BaseModel):
    """What `/healthz` reports."""

    status: str
    version: str
    study: str
    database: DatabaseHealth
    planner: PlannerHealth


@router.get("/healthz")
def read_health(*, runtime: RuntimeDep) -> Health:
    """The server is up, its database reachable and migrated, and its study prepared."""
    try:
        with runtime.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        revision = current_revision(runtime.engine)
        db_ok = True
    except SQLAlchemyError:
        revision, db_ok = None, False
    head = head_revision(runtime.settings.database_url)
    prepared = runtime.prepared
    recordings = prepared.n_recordings
    missing = [
        d.recording
        for r in prepared.robots.values()
        for s in r.sequences.values()
        for d in s
        if not (prepared.recordings_dir / d.recording).is_file()
    ]
    planner = PlannerHealth(
        ok=not missing,
        cache_dir=str(runtime.cache_dir),
        robots=list(prepared.robots),
        sequences=sum(len(r.sequences) for r in prepared.robots.values()),
        recordings=recordings,
    )
    ok = db_ok and revision == head and planner.ok
    return Health(
        status="ok" if ok else "degraded",
        version=__version__,
        study=runtime.context.config.id,
        database=DatabaseHealth(ok=db_ok, revision=revision, head=head),
        planner=planner,
    )
