"""The demonstrations an assignment shows, and their plays (timed by the server).

A prepared condition's demonstrations are recorded for the assignment all at once; the
adaptive condition's first is belief's, and each later one is written when its plan is
ready or falls back (`app.preparation.adaptive_jobs`), so an adaptive assignment has fewer rows
until
its calibration page is done.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from sqlalchemy import bindparam, false, func, insert, select, update
from sqlalchemy.orm import Session, defer

from app.core.planning.designed import designed_order
from app.db.direct import Direct
from app.db.models import (
    Assignment,
    DemonstrationPlay,
    DemonstrationShown,
    Participant,
    UTCDateTime,
    table_of,
    utcnow,
)
from app.db.session import is_read
from app.study.actions import PageAction
from app.study.answers import ActionSubmission
from app.study.context import StudyContext, log
from app.study.errors import ConflictError, NotFoundError, NotReadyError, WrongPageError
from app.study.prepared import PreparedDemonstration, PreparedRobot
from app.study.responses import DemonstrationOut, PlayOut
from app.study.state import assignment_for, current_page, once

# Built once (building and keying a statement per call costs more than running it).
_SHOWN = (
    select(DemonstrationShown)
    .where(DemonstrationShown.assignment_id == bindparam("aid"))
    .order_by(DemonstrationShown.index)
    # the hand's path is for the analyses; decoding it cost every play a few ms
    .options(defer(DemonstrationShown.hand_path))
)
_PLAYS_OF = (
    select(DemonstrationPlay.demonstration_id, func.count())
    .where(DemonstrationPlay.demonstration_id.in_(bindparam("dids", expanding=True)))
    .group_by(DemonstrationPlay.demonstration_id)
)
_shown, _plays = table_of(DemonstrationShown), table_of(DemonstrationPlay)
_SHOWN_STATE = (
    select(
        _shown.c.id,
        _shown.c.index,
        _shown.c.recording,
        _shown.c.duration_s,
        _shown.c.watched_at,
        _shown.c.design_id,
    )
    .where(_shown.c.assignment_id == bindparam("aid"))
    .order_by(_shown.c.index)
)
_assignments = table_of(Assignment)
_SHOWN_AT = Direct(
    select(*_SHOWN_STATE.selected_columns)
    .join_from(_shown, _assignments, _assignments.c.id == _shown.c.assignment_id)
    .where(_assignments.c.participant_id == bindparam("pid"))
    .where(_assignments.c.position == bindparam("pos"))
    .order_by(_shown.c.index)
)
"""`_SHOWN_STATE` by participant and robot position: a play needs no assignment objects."""
_INSERT_SHOWN = insert(_shown)
_PLAY = Direct(
    select(_plays.c.id, _plays.c.started_at, _plays.c.ended_at).where(
        _plays.c.demonstration_id == bindparam("did"), _plays.c.number == bindparam("n")
    )
)
_NEXT_NUMBER = (
    select(func.count() + 1).where(_plays.c.demonstration_id == bindparam("did")).scalar_subquery()
)
_INSERT_PLAY = Direct(
    insert(_plays)
    .from_select(
        ["demonstration_id", "number", "started_at", "watched_to_end"],
        select(
            bindparam("did", type_=_plays.c.demonstration_id.type),
            _NEXT_NUMBER,
            bindparam("now", type_=UTCDateTime()),
            false(),
        ),
    )
    .returning(_plays.c.number)
)
"""A play numbered one more than the demonstration's plays so far, in one statement (the
transaction's lock keeps two plays from drawing one number)."""
_END_PLAY = Direct(update(_plays).where(_plays.c.id == bindparam("play_id")))
_WATCHED = Direct(
    update(_shown)
    .where(_shown.c.id == bindparam("did"), _shown.c.watched_at.is_(None))
    .values(watched_at=bindparam("now"))
)
"""Plays are written on the driver's cursor (`app.db.direct`): a play is two small writes,
and the ORM's unit of work cost more than both."""


@dataclass(frozen=True)
class ShownState:
    """What pages and plays need of a demonstration shown: its row's columns but the path."""

    id: int
    index: int
    recording: str
    duration_s: float
    watched_at: dt.datetime | None
    design_id: str | None

    @staticmethod
    def of(d: DemonstrationShown) -> ShownState:
        """The state of a row loaded as an object."""
        return ShownState(d.id, d.index, d.recording, d.duration_s, d.watched_at, d.design_id)


