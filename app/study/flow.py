"""The study's kernel: entry, the page state machine, and the completion check.

Every page kind is driven the same way through its `PageType` (`app.study.pages`): the posted
answer is validated by the page's model and stored by the page, then the participant
advances. The server alone decides a participant's page (`app.study.state`); a page is left
only by a valid submission of that very page. Every function runs inside the caller's
transaction; a raised `StudyError` rolls it back, so a refused submission leaves nothing
behind. Demonstration plays and the game's moves live in `app.study.demonstrations` and
`app.study.games`; their public functions are importable from here.
"""

from __future__ import annotations

import logging
import secrets

from sqlalchemy import bindparam, select
from sqlalchemy.orm import Session

from app.db.models import PageVisit, Participant, utcnow
from app.db.session import bookkeeping
from app.results.outcomes import record_outcome
from app.study.answers import PageSubmission
from app.study.context import (
    StudyContext,
    hash_token,
    log,
    paragraphs,
    study_info,
)
from app.study.controls import entry_pool
from app.study.demonstrations import end_play, ensure_demonstrations, start_play
from app.study.ends import time_out
from app.study.entry import PlatformEntry
from app.study.errors import (
    AlreadyTakenError,
    NotAuthenticatedError,
    NotReadyError,
    WrongPageError,
)
from app.study.games import ensure_game, make_move
from app.study.pages.base import PageCall, PageType
from app.study.plan import PageRef, page_plan, page_ref
from app.study.responses import PageOut, RobotInfo, SubmitOut
from app.study.state import (
    advance,
    answering,
    assignment_for,
    assignments_of,
    current_page,
    once,
    parse_answer,
)

logger = logging.getLogger(__name__)

__all__ = [
    "StudyContext",
    "authenticate",
    "current_page",
    "end_play",
    "ensure_demonstrations",
    "ensure_game",
    "enter",
    "hash_token",
    "log",
    "make_move",
    "missing_answers",
    "once",
    "paragraphs",
    "start_play",
    "study_info",
    "submit_page",
    "view_page",
]


# ----------------------------------------------------------------------------- entry and auth


def enter(
    session: Session,
    ctx: StudyContext,
    entry: PlatformEntry,
    token_hash: str,
    user_agent: str | None,
    *,
    same: Participant | None,
) -> tuple[Participant, bool]:
    """The participant for an entry link (`entry`, read by `app.study.arrival.arrive`):
    created, or found again for a retried entry.

    Args:
        same: the participant already holding this token, or None. The caller has looked it
            up, and has sent a known platform id back to its participant (`arrive`); the
            unique platform id refuses two entries racing with one.

    Returns:
        the participant and whether it already existed (same token: a retry or a reload).

    Raises:
        AlreadyTakenError: the token is another participant's.
    """
    if same is not None:
        if same.study_id != ctx.study_id or same.external_id != entry.external_id:
            raise AlreadyTakenError("this browser already holds another participant's session")
        return same, True
    pool = entry_pool(session, ctx.study_id, entry.pool)  # the experimenter's switches
    now = utcnow()
    plan = page_plan(ctx.config)
    p = Participant(
        public_id=secrets.token_hex(16),
        study_id=ctx.study_id,
        token_sha256=token_hash,
        pool=pool,
        **entry.participant_columns(),
        status="started",
        config_sha256=ctx.config.sha256,
        page_plan=plan,
        page_index=0,
        user_agent=(user_agent or "")[:512] or None,
        started_at=now,
        last_seen_at=now,
    )
    session.add(p)
    session.flush()
    session.add(
        PageVisit(participant_id=p.id, page_key=plan[0], page_kind=plan[0], entered_at=now, loads=0)
    )
    log(session, "participant_entered", study_id=ctx.study_id, participant=p, platform=p.platform)
    return p, False


_BY_TOKEN = select(Participant).where(Participant.token_sha256 == bindparam("t"))
_BY_TOKEN_LOCKED = _BY_TOKEN.with_for_update(key_share=True)


def authenticate(
    session: Session,
    ctx: StudyContext,
    token: str | None,
    *,
    lock: bool = False,
    submission_id: str | None = None,
) -> Participant:
    """The participant holding `token`, or `NotAuthenticatedError`; seen now (bookkeeping).

    Args:
        submission_id: the answer's submission id, when the request is an answer: its earlier
            submission is read with the participant (`app.study.state.answering`).
        lock: lock the participant's row for the rest of the transaction (a write). On
            PostgreSQL two requests of one participant then run one after the other, each
            reading what the one before committed; `FOR NO KEY UPDATE` does not conflict with
            the key-share locks that foreign-key checks take. SQLite's write lock already
            serialises writers (no clause is rendered there).
    """
    if not token:
        raise NotAuthenticatedError("no participant session: please open the study link again")
    if submission_id is None:
        p = session.scalar(_BY_TOKEN_LOCKED if lock else _BY_TOKEN, {"t": hash_token(token)})
    else:
        p = answering(session, hash_token(token), submission_id, lock=lock)
    if p is None or p.study_id != ctx.study_id:
        raise NotAuthenticatedError("unknown participant session: please open the study link again")
    bookkeeping(session).seen[p.id] = utcnow()
    time_out(session, ctx, p)
    return p


