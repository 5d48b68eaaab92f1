"""Injected dependencies as `Annotated` aliases: a handler's signature says what it needs.

The participant's routes are `async` and hand their database work to `MeDep` (or `DbDep`),
which runs it in one worker thread in one transaction (see `app.api.database`): nothing is
held between a dependency and the endpoint, so a burst of requests queues instead of wedging.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Annotated, Concatenate, ParamSpec, TypeVar

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from app.api.database import RequestDatabase, participant_lock
from app.db.models import Participant
from app.db.session import is_read
from app.study.flow import StudyContext, authenticate, hash_token
from app.study.runtime import StudyRuntime

P = ParamSpec("P")
T = TypeVar("T")

_bearer = HTTPBearer(auto_error=False, description="The participant token from the entry.")


async def get_runtime(request: Request) -> StudyRuntime:
    """The running study."""
    runtime: StudyRuntime = request.app.state.runtime
    return runtime


RuntimeDep = Annotated[StudyRuntime, Depends(get_runtime)]


async def get_context(runtime: RuntimeDep) -> StudyContext:
    """The study as requests see it."""
    return runtime.context


ContextDep = Annotated[StudyContext, Depends(get_context)]


async def get_database(request: Request) -> RequestDatabase:
    """The app's request database (threads, limiters, bookkeeping)."""
    db: RequestDatabase = request.app.state.database
    return db


class Db:
    """Database work for one request that needs no participant (the entry)."""

    def __init__(self, database: RequestDatabase, context: StudyContext) -> None:
        self.database = database
        self.context = context

    async def write(
        self,
        fn: Callable[Concatenate[Session, StudyContext, P], T],
        *args: P.args,
        **kwargs: P.kwargs,
    ) -> T:
        """`fn(session, context, *args)` in one write transaction."""
        return await self.database.write(lambda s: fn(s, self.context, *args, **kwargs))


async def get_db(request: Request, context: ContextDep) -> Db:
    """Database work without a participant."""
    return Db(request.app.state.database, context)


DbDep = Annotated[Db, Depends(get_db)]


class Me:
    """Database work for the participant whose token the request carries (only theirs)."""

    def __init__(
        self, request: Request, database: RequestDatabase, context: StudyContext, token: str | None
    ) -> None:
        self.request = request
        self.database = database
        self.context = context
        self.token = token

    def _participant(self, session: Session, *, lock: bool) -> Participant:
        if lock and self.token:
            session.execute(participant_lock(hash_token(self.token)))
        p = authenticate(session, self.context, self.token)
        # The error handlers log refusals against the participant.
        self.request.state.participant_id = p.id
        return p

    async def read(
        self,
        fn: Callable[Concatenate[Session, StudyContext, Participant, P], T],
        *args: P.args,
        **kwargs: P.kwargs,
    ) -> T:
        """`fn(session, context, me, *args)` in a read transaction (a write if it must store)."""

        def work(s: Session) -> T:
            me = self._participant(s, lock=not is_read(s))  # run again as a write: lock
            return fn(s, self.context, me, *args, **kwargs)

        return await self.database.read(work)

    async def write(
        self,
        fn: Callable[Concatenate[Session, StudyContext, Participant, P], T],
        *args: P.args,
        **kwargs: P.kwargs,
    ) -> T:
        """`fn(session, context, me, *args)` in one write transaction, the participant locked."""

        def work(s: Session) -> T:
            return fn(s, self.context, self._participant(s, lock=True), *args, **kwargs)

        return await self.database.write(work)


async def get_me(
    request: Request,
    context: ContextDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Me:
    """The participant's database work (authenticated inside each transaction)."""
    token = credentials.credentials if credentials else None
    return Me(request, request.app.state.database, context, token)


MeDep = Annotated[Me, Depends(get_me)]


def get_session(runtime: RuntimeDep) -> Iterator[Session]:
    """One write transaction for a dashboard request: committed when the handler returns."""
    with runtime.sessions() as session, session.begin():
        yield session


# scope="function": the transaction commits (or rolls back) before the response is sent.
SessionDep = Annotated[Session, Depends(get_session, scope="function")]