def shown_states(
    session: Session, ctx: StudyContext, asg: Assignment, *, record: bool = True
) -> list[ShownState]:
    """`ensure_demonstrations` as columns (a page view and a play read only these: loading
    the rows as objects costs several times the query); `record=False` only reads."""
    # through the session: rows it holds unflushed (an adaptive plan's) are read too
    rows = session.execute(_SHOWN_STATE, {"aid": asg.id}).all()
    if rows or not record:
        return [ShownState(*r) for r in rows]
    return [ShownState.of(d) for d in ensure_demonstrations(session, ctx, asg)]


def ensure_demonstrations(
    session: Session, ctx: StudyContext, asg: Assignment
) -> list[DemonstrationShown]:
    """The demonstrations shown for an assignment, recorded the first time they are needed."""
    shown = list(session.scalars(_SHOWN, {"aid": asg.id}))
    if shown:
        return shown
    seq = ctx.prepared.robots[asg.robot_id].sequence(asg.condition, asg.sequence_seed)
    if asg.condition == "adaptive":
        seq = seq[:1]  # the others are planned from the participant's estimates
    if asg.condition == "designed":
        # the participant's own order (and selection) of the designed trajectories
        order = designed_order(len(seq), ctx.config.design.demonstrations, asg.sequence_seed)
        seq = tuple(seq[i] for i in order)
    pr = ctx.prepared.robots[asg.robot_id]
    rows = [shown_values(pr, asg.id, k, d, "prepared") for k, d in enumerate(seq)]
    if is_read(session):  # the pending rows make the read run again as a write
        session.add_all(DemonstrationShown(**r) for r in rows)
        session.flush()
    elif rows:
        # one statement for all: the unit of work cost more than the insert of the paths
        session.connection().execute(_INSERT_SHOWN, rows)
    return list(session.scalars(_SHOWN, {"aid": asg.id}))


def shown_values(
    pr: PreparedRobot,
    assignment_id: int,
    index: int,
    d: PreparedDemonstration,
    source: Literal["prepared", "adaptive", "fallback"],
    plan_id: int | None = None,
) -> dict[str, Any]:
    """The columns of demonstration `index` of an assignment, shown as `d`; `plan_id` the
    adaptive plan it shows (or stands in for, as a fallback)."""
    params = pr.planner_params
    return {
        "assignment_id": assignment_id,
        "index": index,
        "recording": d.recording,
        "duration_s": d.duration_s,
        "target_x": d.target[0],
        "target_y": d.target[1],
        "design_id": d.design_id,
        # stored as JSON, its (x, y) pairs as lists: no copy of thousands of points
        "hand_path": list(d.hand_path) or None,
        "planner_params_sha256": params.sha256 if params else None,
        "source": source,
        "adaptive_plan_id": plan_id,
    }


def demonstration_views(
    session: Session,
    ctx: StudyContext,
    shown: Sequence[ShownState],
    coming: Sequence[Literal["planning", "waiting"]] = (),
) -> list[DemonstrationOut]:
    """The demonstrations as a page shows them, with their plays so far, then those still to
    come (the adaptive condition's) in their states."""
    rows = session.execute(_PLAYS_OF, {"dids": [d.id for d in shown]})
    plays = {did: n for did, n in rows}
    out = [
        DemonstrationOut(
            index=d.index,
            recording_url=f"{ctx.recordings_url}/{d.recording}",
            duration_s=d.duration_s,
            plays=int(plays.get(d.id, 0)),
            watched=d.watched_at is not None,
        )
        for d in shown
    ]
    out += [
        DemonstrationOut(
            index=len(shown) + k,
            recording_url=None,
            duration_s=None,
            plays=0,
            watched=False,
            state=state,
        )
        for k, state in enumerate(coming)
    ]
    return out