def _page_type(ctx: StudyContext, page: PageRef) -> PageType:
    kind: PageType = ctx.pages[page.kind]
    return kind


def submit_page(
    session: Session, ctx: StudyContext, p: Participant, key: str, sub: PageSubmission
) -> SubmitOut:
    """Store a page's answer and move on (idempotent by `sub.submission_id`); an answer that
    advanced carries the page the participant is on now (`SubmitOut.page`), unless its
    transaction locked the study (a consent's assignment, done last: `PageCall.last`) or the
    view failed: the caller then views the page in a transaction of its own.

    Raises:
        WrongPageError: `key` is not the current page (already submitted, or not reached).
        InvalidAnswerError: the answer does not fit the page.
        NotReadyError: the page cannot be left yet.
    """
    calls: list[PageCall] = []  # the action's page call (none when a retry finds its answer)

    def action() -> SubmitOut:
        page = current_page(p)
        if key != page.key:
            raise WrongPageError(
                f"this page ({key}) is not the current one; you are on {page.key}",
                current_page=page.key,
            )
        kind = _page_type(ctx, page)
        if kind.terminal or kind.answer is None or kind.store is None:
            raise WrongPageError("the study is over for you; there is nothing to submit")
        call = PageCall(session, ctx, p, page)
        calls.append(call)
        message = kind.store(call, parse_answer(kind.answer, sub.data))
        if message is not None:
            return SubmitOut(accepted=True, advanced=False, next_page=page.key, message=message)
        if kind.completes:
            _complete(call)
        elif p.status == "started":
            advance(session, ctx, p, sub.visible_ms)
        return SubmitOut(accepted=True, advanced=True, next_page=current_page(p).key)

    out = once(
        session,
        p,
        sub.submission_id,
        f"page:{key}",
        {"data": sub.data, "visible_ms": sub.visible_ms},
        action,
        SubmitOut,
    )
    if p.status != "started" or page_ref(key).kind in ctx.pages.rule_pages:
        record_outcome(session, p)  # the exclusion rules, as answers arrive that they read
    locked = calls[0].run_last() if calls else False
    if not out.advanced or locked:
        return out
    # The page after the answer, viewed in the answer's own transaction: the browser needs no
    # second request, and a page whose first view creates rows (its demonstrations, its game)
    # creates them here instead of in a read that must run again as a write. `once` stores the
    # answer without it, so a retried submission is shown the page the participant is on now,
    # however far they have got since.
    # The view runs under a savepoint: if it fails (say a restart dropped a robot from the
    # study file), the answer stays stored and the browser reads its page the usual way.
    try:
        with session.begin_nested():
            page = view_page(session, ctx, p)
    except Exception:
        logger.exception("could not show the page after %s's answer; it is read instead", key)
        return out
    return out.model_copy(update={"page": page})


def _complete(call: PageCall) -> None:
    """Complete the study once every answer before this page is stored."""
    session, ctx, p = call.session, call.ctx, call.participant
    session.flush()
    missing = missing_answers(session, ctx, p, before=call.page.key)
    if missing:
        call.log("completion_blocked", missing=missing)
        raise NotReadyError("some of your answers are not stored yet: " + "; ".join(missing))
    p.status = "completed"
    p.completed_at = utcnow()
    p.completion_code = ctx.config.recruitment.completion_code or secrets.token_hex(5).upper()
    advance(session, ctx, p, None)
    call.log("completed")


def missing_answers(
    session: Session, ctx: StudyContext, p: Participant, *, before: str
) -> list[str]:
    """What is not stored of every page before `before` (empty when everything is)."""
    plan = p.page_plan[: p.page_plan.index(before)]
    missing: list[str] = []
    visits = {
        v.page_key: v
        for v in session.scalars(select(PageVisit).where(PageVisit.participant_id == p.id))
    }
    positions = {a.position for a in assignments_of(session, p)}
    for key in plan:
        page = page_ref(key)
        v = visits.get(key)
        if v is None or v.submitted_at is None:
            missing.append(f"{key}: not submitted")
        elif page.robot_position is not None and page.robot_position not in positions:
            missing.append(f"{key}: assignment")
        else:
            call = PageCall(session, ctx, p, page)
            missing += [f"{key}: {m}" for m in _page_type(ctx, page).missing(call)]
    return missing


def view_page(session: Session, ctx: StudyContext, p: Participant) -> PageOut:
    """The participant's current page with everything the browser needs to show it."""
    page = current_page(p)
    kind = _page_type(ctx, page)
    if kind.terminal:  # the visit is over: not counted as a page's view
        content = kind.content(PageCall(session, ctx, p, page))
        return PageOut(key=page.key, kind=page.kind, step=1, steps=1, robot=None, content=content)
    robot = None
    if page.robot_position is not None:
        robot = RobotInfo(
            position=page.robot_position,
            count=len(ctx.config.robots),
            name=ctx.prepared.robots[assignment_for(p, page).robot_id].name,
        )
    out = PageOut(
        key=page.key,
        kind=page.kind,
        step=p.page_index + 1,
        steps=len(p.page_plan),
        robot=robot,
        content=kind.content(PageCall(session, ctx, p, page)),
    )
    bookkeeping(session).loads[p.id, page.key] += 1  # a view that failed was not seen
    return out
