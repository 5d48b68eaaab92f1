"""The kernel's state: which page a participant is on, their visits, advancing, and `once`.

The server alone decides a participant's page: `participants.page_index` into their stored
page plan. A page is left only by a valid submission of that very page (`advance`), so a
reload, the back button or a stale tab always lands on the current page.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError
from sqlalchemy import and_, bindparam, insert, select, update
from sqlalchemy.orm import Session, object_session
from sqlalchemy.orm.attributes import set_committed_value

from app.core.toml_files import format_validation_error
from app.db.direct import Direct
from app.db.models import Assignment, PageVisit, Participant, Submission, table_of, utcnow
from app.db.session import is_read
from app.study.context import StudyContext, log
from app.study.errors import ConflictError, InvalidAnswerError, NotFoundError
from app.study.plan import PageRef, page_ref

A = TypeVar("A", bound=BaseModel)
ENDED = ("declined", "refused_browser", "timed_out")
"""The statuses of a participant who declined, whose browser was refused, or who ran out of
time: each stays on the terminal page of that name."""


def current_page(p: Participant) -> PageRef:
    """The page the participant is on (a terminal page once they declined, were refused or
    timed out)."""
    if p.status in ENDED:
        return PageRef(key=p.status, kind=p.status)
    if p.timed_out_at is not None and p.status == "started":
        return PageRef(key="timed_out", kind="timed_out")
    return page_ref(p.page_plan[p.page_index])


_ASSIGNMENTS = (
    select(Assignment)
    .where(Assignment.participant_id == bindparam("pid"))
    .order_by(Assignment.position)
)


def assignments_of(session: Session, p: Participant) -> list[Assignment]:
    """`p.assignments`, loaded (once per session, as the relationship would) by a statement
    built once: the relationship's lazy load costs several times the query."""
    if "assignments" not in p.__dict__:  # where a loaded attribute is (`unloaded` costs more)
        rows = list(session.scalars(_ASSIGNMENTS, {"pid": p.id}))
        set_committed_value(p, "assignments", rows)
    return p.assignments


def assignment_for(p: Participant, page: PageRef) -> Assignment:
    """The assignment of a per-robot page, or `NotFoundError`."""
    pos = page.robot_position
    session = object_session(p)
    for a in assignments_of(session, p) if session is not None else p.assignments:
        if a.position == pos:
            return a
    raise NotFoundError(f"no robot at position {pos} for this participant")


# The request path's statements are built once: building and keying a statement per call
# costs more than running it. They run on the driver's cursor (`app.db.direct`): the ORM's unit
# of work, and even SQLAlchemy's execution of a Core statement, cost several times the
# statement, and nothing reads these rows back as objects.
_visits = table_of(PageVisit)
_participants = table_of(Participant)
_submissions = table_of(Submission)
_VISIT = Direct(
    select(_visits.c.id, _visits.c.entered_at).where(
        _visits.c.participant_id == bindparam("pid"), _visits.c.page_key == bindparam("key")
    )
)
_INSERT_VISIT = Direct(insert(_visits))
_CLOSE_VISIT = Direct(update(_visits).where(_visits.c.id == bindparam("vid")))
_SET_PAGE_INDEX = Direct(update(_participants).where(_participants.c.id == bindparam("pid")))
"""Each sets the columns its parameters name."""
_SUBMISSION = Direct(
    select(_submissions.c.request_sha256, _submissions.c.response).where(
        _submissions.c.participant_id == bindparam("pid"),
        _submissions.c.client_id == bindparam("cid"),
    )
)
_INSERT_SUBMISSION = Direct(insert(_submissions))
_WITH_SUBMISSION = (
    select(Participant, _submissions.c.request_sha256, _submissions.c.response)
    .outerjoin(
        _submissions,
        and_(
            _submissions.c.participant_id == Participant.id,
            _submissions.c.client_id == bindparam("cid"),
        ),
    )
    .where(Participant.token_sha256 == bindparam("t"))
)
_WITH_SUBMISSION_LOCKED = _WITH_SUBMISSION.with_for_update(of=Participant, key_share=True)
"""The participant by token hash, and their submission `cid` if there is one: an answer's
first statement (`answering`), so `once` need not look the submission up in one more. The lock
is on the participant's row only (`authenticate`'s)."""
_LOOKED_UP = "calibrate_submission"


