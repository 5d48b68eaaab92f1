"""Injected dependencies as `Annotated` aliases: a handler's signature says what it needs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from app.db.models import Participant
from app.study.flow import StudyContext, authenticate
from app.study.runtime import StudyRuntime

_bearer = HTTPBearer(auto_error=False, description="The participant token from the entry.")


def get_runtime(request: Request) -> StudyRuntime:
    """The running study."""
    runtime: StudyRuntime = request.app.state.runtime
    return runtime


RuntimeDep = Annotated[StudyRuntime, Depends(get_runtime)]


def get_context(runtime: RuntimeDep) -> StudyContext:
    """The study as requests see it."""
    return runtime.context


ContextDep = Annotated[StudyContext, Depends(get_context)]


def get_session(runtime: RuntimeDep) -> Iterator[Session]:
    """One transaction per request: committed when the handler returns, rolled back on error."""
    with runtime.sessions() as session, session.begin():
        yield session


# scope="function": the transaction commits (or rolls back) before the response is sent, so a
# browser is told "stored" only once it is, and an error handler never waits on its lock.
SessionDep = Annotated[Session, Depends(get_session, scope="function")]


def get_current_participant(
    request: Request,
    session: SessionDep,
    context: ContextDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Participant:
    """The participant whose token the request carries (only theirs is reachable)."""
    participant = authenticate(session, context, credentials.credentials if credentials else None)
    request.state.participant_id = participant.id
    return participant


CurrentParticipant = Annotated[Participant, Depends(get_current_participant)]