def _demos(
    session: Session, ctx: StudyContext, p: Participant, index: int
) -> tuple[ShownState, list[ShownState]]:
    """Demonstration `index` of the current page, and every demonstration of the page."""
    page = current_page(p)
    if not ctx.pages[page.kind].takes(START_PLAY):
        raise WrongPageError(
            "demonstrations play only on the calibration page; you are on " + page.key,
            current_page=page.key,
        )
    shown: list[ShownState] = []
    if "assignments" not in p.__dict__ and page.robot_position is not None:
        # one statement instead of loading the assignments first (a page's view recorded the
        # demonstrations; none found: the way below, which records them or refuses)
        found = _SHOWN_AT.run(session, {"pid": p.id, "pos": page.robot_position})
        shown = [ShownState(*r) for r in found]
    if not shown:
        shown = shown_states(session, ctx, assignment_for(p, page))
    if page.trial is not None:
        # a trial page plays its own demonstration only
        if index != page.trial - 1:
            raise NotFoundError(
                f"no demonstration {index} on this trial; it shows {page.trial - 1}"
            )
        return shown[index], shown
    T = ctx.config.design.demonstrations
    if not 0 <= index < T:
        raise NotFoundError(f"no demonstration {index}; this robot has 0..{T - 1}")
    if index >= len(shown):
        # the adaptive condition's: planned once the estimate after the one before is in
        raise NotReadyError(
            f"motion {index + 1} is not ready yet: it is planned from your estimate after "
            f"motion {index}"
        )
    return shown[index], shown


def _log_play(
    session: Session, ctx: StudyContext, p: Participant, kind: str, **data: float
) -> None:
    log(session, kind, study_id=ctx.study_id, participant=p, page_key=current_page(p).key, **data)


def start_play(
    session: Session, ctx: StudyContext, p: Participant, index: int, client_id: str
) -> PlayOut:
    """Log the start of a play (the first or a replay) of demonstration `index`."""

    def action() -> PlayOut:
        demo, shown = _demos(session, ctx, p, index)
        trial = current_page(p).trial is not None
        if not trial and index > 0 and shown[index - 1].watched_at is None:
            raise NotReadyError(f"please watch motion {index} to the end first")
        row = {"did": demo.id, "now": utcnow()}
        number = int(_INSERT_PLAY.run(session, row).scalar_one())
        _log_play(session, ctx, p, "play_started", index=index, number=number)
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
        demo, _ = _demos(session, ctx, p, index)
        play = _PLAY.run(session, {"did": demo.id, "n": number}).first()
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
        _END_PLAY.run(session, {"play_id": play.id, "ended_at": now, "watched_to_end": True})
        if demo.watched_at is None:
            _WATCHED.run(session, {"did": demo.id, "now": now})
        _log_play(session, ctx, p, "play_ended", index=index, number=number, seconds=elapsed)
        return PlayOut(index=index, number=number, duration_s=demo.duration_s, watched=True)

    return once(session, p, client_id, f"play-end:{index}:{number}", {}, action, PlayOut)


def _start(
    session: Session, ctx: StudyContext, p: Participant, body: ActionSubmission, *, index: int
) -> PlayOut:
    return start_play(session, ctx, p, index, body.submission_id)


def _end(
    session: Session,
    ctx: StudyContext,
    p: Participant,
    body: ActionSubmission,
    *,
    index: int,
    number: int,
) -> PlayOut:
    return end_play(session, ctx, p, index, number, body.submission_id)


def _play_action(
    path: str,
    name: str,
    summary: str,
    handler: Callable[..., PlayOut],
    *params: tuple[str, int, int],
) -> PageAction:
    """An action on a play of demonstration `{index}` (below `demonstrations/{index}/`)."""
    return PageAction(
        path=f"demonstrations/{{index}}/{path}",
        name=name,
        summary=summary,
        tag="demonstrations",
        request=ActionSubmission,
        response=PlayOut,
        handler=handler,
        path_params=(("index", 0, 100), *params),
        errors=(401, 404, 409, 422),
    )


START_PLAY = _play_action(
    "plays", "create_play", "A play (first or replay) of demonstration `index` begins.", _start
)
END_PLAY = _play_action(
    "plays/{number}/end",
    "end_demonstration_play",
    "Play `number` of demonstration `index` reached its end (checked against its start).",
    _end,
    ("number", 1, 100_000),
)
PLAYS = (START_PLAY, END_PLAY)
"""The plays of a page's demonstrations: the pages that show demonstrations take them."""
