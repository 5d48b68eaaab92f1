"""Liveness and readiness: the database answers and the study is prepared."""

from __future__ import annotations

import os
import socket
from typing import Literal

from fastapi import APIRouter, Request
from pydantic import BaseModel
from sqlalchemy.exc import SQLAlchemyError

from app import __version__
from app.db.migrate import current_revision, head_revision
from app.server.dashboard_deps import is_admin
from app.server.deps import RuntimeDep
from app.server.refusals import refusals

router = APIRouter(tags=["health"])


class DatabaseHealth(BaseModel):
    """The database's state."""

    ok: bool
    revision: str | None
    head: str | None
    writes: Literal["ok", "refused"] = "ok"
    """`refused` when this server process's last write was refused for good (read-only, out of
    space, no permission); `ok` again once a write commits."""
    write_error: str | None = None
    """Why, when refused."""


class RobotPreparation(BaseModel):
    """One robot's sequences: how many are ready to be assigned, of how many."""

    ready: int
    expected: int
    """What it will have: the study's, less the random seeds that could not be planned."""
    random_ready: int
    skipped: int = 0
    """Random-pool seeds that could not be planned and are left out."""


class SkippedSeed(BaseModel):
    """A random-pool seed that could not be planned, left out of the pool."""

    robot: str
    seed: int
    reason: str
    """The planner's error, its type first."""


class PlannerParamsFile(BaseModel):
    """The planner parameter file a robot's demonstrations were planned with."""

    file: str | None
    """Its path (to a logged-in experimenter only; None for anyone else)."""
    sha256: str


class PlannerHealth(BaseModel):
    """What is prepared, and what is still being prepared behind the running server."""

    ok: bool
    cache_dir: str | None
    """Where the demonstrations are cached (to a logged-in experimenter only; None for anyone
    else: the server's folders are nobody else's business)."""
    robots: list[str]
    sequences: int
    recordings: int
    pool_ready: bool
    """Every sequence of the study that can be planned is ready (the random pool is prepared in
    the background; a seed that cannot be planned is left out, see `skipped`)."""
    preparing_seconds: float | None
    """How long the background preparation took, once done."""
    error: str | None
    """Why the background preparation stopped, if it did."""
    preparation: dict[str, RobotPreparation]
    skipped: list[SkippedSeed] = []
    """The random-pool seeds left out so far: a participant is assigned the others."""
    parameters: dict[str, PlannerParamsFile]
    """Per robot, the planner file (the study's `design.planner_params` or the robot's) and
    its SHA-256, as every demonstration shown records it."""


class Health(BaseModel):
    """What `/healthz` reports."""

    status: str
    version: str
    study: str
    database: DatabaseHealth
    planner: PlannerHealth
    instance: str | None = None
    """The host name and process id of the server process that answered (to a logged-in
    experimenter only): behind a balancer, which of the servers this was."""
    anonymous_refusals: dict[int, int] = {}
    """Requests of no known participant or experimenter this process refused, by HTTP status
    (counted here instead of written to the event log)."""


@router.get("/healthz")
def read_health(*, request: Request, runtime: RuntimeDep) -> Health:
    """The server is up, its database reachable and migrated, and its study prepared enough to
    accept participants (`planner.pool_ready` says whether the random pool is complete).
    Public; the server's paths only with a dashboard login."""
    detail = is_admin(request)
    try:
        # Reading the revision is the database answering (one short read, no write lock: it
        # answers under load).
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
        if not (prepared.recordings_dir / f"{d.recording}.gz").is_file()
    ]
    status = prepared.status()
    preparation = {
        rid: RobotPreparation(
            ready=r.sequences, expected=r.expected, random_ready=r.random_ready, skipped=r.skipped
        )
        for rid, r in status.robots.items()
    }
    planner = PlannerHealth(
        ok=not missing and status.error is None,
        cache_dir=str(runtime.cache_dir) if detail else None,
        robots=list(prepared.robots),
        sequences=sum(len(r.sequences) for r in prepared.robots.values()),
        recordings=recordings,
        pool_ready=status.done and all(r.ready >= r.expected for r in preparation.values()),
        preparing_seconds=status.seconds,
        error=status.error,
        preparation=preparation,
        skipped=[
            SkippedSeed(robot=k.robot_id, seed=k.seed, reason=k.reason) for k in status.skipped
        ],
        parameters={
            rid: PlannerParamsFile(
                file=r.planner_params.file if detail else None, sha256=r.planner_params.sha256
            )
            for rid, r in prepared.robots.items()
            if r.planner_params is not None
        },
    )
    refused = request.app.state.database.writes.refused
    ok = db_ok and revision == head and planner.ok and refused is None
    return Health(
        status="ok" if ok else "degraded",
        version=__version__,
        study=runtime.context.config.id,
        database=DatabaseHealth(
            ok=db_ok,
            revision=revision,
            head=head,
            writes="ok" if refused is None else "refused",
            write_error=refused,
        ),
        planner=planner,
        instance=f"{socket.gethostname()}:{os.getpid()}" if detail else None,
        anonymous_refusals=refusals(request.app).counts(),
    )
