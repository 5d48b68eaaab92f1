"""Every refusal is a 4xx with a message (`{"detail": ...}`), never a 500 or a traceback."""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import IntegrityError, OperationalError
from starlette.concurrency import run_in_threadpool

from app.db.models import Event
from app.db.session import transaction
from app.study.errors import StudyError

logger = logging.getLogger(__name__)


async def _record_rejection(request: Request, status: int, message: str) -> None:
    """Log a refused request in its own transaction (the request's own was rolled back).

    In a worker thread: waiting for SQLite's lock on the event loop would stall every request,
    including the one holding the lock.
    """
    await run_in_threadpool(_write_rejection, request, status, message)


def _write_rejection(request: Request, status: int, message: str) -> None:
    runtime = getattr(request.app.state, "runtime", None)
    if runtime is None:
        return
    try:
        with transaction(runtime.sessions) as s:
            s.add(
                Event(
                    study_id=runtime.context.study_id,
                    participant_id=getattr(request.state, "participant_id", None),
                    kind="request_rejected",
                    data={
                        "method": request.method,
                        "path": request.url.path,
                        "status": status,
                        "message": message[:1000],
                    },
                )
            )
    except OperationalError:  # the log must never turn a 4xx into a 500
        logger.warning("could not log a rejected request to %s", request.url.path)


def _validation_message(exc: RequestValidationError) -> str:
    lines = []
    for e in exc.errors():
        loc = ".".join(str(p) for p in e.get("loc", ()) if p != "body") or "(body)"
        lines.append(f"field '{loc}': {e.get('msg', 'invalid')}")
    return "\n".join(lines)


async def study_error_handler(request: Request, exc: Exception) -> JSONResponse:
    """A refusal the study raised on purpose."""
    assert isinstance(exc, StudyError)
    if "participant_id" in exc.detail:  # an entry refused for a known participant
        request.state.participant_id = exc.detail["participant_id"]
    await _record_rejection(request, exc.status_code, exc.message)
    body: dict[str, object] = {"detail": exc.message}
    for key in ("current_page", "end"):  # where the participant is; how their visit ends
        if key in exc.detail:
            body[key] = exc.detail[key]
    return JSONResponse(status_code=exc.status_code, content=body)


async def validation_error_handler(request: Request, exc: Exception) -> JSONResponse:
    """A request that does not fit its model (unknown fields, wrong types, out of range)."""
    assert isinstance(exc, RequestValidationError)
    message = _validation_message(exc)
    await _record_rejection(request, 422, message)
    return JSONResponse(status_code=422, content={"detail": message})


async def integrity_error_handler(request: Request, exc: Exception) -> JSONResponse:
    """Two requests raced to store the same thing; the first won."""
    await _record_rejection(request, 409, "conflict")
    return JSONResponse(
        status_code=409,
        content={"detail": "this answer was stored by another request; please reload the page"},
    )


async def operational_error_handler(request: Request, exc: Exception) -> JSONResponse:
    """The database is busy (or briefly unavailable): ask the browser to retry."""
    logger.warning("database unavailable for %s: %s", request.url.path, exc)
    return JSONResponse(
        status_code=503,
        headers={"Retry-After": "2"},
        content={"detail": "the server is busy; your answer was not stored yet, retrying"},
    )


def install_error_handlers(app: FastAPI) -> None:
    """Register every handler above."""
    app.add_exception_handler(StudyError, study_error_handler)
    app.add_exception_handler(RequestValidationError, validation_error_handler)
    app.add_exception_handler(IntegrityError, integrity_error_handler)
    app.add_exception_handler(OperationalError, operational_error_handler)