def answering(
    session: Session, token_sha256: str, client_id: str, *, lock: bool
) -> Participant | None:
    """The participant holding the token (None if nobody does), with their earlier submission
    `client_id` (a retry's) kept in the session for `once`, read in one statement."""
    row = session.execute(
        _WITH_SUBMISSION_LOCKED if lock else _WITH_SUBMISSION, {"t": token_sha256, "cid": client_id}
    ).first()
    if row is None:
        return None
    p: Participant = row[0]
    prior = None if row.request_sha256 is None else (row.request_sha256, row.response)
    session.info[_LOOKED_UP] = (p.id, client_id, prior)
    return p


def advance(session: Session, ctx: StudyContext, p: Participant, visible_ms: int | None) -> None:
    """Close the current page's visit and open the next page's (in a write transaction)."""
    now = utcnow()
    page = current_page(p)
    closed = {"submitted_at": now, "client_visible_ms": visible_ms}
    v = _VISIT.run(session, {"pid": p.id, "key": page.key}).first()
    if v is None:  # never recorded (a participant of an older server): entered now
        _INSERT_VISIT.run(
            session,
            {
                "participant_id": p.id,
                "page_key": page.key,
                "page_kind": page.kind,
                "entered_at": now,
                "loads": 0,
                "seconds_on_page": 0.0,
                **closed,
            },
        )
    else:
        seconds = (now - v.entered_at).total_seconds()
        _CLOSE_VISIT.run(session, {"vid": v.id, "seconds_on_page": seconds, **closed})
    log(session, "page_submitted", study_id=ctx.study_id, participant=p, page_key=page.key)
    index = p.page_index + 1
    nxt = p.page_plan[index]
    _SET_PAGE_INDEX.run(session, {"pid": p.id, "page_index": index})
    set_committed_value(p, "page_index", index)  # stored: the row need not be flushed for it
    _INSERT_VISIT.run(
        session,
        {
            "participant_id": p.id,
            "page_key": nxt,
            "page_kind": page_ref(nxt).kind,
            "entered_at": now,
            "loads": 0,
        },
    )


def parse_answer(model: type[A], data: dict[str, Any]) -> A:
    """A page's answer, or `InvalidAnswerError` naming the field (as `data.<field>`)."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        msg = format_validation_error("answer", exc).replace("field '", "field 'data.")
        raise InvalidAnswerError(msg) from exc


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
    looked_up = session.info.pop(_LOOKED_UP, None)
    if looked_up is not None and looked_up[:2] == (participant.id, client_id):
        prior = looked_up[2]  # read with the participant (`answering`)
    else:
        # Columns, not an ORM object: the lookup runs for every answer and almost always
        # finds none.
        found = _SUBMISSION.run(session, {"pid": participant.id, "cid": client_id}).first()
        prior = None if found is None else (found.request_sha256, found.response)
    if prior is not None:
        if prior[0] != h:
            raise ConflictError(
                "this submission id was already used for a different answer; reload the page"
            )
        return out.model_validate(prior[1])
    result = action()
    row = {
        "participant_id": participant.id,
        "client_id": client_id,
        "endpoint": endpoint,
        "request_sha256": h,
        "status_code": 200,
        "response": result.model_dump(mode="json"),
    }
    if is_read(session):
        session.add(Submission(**row))
    else:
        # to the connection: the session need not flush what the action left pending first
        _INSERT_SUBMISSION.run(session, row)
    return result
