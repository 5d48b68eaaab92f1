"""The participant's path: entry, the server-side page state machine, and every answer.

The server alone decides a participant's page: `participants.page_index` into their stored
page plan. A page is left only by a valid submission of that very page, so a reload, the
back button or a stale tab always lands on the current page, never on one already submitted.
Every function runs inside the caller's transaction; a raised `StudyError` rolls it back, so a
refused submission leaves nothing behind.
"""

from __future__ import annotations

import hashlib
import json
import random
import secrets
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar
from urllib.parse import quote

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ValidationError
from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from app.admin.control import entry_pool
from app.belief.model import iou
from app.db.models import (
    Assignment,
    CheckAnswer,
    Demographics,
    DemonstrationPlay,
    DemonstrationShown,
    Drawing,
    Event,
    Game,
    Move,
    PageVisit,
    Participant,
    Rating,
    Submission,
    utcnow,
)
from app.game.params import GameParams
from app.game.policies import UniformRobot
from app.game.runner import step as game_step
from app.game.state import TableState
from app.planning.designed import designed_order
from app.robots.config import format_validation_error
from app.study.answers import (
    ANSWER_MODELS,
    BrowserCheckAnswer,
    ConsentAnswer,
    DebriefAnswer,
    DemographicsAnswer,
    EntryRequest,
    EstimationAnswer,
    InstructionsAnswer,
    PageSubmission,
    RatingsAnswer,
)
from app.study.assignment import assign
from app.study.config import StudyConfig
from app.study.entry import parse_entry
from app.study.errors import (
    AlreadyTakenError,
    ConflictError,
    InvalidAnswerError,
    NotAuthenticatedError,
    NotFoundError,
    NotReadyError,
    WrongPageError,
)
from app.study.pages import PageRef, page_plan, parse_page_key
from app.study.prepare import PreparedRobot, PreparedStudy
from app.study.views import (
    BrowserCheckContent,
    BrowserRequirements,
    CalibrationContent,
    CollaborationContent,
    CompleteContent,
    DemographicsContent,
    DemonstrationOut,
    EstimationContent,
    GridOut,
    InstructionsContent,
    LikertItemOut,
    MoveOut,
    ObjectOut,
    PageContent,
    PageOut,
    PlayOut,
    QueryPointOut,
    RatingsContent,
    RobotInfo,
    StudyInfo,
    SubmitOut,
    TextContent,
    TrialContent,
)
from app.workspace.mask import decode_mask

A = TypeVar("A", bound=BaseModel)
ATTENTION_KEY = "attention"
MOBILE_MARKERS = ("Mobi", "Android", "iPhone", "iPod", "Windows Phone")


@dataclass(frozen=True)
class StudyContext:
    """What every request of the study needs: the config, the prepared robots, the study row.

    Attributes:
        config: the study file.
        prepared: robots, truths, sequences and recordings.
        study_id: the `studies` row.
        viewer_url: where the viser client page is served.
        recordings_url: the prefix recordings are served under.
        game: the collaboration game's parameters.
        rng: randomness for assignment and game seeds (a system RNG unless a test fixes it).
    """

    config: StudyConfig
    prepared: PreparedStudy
    study_id: int
    viewer_url: str = "/viewer/index.html"
    recordings_url: str = "/recordings"
    game: GameParams = field(default_factory=GameParams)
    rng: random.Random = field(default_factory=random.SystemRandom)


def paragraphs(text: str) -> list[str]:
    """A config text as paragraphs (separated by blank lines, inner newlines joined)."""
    blocks = [" ".join(line.strip() for line in b.splitlines()) for b in text.strip().split("\n\n")]
    return [b.strip() for b in blocks if b.strip()]


def hash_token(token: str) -> str:
    """What is stored of a participant token."""
    return hashlib.sha256(token.encode()).hexdigest()


def log(
    session: Session,
    kind: str,
    *,
    study_id: int | None,
    participant: Participant | None = None,
    page_key: str | None = None,
    **data: Any,
) -> None:
    """Append one event to the log."""
    session.add(
        Event(
            study_id=study_id,
            participant_id=participant.id if participant else None,
            kind=kind,
            page_key=page_key,
            data=data,
        )
    )


def study_info(config: StudyConfig) -> StudyInfo:
    """What anyone may read about the study before entering."""
    t = config.texts
    return StudyInfo(
        id=config.id,
        title=config.title,
        estimated_minutes=config.estimated_minutes,
        platform=config.recruitment.platform,
        welcome=paragraphs(t.welcome),
        preview=paragraphs(t.preview),
        already_taken=paragraphs(t.already_taken),
        browser=BrowserRequirements(
            require_webgl=config.browser.require_webgl,
            allow_phones=config.browser.allow_phones,
        ),
    )


# ----------------------------------------------------------------------------- entry and auth


