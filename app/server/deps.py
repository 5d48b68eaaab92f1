"""Injected dependencies as `Annotated` aliases: a handler's signature says what it needs.

The participant's routes are `async` and hand their database work to `MeDep` (or `DbDep`),
which runs it in one worker thread in one transaction (see `app.server.runner`): nothing is
held between a dependency and the endpoint, so a burst of requests queues instead of wedging.
A request without a well-formed token is refused before the database, and a token this process
has not seen yet is checked in a read before its first write, so a stranger never takes the
write lock.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from typing import Annotated, Any, Concatenate, ParamSpec, TypeVar

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from app.db.models import Participant
from app.db.session import is_read
from app.server.entry_limit import EntryLimit
from app.server.recent import Recent
from app.server.runner import RequestDatabase
from app.server.runtime import StudyRuntime
from app.study.answers import is_token
from app.study.errors import NotAuthenticatedError
from app.study.flow import StudyContext, authenticate, hash_token

P = ParamSpec("P")
T = TypeVar("T")
_LIMIT_LOCK = threading.Lock()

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


def get_entry_limit(request: Request) -> EntryLimit:
    """The app's limit of new entries per client address, made from its settings on first
    use."""
    state = request.app.state
    with _LIMIT_LOCK:
        limit: EntryLimit | None = getattr(state, "entry_limit", None)
        if limit is None:
            s = state.runtime.settings
            limit = EntryLimit(s.entry_limit_per_address, s.entry_limit_window_seconds)
            state.entry_limit = limit
    return limit


EntryLimitDep = Annotated[EntryLimit, Depends(get_entry_limit)]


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


async def get_db(request: Request) -> Db:
    """Database work without a participant."""
    return Db(request.app.state.database, request.app.state.runtime.context)


DbDep = Annotated[Db, Depends(get_db)]


class KnownParticipants:
    """Participants this process has authenticated, by token hash (every request is still
    authenticated in its own transaction; a token refused there is dropped). Bounded: when
    full it starts again, costing each participant one read."""

    MAX = 200_000

    def __init__(self) -> None:
        self._ids: dict[str, int] = {}

    def get(self, token_sha256: str) -> int | None:
        """The participant's row id, if known here."""
        return self._ids.get(token_sha256)

    def add(self, token_sha256: str, participant_id: int) -> None:
        if len(self._ids) >= self.MAX:
            self._ids = {}
        self._ids[token_sha256] = participant_id

    def discard(self, token_sha256: str) -> None:
        """Forget a token the database no longer knows (replaced by a device change or a
        restart): its requests are strangers' again."""
        self._ids.pop(token_sha256, None)


def overviews(request: Request) -> Recent[Any]:
    """The app's recent dashboard overviews (`app.server.recent`; made on first use)."""
    kept: Recent[Any] | None = getattr(request.app.state, "overviews", None)
    if kept is None:
        kept = request.app.state.overviews = Recent()
    return kept


def known_participants(request: Request) -> KnownParticipants:
    """The app's `KnownParticipants` (made on first use)."""
    known: KnownParticipants | None = getattr(request.app.state, "known_participants", None)
    if known is None:
        known = request.app.state.known_participants = KnownParticipants()
    return known


class Me:
    """Database work for the participant whose token the request carries (only theirs)."""

    def __init__(
        self, request: Request, database: RequestDatabase, context: StudyContext, token: str
    ) -> None:
        self.request = request
        self.database = database
        self.context = context
        self.token = token
        self.token_sha256 = hash_token(token)
        self.known = known_participants(request)

    def _participant(
        self, session: Session, *, lock: bool, submission_id: str | None = None
    ) -> Participant:
        try:
            p = authenticate(
                session, self.context, self.token, lock=lock, submission_id=submission_id
            )
        except NotAuthenticatedError:
            self.known.discard(self.token_sha256)
            raise
        # The error handlers log refusals against the participant.
        self.request.state.participant_id = p.id
        self.known.add(self.token_sha256, p.id)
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
        return await self.answer(None, fn, *args, **kwargs)

    async def answer(
        self,
        submission_id: str | None,
        fn: Callable[Concatenate[Session, StudyContext, Participant, P], T],
        *args: P.args,
        **kwargs: P.kwargs,
    ) -> T:
        """`write`, for an answer with `submission_id` (None: not an answer): its earlier
        submission (a retry's) is read with the participant, in the transaction's first
        statement."""

        def work(s: Session) -> T:
            me = self._participant(s, lock=True, submission_id=submission_id)
            return fn(s, self.context, me, *args, **kwargs)

        if self.known.get(self.token_sha256) is None:
            # An unknown token is refused by a read (401), before any write lock is taken.
            await self.database.read(lambda s: self._participant(s, lock=False))
        return await self.database.write(work)


async def get_me(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Me:
    """The participant's database work (authenticated inside each transaction); 401 at once
    without a token of the right shape. (The study is taken from the app, not through
    `ContextDep`: each sub-dependency costs every participant request its solving.)"""
    token = credentials.credentials if credentials else None
    if token is None or not is_token(token):
        raise NotAuthenticatedError("no participant session: please open the study link again")
    runtime: StudyRuntime = request.app.state.runtime
    return Me(request, request.app.state.database, runtime.context, token)


MeDep = Annotated[Me, Depends(get_me)]


def get_session(request: Request, runtime: RuntimeDep) -> Iterator[Session]:
    """One write transaction for a dashboard request: committed when the handler returns; the
    overviews this process keeps are then computed afresh (they may show what changed)."""
    with runtime.sessions() as session, session.begin():
        yield session
    overviews(request).clear()


# scope="function": the transaction commits (or rolls back) before the response is sent.
SessionDep = Annotated[Session, Depends(get_session, scope="function")]