def enter(
    session: Session, ctx: StudyContext, req: EntryRequest, user_agent: str | None
) -> tuple[Participant, bool]:
    """The participant for an entry link: created, or found again for a retried entry.

    Returns:
        the participant and whether it already existed (same token: a retry or a reload).

    Raises:
        EntryRefusedError: bad platform parameters, an MTurk preview, or no anonymous entry.
        AlreadyTakenError: this platform id has already started the study.
    """
    entry = parse_entry(ctx.config, dict(req.params), bot=req.bot)
    token_hash = hash_token(req.token)
    same = session.scalar(select(Participant).where(Participant.token_sha256 == token_hash))
    if same is not None:
        if same.study_id != ctx.study_id or same.external_id != entry.external_id:
            raise AlreadyTakenError("this browser already holds another participant's session")
        return same, True
    if entry.external_id is not None:
        seen = session.scalar(
            select(Participant.id).where(
                Participant.study_id == ctx.study_id,
                Participant.platform == entry.platform,
                Participant.external_id == entry.external_id,
            )
        )
        if seen is not None:
            raise AlreadyTakenError("you have already started this study; it can be taken once")
    pool = entry_pool(session, ctx.study_id, entry.pool)  # the experimenter's switches
    now = utcnow()
    plan = page_plan(ctx.config)
    p = Participant(
        public_id=secrets.token_hex(16),
        study_id=ctx.study_id,
        token_sha256=token_hash,
        pool=pool,
        platform=entry.platform,
        external_id=entry.external_id,
        platform_study_id=entry.study_id,
        platform_session_id=entry.session_id,
        platform_assignment_id=entry.assignment_id,
        platform_hit_id=entry.hit_id,
        turk_submit_to=entry.turk_submit_to,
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


def authenticate(session: Session, ctx: StudyContext, token: str | None) -> Participant:
    """The participant holding `token`, or `NotAuthenticatedError`."""
    if not token:
        raise NotAuthenticatedError("no participant session: please open the study link again")
    p = session.scalar(select(Participant).where(Participant.token_sha256 == hash_token(token)))
    if p is None or p.study_id != ctx.study_id:
        raise NotAuthenticatedError("unknown participant session: please open the study link again")
    p.last_seen_at = utcnow()
    return p


# ----------------------------------------------------------------------------- idempotency


def _request_hash(endpoint: str, payload: dict[str, Any]) -> str:
    blob = json.dumps({"endpoint": endpoint, "payload": payload}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def once(
    session: Session,
    participant: Participant,
    client_id: str,
    endpoint: str,
    payload: dict[str, Any],
    action: Callable[[], A],
    out: type[A],
) -> A:
    """Run `action` once per client submission id; a retry gets the stored answer.

    Raises:
        ConflictError: the id was already used for a different request.
    """
    h = _request_hash(endpoint, payload)
    prior = session.scalar(
        select(Submission).where(
            Submission.participant_id == participant.id, Submission.client_id == client_id
        )
    )
    if prior is not None:
        if prior.request_sha256 != h:
            raise ConflictError(
                "this submission id was already used for a different answer; reload the page"
            )
        return out.model_validate(prior.response)
    result = action()
    session.add(
        Submission(
            participant_id=participant.id,
            client_id=client_id,
            endpoint=endpoint,
            request_sha256=h,
            status_code=200,
            response=result.model_dump(mode="json"),
        )
    )
    return result


# ----------------------------------------------------------------------------- the state machine


def current_page(p: Participant) -> PageRef:
    """The page the participant is on (a terminal page once they declined or were refused)."""
    if p.status == "declined":
        return PageRef(key="declined", kind="complete")
    if p.status == "refused_browser":
        return PageRef(key="refused_browser", kind="complete")
    return parse_page_key(p.page_plan[p.page_index])


def _assignment(p: Participant, page: PageRef) -> Assignment:
    pos = page.robot_position
    for a in p.assignments:
        if a.position == pos:
            return a
    raise NotFoundError(f"no robot at position {pos} for this participant")


def _visit(session: Session, p: Participant, key: str) -> PageVisit:
    v = session.scalar(
        select(PageVisit).where(PageVisit.participant_id == p.id, PageVisit.page_key == key)
    )
    if v is None:
        v = PageVisit(
            participant_id=p.id, page_key=key, page_kind=parse_page_key(key).kind, loads=0
        )
        session.add(v)
        session.flush()
    return v


def _advance(session: Session, ctx: StudyContext, p: Participant, visible_ms: int | None) -> None:
    now = utcnow()
    page = current_page(p)
    v = _visit(session, p, page.key)
    v.submitted_at = now
    v.seconds_on_page = (now - v.entered_at).total_seconds()
    v.client_visible_ms = visible_ms
    log(session, "page_submitted", study_id=ctx.study_id, participant=p, page_key=page.key)
    p.page_index += 1
    nxt = p.page_plan[p.page_index]
    session.add(
        PageVisit(
            participant_id=p.id,
            page_key=nxt,
            page_kind=parse_page_key(nxt).kind,
            entered_at=now,
            loads=0,
        )
    )


def _parse(model: type[A], data: dict[str, Any]) -> A:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        msg = format_validation_error("answer", exc).replace("field '", "field 'data.")
        raise InvalidAnswerError(msg) from exc


def submit_page(
    session: Session, ctx: StudyContext, p: Participant, key: str, sub: PageSubmission
) -> SubmitOut:
    """Store a page's answer and move on (idempotent by `sub.submission_id`).

    Raises:
        WrongPageError: `key` is not the current page (already submitted, or not reached).
        InvalidAnswerError: the answer does not fit the page.
        NotReadyError: the page cannot be left yet.
    """

    def action() -> SubmitOut:
        page = current_page(p)
        if key != page.key:
            raise WrongPageError(
                f"this page ({key}) is not the current one; you are on {page.key}",
                current_page=page.key,
            )
        if page.key in ("declined", "refused_browser") or page.kind == "complete":
            raise WrongPageError("the study is over for you; there is nothing to submit")
        handler = _HANDLERS[page.kind]
        answer = _parse(ANSWER_MODELS[page.kind], sub.data)
        message = handler(session, ctx, p, page, answer)
        if message is not None:
            return SubmitOut(accepted=True, advanced=False, next_page=page.key, message=message)
        if p.status == "started":
            _advance(session, ctx, p, sub.visible_ms)
        return SubmitOut(accepted=True, advanced=True, next_page=current_page(p).key)

    return once(
        session,
        p,
        sub.submission_id,
        f"page:{key}",
        {"data": sub.data, "visible_ms": sub.visible_ms},
        action,
        SubmitOut,
    )


Handler = Callable[[Session, StudyContext, Participant, PageRef, Any], str | None]
"""Stores a page's answer; returns a message when the page must be shown again."""


def _on_browser_check(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: BrowserCheckAnswer
) -> str | None:
    ua = p.user_agent or ""
    phone = a.is_phone or any(m in ua for m in MOBILE_MARKERS)
    p.browser = a.model_dump(mode="json") | {"phone_by_user_agent": phone}
    reason = None
    if ctx.config.browser.require_webgl and not a.webgl:
        reason = "webgl"
    elif not ctx.config.browser.allow_phones and phone:
        reason = "phone"
    if reason is not None:
        p.status = "refused_browser"
        p.browser = p.browser | {"refused": reason}
        log(session, "browser_refused", study_id=ctx.study_id, participant=p, reason=reason)
    return None


def _on_consent(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: ConsentAnswer
) -> str | None:
    now = utcnow()
    if not a.agree:
        # Only the decline is kept: nothing that describes the person stays behind.
        p.status = "declined"
        p.declined_at = now
        p.user_agent = None
        p.browser = None
        session.execute(delete(PageVisit).where(PageVisit.participant_id == p.id))
        log(session, "consent_declined", study_id=ctx.study_id, participant=p)
        return None
    p.consented_at = now
    made = assign(
        session, ctx.config, p, rng=ctx.rng, now=now, ready_seeds=ctx.prepared.ready_seeds
    )
    session.refresh(p, ["assignments"])
    log(
        session,
        "assigned",
        study_id=ctx.study_id,
        participant=p,
        assignments=[
            {
                "position": x.position,
                "robot": x.robot_id,
                "condition": x.condition,
                "seed": x.sequence_seed,
            }
            for x in made
        ],
    )
    return None


def _on_demographics(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: DemographicsAnswer
) -> str | None:
    session.add(
        Demographics(
            participant_id=p.id,
            age=a.age,
            gender=a.gender,
            gender_self_described=a.gender_self_described,
            robotics_experience=a.robotics_experience,
        )
    )
    return None


def _on_instructions(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: InstructionsAnswer
) -> str | None:
    comp = ctx.config.comprehension
    assert comp is not None  # the config requires one with the instructions page
    if a.choice >= len(comp.options):
        raise InvalidAnswerError(
            f"field 'data.choice': {a.choice} is not an option (0..{len(comp.options) - 1})"
        )
    attempt = 1 + _count(session, CheckAnswer, p.id, "comprehension")
    correct = a.choice == comp.answer
    session.add(
        CheckAnswer(
            participant_id=p.id,
            kind="comprehension",
            page_key=page.key,
            attempt=attempt,
            answer=comp.options[a.choice],
            correct=correct,
        )
    )
    return None if correct else comp.hint


def _count(session: Session, model: type[CheckAnswer], participant_id: int, kind: str) -> int:
    return int(
        session.scalar(
            select(func.count())
            .select_from(model)
            .where(model.participant_id == participant_id, model.kind == kind)
        )
        or 0
    )


def _on_calibration(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: BaseModel
) -> str | None:
    shown = ensure_demonstrations(session, ctx, _assignment(p, page))
    unwatched = [d.index + 1 for d in shown if d.watched_at is None]
    if unwatched:
        raise NotReadyError(
            "please watch every motion to the end first (not yet: "
            + ", ".join(f"motion {i}" for i in unwatched)
            + ")"
        )
    return None


def _on_estimation(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: EstimationAnswer
) -> str | None:
    asg = _assignment(p, page)
    pr = ctx.prepared.robots[asg.robot_id]
    if asg.estimation_mode == "query_points":
        if a.points is None:
            raise InvalidAnswerError("field 'data.points': this page asks for the selected points")
        known = {q.id for q in pr.query_points}
        unknown = sorted(set(a.points) - known)
        if unknown:
            raise InvalidAnswerError(f"field 'data.points': unknown point ids {unknown}")
        if len(set(a.points)) != len(a.points):
            raise InvalidAnswerError("field 'data.points': a point is listed twice")
        chosen = set(a.points)
        truth = [q.reachable for q in pr.query_points]
        picked = [q.id in chosen for q in pr.query_points]
        score = iou(np.array(picked), np.array(truth))
        session.add(
            Drawing(
                assignment_id=asg.id,
                mode="query_points",
                selected_points=sorted(chosen),
                iou=score,
                n_selected=len(chosen),
            )
        )
        return None
    mask = _drawn_mask(pr, a)
    assert a.mask is not None and a.strokes is not None
    session.add(
        Drawing(
            assignment_id=asg.id,
            mode="drawing",
            mask=list(a.mask),
            strokes=[s.model_dump(mode="json") for s in a.strokes],
            iou=iou(mask, pr.truth),
            n_selected=int(mask.sum()),
        )
    )
    return None


def _drawn_mask(pr: PreparedRobot, a: EstimationAnswer) -> npt.NDArray[np.bool_]:
    """The painted cells of a drawing answer, checked against the robot's grid."""
    if a.mask is None or a.strokes is None:
        raise InvalidAnswerError(
            "field 'data.mask': this page asks for the painted mask and strokes"
        )
    try:
        mask = decode_mask(a.mask, pr.robot.grid.shape)
    except ValueError as exc:
        raise InvalidAnswerError(f"field 'data.mask': {exc}") from exc
    x0, x1, y0, y1 = pr.robot.grid.extent
    pad = 0.25 * max(x1 - x0, y1 - y0)
    for k, s in enumerate(a.strokes):
        for x, y in s.points:
            if not (x0 - pad <= x <= x1 + pad and y0 - pad <= y <= y1 + pad):
                raise InvalidAnswerError(
                    f"field 'data.strokes.{k}.points': ({x}, {y}) is far outside the workspace"
                )
    return mask


def _on_trial(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: EstimationAnswer
) -> str | None:
    asg = _assignment(p, page)
    shown = ensure_demonstrations(session, ctx, asg)
    assert page.trial is not None
    demo = shown[page.trial - 1]
    if demo.watched_at is None:
        raise NotReadyError("please watch the motion to the end before you draw")
    mask = _drawn_mask(ctx.prepared.robots[asg.robot_id], a)
    assert a.mask is not None and a.strokes is not None
    seen = shown[: page.trial]
    session.add(
        Drawing(
            assignment_id=asg.id,
            trial=page.trial,
            mode="drawing",
            demonstration_id=demo.id,
            seen=[d.index for d in seen],
            seen_designs=[d.design_id for d in seen],
            mask=list(a.mask),
            strokes=[s.model_dump(mode="json") for s in a.strokes],
            iou=iou(mask, ctx.prepared.robots[asg.robot_id].truth),
            n_selected=int(mask.sum()),
        )
    )
    return None


def _on_collaboration(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: BaseModel
) -> str | None:
    game = ensure_game(session, ctx, _assignment(p, page))
    if game.finished_at is None:
        raise NotReadyError("the table is not clear yet: please take an object")
    return None


def rating_items(ctx: StudyContext, position: int) -> list[LikertItemOut]:
    """The statements on the ratings page of the robot at `position`, attention check included."""
    items = [
        LikertItemOut(key=f"s{i + 1}", text=t) for i, t in enumerate(ctx.config.likert.statements)
    ]
    ac = ctx.config.attention_check
    if ac is not None and ac.robot_position == position:
        items.insert(ac.after_item, LikertItemOut(key=ATTENTION_KEY, text=ac.statement))
    return items


def _on_ratings(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: RatingsAnswer
) -> str | None:
    assert page.robot_position is not None
    items = rating_items(ctx, page.robot_position)
    expected = {i.key for i in items}
    missing = sorted(expected - set(a.ratings))
    extra = sorted(set(a.ratings) - expected)
    if missing or extra:
        parts = ([f"missing {missing}"] if missing else []) + (
            [f"unknown {extra}"] if extra else []
        )
        raise InvalidAnswerError(f"field 'data.ratings': {'; '.join(parts)}")
    asg = _assignment(p, page)
    for item in items:
        value = a.ratings[item.key]
        if item.key == ATTENTION_KEY:
            ac = ctx.config.attention_check
            assert ac is not None
            session.add(
                CheckAnswer(
                    participant_id=p.id,
                    kind="attention",
                    page_key=page.key,
                    attempt=1,
                    answer=str(value),
                    correct=value == ac.expected,
                )
            )
        else:
            session.add(
                Rating(assignment_id=asg.id, item=item.key, statement=item.text, value=value)
            )
    return None


def _on_debrief(
    session: Session, ctx: StudyContext, p: Participant, page: PageRef, a: DebriefAnswer
) -> str | None:
    if a.comments:
        log(session, "comments", study_id=ctx.study_id, participant=p, text=a.comments)
    session.flush()
    missing = missing_answers(session, ctx, p, before=page.key)
    if missing:
        log(session, "completion_blocked", study_id=ctx.study_id, participant=p, missing=missing)
        raise NotReadyError("some of your answers are not stored yet: " + "; ".join(missing))
    now = utcnow()
    p.status = "completed"
    p.completed_at = now
    p.completion_code = ctx.config.recruitment.completion_code or secrets.token_hex(5).upper()
    _advance(session, ctx, p, None)
    p.status = "completed"
    log(session, "completed", study_id=ctx.study_id, participant=p)
    return None


_HANDLERS: dict[str, Handler] = {
    "browser_check": _on_browser_check,
    "consent": _on_consent,
    "demographics": _on_demographics,
    "instructions": _on_instructions,
    "calibration": _on_calibration,
    "estimation": _on_estimation,
    "collaboration": _on_collaboration,
    "ratings": _on_ratings,
    "trial": _on_trial,
    "debrief": _on_debrief,
}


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
    by_position = {a.position: a for a in p.assignments}
    for key in plan:
        page = parse_page_key(key)
        v = visits.get(key)
        if v is None or v.submitted_at is None:
            missing.append(f"{key}: not submitted")
            continue
        if page.kind == "browser_check" and p.browser is None:
            missing.append(f"{key}: browser check")
        elif page.kind == "consent" and p.consented_at is None:
            missing.append(f"{key}: consent")
        elif (
            page.kind == "demographics"
            and session.scalar(select(Demographics.id).where(Demographics.participant_id == p.id))
            is None
        ):
            missing.append(f"{key}: demographics")
        elif (
            page.kind == "instructions"
            and session.scalar(
                select(CheckAnswer.id).where(
                    CheckAnswer.participant_id == p.id,
                    CheckAnswer.kind == "comprehension",
                    CheckAnswer.correct.is_(True),
                )
            )
            is None
        ):
            missing.append(f"{key}: comprehension check")
        elif page.robot_position is not None:
            asg = by_position.get(page.robot_position)
            if asg is None:
                missing.append(f"{key}: assignment")
                continue
            missing += [f"{key}: {m}" for m in _missing_for_robot(session, ctx, p, asg, page)]
    return missing


def _missing_for_robot(
    session: Session, ctx: StudyContext, p: Participant, asg: Assignment, page: PageRef
) -> list[str]:
    if page.kind == "calibration":
        n = ctx.config.design.demonstrations
        shown = session.scalars(
            select(DemonstrationShown).where(DemonstrationShown.assignment_id == asg.id)
        ).all()
        if len(shown) != n or any(d.watched_at is None for d in shown):
            return ["demonstrations watched"]
    elif page.kind == "estimation":
        if (
            session.scalar(
                select(Drawing.id).where(Drawing.assignment_id == asg.id, Drawing.trial.is_(None))
            )
            is None
        ):
            return ["estimate"]
    elif page.kind == "trial":
        drawing = session.scalar(
            select(Drawing.id).where(Drawing.assignment_id == asg.id, Drawing.trial == page.trial)
        )
        if drawing is None:
            return ["drawing"]
    elif page.kind == "collaboration":
        game = session.scalar(select(Game).where(Game.assignment_id == asg.id))
        if game is None or game.finished_at is None:
            return ["game"]
        n_moves = session.scalar(
            select(func.count()).select_from(Move).where(Move.game_id == game.id)
        )
        if n_moves != 2 * game.n_steps:
            return ["game moves"]
    elif page.kind == "ratings":
        assert page.robot_position is not None
        items = rating_items(ctx, page.robot_position)
        n_ratings = session.scalar(
            select(func.count()).select_from(Rating).where(Rating.assignment_id == asg.id)
        )
        if n_ratings != len([i for i in items if i.key != ATTENTION_KEY]):
            return ["ratings"]
        if (
            any(i.key == ATTENTION_KEY for i in items)
            and session.scalar(
                select(CheckAnswer.id).where(
                    CheckAnswer.participant_id == p.id, CheckAnswer.kind == "attention"
                )
            )
            is None
        ):
            return ["attention check"]
    return []


# ----------------------------------------------------------------------------- demonstrations


def ensure_demonstrations(
    session: Session, ctx: StudyContext, asg: Assignment
) -> list[DemonstrationShown]:
    """The demonstrations shown for an assignment, recorded the first time they are needed."""
    shown = list(
        session.scalars(
            select(DemonstrationShown)
            .where(DemonstrationShown.assignment_id == asg.id)
            .order_by(DemonstrationShown.index)
        )
    )
    if shown:
        return shown
    seq = ctx.prepared.robots[asg.robot_id].sequence(asg.condition, asg.sequence_seed)
    if asg.condition == "designed":
        # the participant's own order (and selection) of the designed trajectories
        order = designed_order(len(seq), ctx.config.design.demonstrations, asg.sequence_seed)
        seq = tuple(seq[i] for i in order)
    for k, d in enumerate(seq):
        row = DemonstrationShown(
            assignment_id=asg.id,
            index=k,
            recording=d.recording,
            duration_s=d.duration_s,
            target_x=d.target[0],
            target_y=d.target[1],
            design_id=d.design_id,
            hand_path=[list(xy) for xy in d.hand_path] or None,
        )
        session.add(row)
        shown.append(row)
    session.flush()
    return shown


def _calibration_assignment(p: Participant) -> Assignment:
    page = current_page(p)
    if page.kind not in ("calibration", "trial"):
        raise WrongPageError(
            "demonstrations play only on the calibration page; you are on " + page.key,
            current_page=page.key,
        )
    return _assignment(p, page)


def _demo(session: Session, ctx: StudyContext, p: Participant, index: int) -> DemonstrationShown:
    shown = ensure_demonstrations(session, ctx, _calibration_assignment(p))
    trial = current_page(p).trial
    if trial is not None:
        # a trial page plays its own demonstration only
        if index != trial - 1:
            raise NotFoundError(f"no demonstration {index} on this trial; it shows {trial - 1}")
        return shown[index]
    if not 0 <= index < len(shown):
        raise NotFoundError(f"no demonstration {index}; this robot has 0..{len(shown) - 1}")
    return shown[index]


def start_play(
    session: Session, ctx: StudyContext, p: Participant, index: int, client_id: str
) -> PlayOut:
    """Log the start of a play (the first or a replay) of demonstration `index`."""

    def action() -> PlayOut:
        demo = _demo(session, ctx, p, index)
        trial = current_page(p).trial is not None
        if not trial and index > 0 and _demo(session, ctx, p, index - 1).watched_at is None:
            raise NotReadyError(f"please watch motion {index} to the end first")
        number = 1 + int(
            session.scalar(
                select(func.count())
                .select_from(DemonstrationPlay)
                .where(DemonstrationPlay.demonstration_id == demo.id)
            )
            or 0
        )
        session.add(DemonstrationPlay(demonstration_id=demo.id, number=number))
        log(
            session,
            "play_started",
            study_id=ctx.study_id,
            participant=p,
            page_key=current_page(p).key,
            index=index,
            number=number,
        )
        return PlayOut(
            index=index,
            number=number,
            duration_s=demo.duration_s,
            watched=demo.watched_at is not None,
        )

    return once(session, p, client_id, f"play:{index}", {}, action, PlayOut)


def end_play(
    session: Session, ctx: StudyContext, p: Participant, index: int, number: int, client_id: str
) -> PlayOut:
    """Log that play `number` of demonstration `index` reached its end (server-checked)."""

    def action() -> PlayOut:
        demo = _demo(session, ctx, p, index)
        play = session.scalar(
            select(DemonstrationPlay).where(
                DemonstrationPlay.demonstration_id == demo.id, DemonstrationPlay.number == number
            )
        )
        if play is None:
            raise NotFoundError(f"motion {index + 1} has no play {number}")
        if play.ended_at is not None:
            raise ConflictError(f"play {number} of motion {index + 1} has already ended")
        now = utcnow()
        cal = ctx.config.calibration
        elapsed = (now - play.started_at).total_seconds()
        needed = demo.duration_s * cal.min_watch_fraction - cal.clock_slack_seconds
        if elapsed < needed:
            raise NotReadyError(
                f"motion {index + 1} has not finished playing yet "
                f"({elapsed:.1f} s of {demo.duration_s:.1f} s)"
            )
        play.ended_at = now
        play.watched_to_end = True
        if demo.watched_at is None:
            demo.watched_at = now
        log(
            session,
            "play_ended",
            study_id=ctx.study_id,
            participant=p,
            page_key=current_page(p).key,
            index=index,
            number=number,
            seconds=elapsed,
        )
        return PlayOut(index=index, number=number, duration_s=demo.duration_s, watched=True)

    return once(session, p, client_id, f"play-end:{index}:{number}", {}, action, PlayOut)


# ----------------------------------------------------------------------------- collaboration


def ensure_game(session: Session, ctx: StudyContext, asg: Assignment) -> Game:
    """The assignment's game, set up the first time it is needed."""
    game = session.scalar(select(Game).where(Game.assignment_id == asg.id))
    if game is None:
        pr = ctx.prepared.robots[asg.robot_id]
        game = Game(
            assignment_id=asg.id,
            layout=[
                {"id": o.id, "x": o.x, "y": o.y, "cell": list(o.cell), "reachable": o.reachable}
                for o in pr.objects
            ],
            seed=ctx.rng.randrange(2**31),
        )
        session.add(game)
        session.flush()
    return game


def _actor(actor: str) -> Literal["human", "robot"]:
    return "human" if actor == "human" else "robot"


def _game_moves(session: Session, game: Game) -> list[Move]:
    return list(session.scalars(select(Move).where(Move.game_id == game.id).order_by(Move.id)))


def _move_views(moves: list[Move]) -> list[MoveOut]:
    out: list[MoveOut] = []
    total = 0.0
    for human, robot in zip(moves[::2], moves[1::2], strict=False):
        total += robot.step_reward or 0.0
        out.append(
            MoveOut(
                step=human.step,
                human_object=human.object_id or "",
                robot_object=robot.object_id,
                step_reward=robot.step_reward or 0.0,
                total_reward=total,
                done=False,
            )
        )
    return out


def make_move(
    session: Session, ctx: StudyContext, p: Participant, object_id: str, client_id: str
) -> MoveOut:
    """The participant takes `object_id`; the robot answers by its uniform policy."""

    def action() -> MoveOut:
        page = current_page(p)
        if page.kind != "collaboration":
            raise WrongPageError(
                "objects are taken on the collaboration page; you are on " + page.key,
                current_page=page.key,
            )
        asg = _assignment(p, page)
        pr = ctx.prepared.robots[asg.robot_id]
        game = ensure_game(session, ctx, asg)
        moves = _game_moves(session, game)
        taken = {m.object_id for m in moves if m.object_id}
        by_id = {o.id: o for o in pr.objects}
        if object_id not in by_id:
            raise InvalidAnswerError(
                f"field 'object_id': unknown object {object_id!r}; objects: {sorted(by_id)}"
            )
        if game.finished_at is not None:
            raise ConflictError("the table is already clear")
        if object_id in taken:
            raise ConflictError(f"object {object_id} has already been taken")
        state = TableState(objects=frozenset(o.cell for o in pr.objects if o.id not in taken))
        step_no = game.n_steps + 1
        rng = np.random.default_rng([game.seed, step_no])
        assert pr.layout is not None  # a collaboration page implies a layout (config check)
        res = game_step(pr.layout, state, by_id[object_id].cell, UniformRobot(), rng, ctx.game)
        by_cell = {o.cell: o.id for o in pr.objects}
        robot_obj = by_cell[res.robot] if res.robot is not None else None
        session.add(Move(game_id=game.id, step=step_no, actor="human", object_id=object_id))
        session.add(
            Move(
                game_id=game.id,
                step=step_no,
                actor="robot",
                object_id=robot_obj,
                step_reward=res.reward,
            )
        )
        game.n_steps = step_no
        total = sum((m.step_reward or 0.0) for m in moves) + res.reward
        if res.done:
            game.finished_at = utcnow()
            game.total_reward = total
        log(
            session,
            "move",
            study_id=ctx.study_id,
            participant=p,
            page_key=page.key,
            step=step_no,
            human=object_id,
            robot=robot_obj,
            reward=res.reward,
        )
        return MoveOut(
            step=step_no,
            human_object=object_id,
            robot_object=robot_obj,
            step_reward=res.reward,
            total_reward=total,
            done=res.done,
        )

    return once(session, p, client_id, "move", {"object_id": object_id}, action, MoveOut)


# ----------------------------------------------------------------------------- page views


def _grid(pr: PreparedRobot) -> GridOut:
    g = pr.robot.grid
    return GridOut(origin=g.origin, shape=g.shape, cell_size=g.cell_size, extent=g.extent)


def completion_links(ctx: StudyContext, p: Participant) -> tuple[str | None, str | None]:
    """(redirect URL, MTurk external-submit URL) for a completed participant."""
    code = p.completion_code or ""
    rec = ctx.config.recruitment
    redirect = None
    if rec.redirect_url and p.platform == rec.platform:
        redirect = rec.redirect_url.replace("{code}", quote(code))
    mturk = f"{p.turk_submit_to}/mturk/externalSubmit" if p.turk_submit_to else None
    return redirect, mturk


def view_page(session: Session, ctx: StudyContext, p: Participant) -> PageOut:
    """The participant's current page with everything the browser needs to show it."""
    page = current_page(p)
    cfg = ctx.config
    t = cfg.texts
    plan = p.page_plan
    robot = None
    if page.robot_position is not None:
        asg = _assignment(p, page)
        robot = RobotInfo(
            position=page.robot_position,
            count=len(cfg.robots),
            name=ctx.prepared.robots[asg.robot_id].name,
        )
    if page.key in ("declined", "refused_browser"):
        if page.key == "declined":
            text = t.declined
        else:
            reason = (p.browser or {}).get("refused")
            text = t.refused_browser_webgl if reason == "webgl" else t.refused_browser_phone
        return PageOut(
            key=page.key,
            kind=page.key,
            step=1,
            steps=1,
            robot=None,
            content=TextContent(paragraphs=paragraphs(text)),
        )
    _visit(session, p, page.key).loads += 1
    content = _content(session, ctx, p, page)
    return PageOut(
        key=page.key,
        kind=page.kind,
        step=p.page_index + 1,
        steps=len(plan),
        robot=robot,
        content=content,
    )


def _content(session: Session, ctx: StudyContext, p: Participant, page: PageRef) -> PageContent:
    cfg = ctx.config
    t = cfg.texts
    kind = page.kind
    if kind == "browser_check":
        return BrowserCheckContent(
            paragraphs=paragraphs(t.welcome),
            requirements=BrowserRequirements(
                require_webgl=cfg.browser.require_webgl, allow_phones=cfg.browser.allow_phones
            ),
        )
    if kind == "consent":
        return TextContent(paragraphs=paragraphs(t.consent))
    if kind == "demographics":
        return DemographicsContent()
    if kind == "instructions":
        comp = cfg.comprehension
        assert comp is not None
        return InstructionsContent(
            paragraphs=paragraphs(t.instructions),
            question=comp.question,
            options=list(comp.options),
            attempts=_count(session, CheckAnswer, p.id, "comprehension"),
        )
    if kind == "debrief":
        return TextContent(paragraphs=paragraphs(t.debrief))
    if kind == "complete":
        redirect, mturk = completion_links(ctx, p)
        return CompleteContent(
            paragraphs=paragraphs(t.complete),
            completion_code=p.completion_code or "",
            redirect_url=redirect,
            mturk_submit_url=mturk,
            mturk_assignment_id=p.platform_assignment_id,
        )
    asg = _assignment(p, page)
    pr = ctx.prepared.robots[asg.robot_id]
    if kind == "calibration":
        shown = ensure_demonstrations(session, ctx, asg)
        plays = dict(
            session.execute(
                select(DemonstrationPlay.demonstration_id, func.count())
                .where(DemonstrationPlay.demonstration_id.in_([d.id for d in shown]))
                .group_by(DemonstrationPlay.demonstration_id)
            ).all()
        )
        return CalibrationContent(
            paragraphs=paragraphs(t.calibration),
            viewer_url=ctx.viewer_url,
            min_watch_fraction=cfg.calibration.min_watch_fraction,
            demonstrations=[
                DemonstrationOut(
                    index=d.index,
                    recording_url=f"{ctx.recordings_url}/{d.recording}",
                    duration_s=d.duration_s,
                    plays=int(plays.get(d.id, 0)),
                    watched=d.watched_at is not None,
                )
                for d in shown
            ],
        )
    if kind == "trial":
        assert page.trial is not None and t.trial is not None
        shown = ensure_demonstrations(session, ctx, asg)
        d = shown[page.trial - 1]
        n_plays = session.scalar(
            select(func.count())
            .select_from(DemonstrationPlay)
            .where(DemonstrationPlay.demonstration_id == d.id)
        )
        return TrialContent(
            paragraphs=paragraphs(t.trial),
            draw_paragraphs=paragraphs(t.estimation_drawing),
            trial=page.trial,
            trials=len(shown),
            viewer_url=ctx.viewer_url,
            demonstration=DemonstrationOut(
                index=d.index,
                recording_url=f"{ctx.recordings_url}/{d.recording}",
                duration_s=d.duration_s,
                plays=int(n_plays or 0),
                watched=d.watched_at is not None,
            ),
            min_watch_fraction=cfg.calibration.min_watch_fraction,
            grid=_grid(pr),
            arm=list(pr.arm),
            view_up=pr.view_up,
            brush_radius=1.5 * pr.robot.grid.cell_size,
        )
    if kind == "estimation":
        drawing = asg.estimation_mode == "drawing"
        return EstimationContent(
            paragraphs=paragraphs(t.estimation_drawing if drawing else t.estimation_query_points),
            mode="drawing" if drawing else "query_points",
            grid=_grid(pr),
            arm=list(pr.arm),
            view_up=pr.view_up,
            query_points=[]
            if drawing
            else [QueryPointOut(id=q.id, x=q.x, y=q.y) for q in pr.query_points],
            brush_radius=1.5 * pr.robot.grid.cell_size,
        )
    if kind == "collaboration":
        game = ensure_game(session, ctx, asg)
        moves = _game_moves(session, game)
        taken: dict[str, tuple[str, int]] = {
            m.object_id: (m.actor, m.step) for m in moves if m.object_id is not None
        }
        views = _move_views(moves)
        return CollaborationContent(
            paragraphs=paragraphs(t.collaboration),
            grid=_grid(pr),
            arm=list(pr.arm),
            view_up=pr.view_up,
            objects=[
                ObjectOut(
                    id=o.id,
                    x=o.x,
                    y=o.y,
                    taken_by=_actor(taken[o.id][0]) if o.id in taken else None,
                    taken_at_step=taken[o.id][1] if o.id in taken else None,
                )
                for o in pr.objects
            ],
            moves=views,
            total_reward=views[-1].total_reward if views else 0.0,
            done=game.finished_at is not None,
            reward_per_object=ctx.game.lambda_r,
            cost_per_step=ctx.game.c,
        )
    assert kind == "ratings"
    assert page.robot_position is not None
    return RatingsContent(
        paragraphs=paragraphs(t.ratings),
        items=rating_items(ctx, page.robot_position),
        labels=list(cfg.likert.labels),
    )
