"""A study's participants read from the database into plain, typed records.

Everything the dashboard, the statistics and the exports use goes through `load_study`, so
they agree on who took part, who dropped out, who is excluded and what each person answered.
A handful of bulk queries, one per table, joined in memory: a study of a few thousand
participants loads in well under a second.
"""

from __future__ import annotations

import datetime as dt
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import (
    Assignment,
    CheckAnswer,
    Demographics,
    DemonstrationPlay,
    DemonstrationShown,
    Estimate,
    Event,
    Exclusion,
    Game,
    Move,
    PageVisit,
    Participant,
    Rating,
    Study,
    TrialDrawing,
    utcnow,
)
from app.errors import CalibrateError
from app.results.study import StudyDesign, design_from_snapshot

State = Literal["started", "completed", "dropped", "declined", "refused_browser", "excluded"]
STATES: tuple[State, ...] = (
    "started",
    "completed",
    "dropped",
    "excluded",
    "declined",
    "refused_browser",
)
"""Every state a participant is shown in, in the overview's order."""


class StudyNotFoundError(CalibrateError):
    """No study with the given id or key; the message lists the studies there are."""


@dataclass(frozen=True)
class Inclusion:
    """Who counts in the results.

    By default: participants who completed the study, are in the live pool (not a pilot or a
    bot) and are not excluded by an experimenter.
    """

    include_pilots: bool = False
    include_excluded: bool = False

    def admits(self, p: ParticipantRecord) -> bool:
        """Whether `p` counts."""
        if p.status != "completed":
            return False
        if p.is_pilot and not self.include_pilots:
            return False
        return not (p.exclusion is not None and not self.include_excluded)


DEFAULT_INCLUSION = Inclusion()
"""Completed, live, not excluded: what the results show unless asked otherwise."""


@dataclass(frozen=True)
class ExclusionRecord:
    """An exclusion decision (in force when `revoked_at` is None)."""

    id: int
    reason: str
    created_at: dt.datetime
    revoked_at: dt.datetime | None


@dataclass(frozen=True)
class VisitRecord:
    """A page of the participant's plan that they reached."""

    page_key: str
    page_kind: str
    entered_at: dt.datetime
    submitted_at: dt.datetime | None
    seconds: float | None
    loads: int
    client_visible_ms: int | None


@dataclass(frozen=True)
class PlayRecord:
    """One playback of a demonstration."""

    number: int
    started_at: dt.datetime
    ended_at: dt.datetime | None
    watched_to_end: bool


@dataclass(frozen=True)
class DemonstrationRecord:
    """A demonstration the participant was shown."""

    index: int
    recording: str
    duration_s: float
    target: tuple[float, float]
    watched_at: dt.datetime | None
    plays: tuple[PlayRecord, ...]


@dataclass(frozen=True)
class EstimateRecord:
    """The participant's estimate of one robot's workspace.

    Attributes:
        mode: query_points or drawing.
        iou: IoU with the truth, computed by the server when it was stored.
        n_selected: points selected, or cells painted.
        selected_points: query point ids (query-point mode).
        mask: one "0"/"1" string per grid row, row 0 first (drawing mode).
        n_strokes: how many strokes were painted or erased (drawing mode).
    """

    id: int
    mode: str
    iou: float
    n_selected: int
    selected_points: tuple[str, ...] | None
    mask: tuple[str, ...] | None
    strokes: tuple[Any, ...] | None
    created_at: dt.datetime

    @property
    def n_strokes(self) -> int | None:
        """How many strokes the drawing took (None in query-point mode)."""
        return None if self.strokes is None else len(self.strokes)


@dataclass(frozen=True)
class TrialRecord:
    """A pre-study drawing, painted after trial `trial` (the trial's own demonstration last).

    Attributes:
        seen: the demonstrations watched by then (`DemonstrationRecord.index`), in order.
        seen_designs: the same as designed-trajectory ids.
    """

    trial: int
    seen: tuple[int, ...]
    seen_designs: tuple[str, ...]
    mask: tuple[str, ...]
    n_strokes: int
    iou: float
    n_selected: int
    created_at: dt.datetime

    @property
    def design(self) -> str | None:
        """The designed trajectory of this trial."""
        return self.seen_designs[-1] if self.seen_designs else None


@dataclass(frozen=True)
class MoveRecord:
    """A move of the collaboration game."""

    step: int
    actor: str
    object_id: str | None
    step_reward: float | None
    created_at: dt.datetime


@dataclass(frozen=True)
class GameRecord:
    """The collaboration game after a robot's estimation."""

    id: int
    layout: tuple[Mapping[str, Any], ...]
    seed: int
    total_reward: float | None
    n_steps: int
    started_at: dt.datetime
    finished_at: dt.datetime | None
    moves: tuple[MoveRecord, ...]


@dataclass(frozen=True)
class RobotRecord:
    """One robot as one participant met it (an assignment) and everything they did with it."""

    assignment_id: int
    position: int
    robot_id: str
    condition: str
    sequence_seed: int
    estimation_mode: str
    demonstrations: tuple[DemonstrationRecord, ...]
    estimate: EstimateRecord | None
    game: GameRecord | None
    ratings: Mapping[str, int]
    trials: tuple[TrialRecord, ...] = ()

    @property
    def replays(self) -> int:
        """Plays beyond the first of each demonstration."""
        return sum(max(0, len(d.plays) - 1) for d in self.demonstrations)


@dataclass(frozen=True)
class CheckRecord:
    """An answer to the comprehension or the attention check."""

    kind: str
    page_key: str
    attempt: int
    answer: str
    correct: bool
    created_at: dt.datetime


@dataclass(frozen=True)
class DemographicsRecord:
    """The short demographics form."""

    age: int
    gender: str
    gender_self_described: str | None
    robotics_experience: str


@dataclass(frozen=True)
class ParticipantRecord:
    """One participant with everything they did.

    `status` is what the study stored (started, declined, refused_browser, completed); `state`
    is what the dashboard shows: an experimenter's exclusion first, then `dropped` for a
    participant who started but has not been seen for the study's cut-off.
    """

    id: int
    public_id: str
    pool: str
    platform: str
    external_id: str | None
    status: str
    page_plan: tuple[str, ...]
    page_index: int
    started_at: dt.datetime
    consented_at: dt.datetime | None
    declined_at: dt.datetime | None
    completed_at: dt.datetime | None
    last_seen_at: dt.datetime
    completion_code: str | None
    user_agent: str | None
    dropped: bool
    exclusion: ExclusionRecord | None
    exclusions: tuple[ExclusionRecord, ...]
    robots: tuple[RobotRecord, ...]
    visits: tuple[VisitRecord, ...]
    checks: tuple[CheckRecord, ...]
    demographics: DemographicsRecord | None

    @property
    def is_pilot(self) -> bool:
        """A pilot or a bot (left out of balance and, by default, of the results)."""
        return self.pool == "pilot"

    @property
    def is_bot(self) -> bool:
        """An automated participant (`python -m app.bots`)."""
        return self.platform == "bot"

    @property
    def state(self) -> State:
        """What the dashboard shows."""
        if self.exclusion is not None:
            return "excluded"
        if self.status == "started":
            return "dropped" if self.dropped else "started"
        if self.status in ("completed", "declined", "refused_browser"):
            return self.status  # type: ignore[return-value]
        return "started"

    @property
    def current_page(self) -> str:
        """The page key the participant is on."""
        if self.status in ("declined", "refused_browser"):
            return self.status
        return self.page_plan[self.page_index] if self.page_plan else ""

    @property
    def seconds_total(self) -> float | None:
        """From entry to completion (s), for completed participants."""
        if self.completed_at is None:
            return None
        return (self.completed_at - self.started_at).total_seconds()

    @property
    def robot_order(self) -> tuple[str, ...]:
        """Robot ids in the order this participant met them."""
        return tuple(r.robot_id for r in sorted(self.robots, key=lambda r: r.position))

    def seconds_on(self, page_key: str) -> float | None:
        """Seconds on one page of the plan (None when not submitted)."""
        for v in self.visits:
            if v.page_key == page_key:
                return v.seconds
        return None


@dataclass(frozen=True)
class StudyData:
    """A study's design and participants, as loaded at `loaded_at`."""

    study_id: int
    design: StudyDesign
    config: Mapping[str, Any]
    participants: tuple[ParticipantRecord, ...]
    loaded_at: dt.datetime
    updated_at: dt.datetime | None = None

    def included(self, inclusion: Inclusion) -> list[ParticipantRecord]:
        """The participants that count under `inclusion`."""
        return [p for p in self.participants if inclusion.admits(p)]

    def participant(self, public_id: str) -> ParticipantRecord | None:
        """One participant by their public id."""
        for p in self.participants:
            if p.public_id == public_id:
                return p
        return None


def find_study(session: Session, study: str | int | None) -> Study:
    """A study by row id or config key; with None, the only study (or the newest one started).

    Raises:
        StudyNotFoundError: no such study (the message lists those there are).
    """
    rows = list(session.scalars(select(Study).order_by(Study.id)))
    if not rows:
        raise StudyNotFoundError("the database holds no study yet (start the server once)")
    if study is None:
        return max(rows, key=lambda s: (s.updated_at, s.id))
    for s in rows:
        if str(s.id) == str(study) or s.key == str(study):
            return s
    known = ", ".join(f"{s.id} ({s.key})" for s in rows)
    raise StudyNotFoundError(f"no study {study!r}; the database holds: {known}")


def _grouped(rows: Sequence[Any], key: str) -> dict[int, list[Any]]:
    out: dict[int, list[Any]] = defaultdict(list)
    for r in rows:
        out[getattr(r, key)].append(r)
    return out


def load_study(
    session: Session,
    study_id: int,
    *,
    now: dt.datetime | None = None,
    public_id: str | None = None,
) -> StudyData:
    """Every participant of a study (or only `public_id`) with all they did.

    Raises:
        StudyNotFoundError: no study with this row id.
    """
    study = session.get(Study, study_id)
    if study is None:
        raise StudyNotFoundError(f"no study with id {study_id}")
    now = now or utcnow()
    design = design_from_snapshot(study.config, f"study {study.key}")
    cutoff = dt.timedelta(minutes=design.cutoff_minutes)

    in_study = Participant.study_id == study_id
    if public_id is not None:
        in_study = in_study & (Participant.public_id == public_id)
    people = list(session.scalars(select(Participant).where(in_study).order_by(Participant.id)))

    def rows(model: Any, *joins: Any) -> list[Any]:
        q = select(model)
        for j in joins:
            q = q.join(j[0], j[1])
        return list(session.scalars(q.where(in_study).order_by(model.id)))

    via_participant = (Participant, Participant.id == Assignment.participant_id)
    assignments = rows(Assignment, via_participant)
    demos = rows(
        DemonstrationShown,
        (Assignment, Assignment.id == DemonstrationShown.assignment_id),
        via_participant,
    )
    plays = rows(
        DemonstrationPlay,
        (DemonstrationShown, DemonstrationShown.id == DemonstrationPlay.demonstration_id),
        (Assignment, Assignment.id == DemonstrationShown.assignment_id),
        via_participant,
    )
    estimates = rows(
        Estimate, (Assignment, Assignment.id == Estimate.assignment_id), via_participant
    )
    games = rows(Game, (Assignment, Assignment.id == Game.assignment_id), via_participant)
    moves = rows(
        Move,
        (Game, Game.id == Move.game_id),
        (Assignment, Assignment.id == Game.assignment_id),
        via_participant,
    )
    ratings = rows(Rating, (Assignment, Assignment.id == Rating.assignment_id), via_participant)
    trials = rows(
        TrialDrawing, (Assignment, Assignment.id == TrialDrawing.assignment_id), via_participant
    )
    visits = rows(PageVisit, (Participant, Participant.id == PageVisit.participant_id))
    checks = rows(CheckAnswer, (Participant, Participant.id == CheckAnswer.participant_id))
    demographics = rows(Demographics, (Participant, Participant.id == Demographics.participant_id))
    exclusions = rows(Exclusion, (Participant, Participant.id == Exclusion.participant_id))

    plays_by = _grouped(plays, "demonstration_id")
    demos_by = _grouped(demos, "assignment_id")
    moves_by = _grouped(moves, "game_id")
    ratings_by = _grouped(ratings, "assignment_id")
    trials_by = _grouped(trials, "assignment_id")
    estimate_by = {e.assignment_id: e for e in estimates}
    game_by = {g.assignment_id: g for g in games}
    assignments_by = _grouped(assignments, "participant_id")
    visits_by = _grouped(visits, "participant_id")
    checks_by = _grouped(checks, "participant_id")
    exclusions_by = _grouped(exclusions, "participant_id")
    demographics_by = {d.participant_id: d for d in demographics}

    def robot(a: Assignment) -> RobotRecord:
        e = estimate_by.get(a.id)
        g = game_by.get(a.id)
        return RobotRecord(
            assignment_id=a.id,
            position=a.position,
            robot_id=a.robot_id,
            condition=a.condition,
            sequence_seed=a.sequence_seed,
            estimation_mode=a.estimation_mode,
            demonstrations=tuple(
                DemonstrationRecord(
                    index=d.index,
                    recording=d.recording,
                    duration_s=d.duration_s,
                    target=(d.target_x, d.target_y),
                    watched_at=d.watched_at,
                    plays=tuple(
                        PlayRecord(
                            number=pl.number,
                            started_at=pl.started_at,
                            ended_at=pl.ended_at,
                            watched_to_end=pl.watched_to_end,
                        )
                        for pl in sorted(plays_by.get(d.id, []), key=lambda x: x.number)
                    ),
                )
                for d in sorted(demos_by.get(a.id, []), key=lambda x: x.index)
            ),
            estimate=None
            if e is None
            else EstimateRecord(
                id=e.id,
                mode=e.mode,
                iou=e.iou,
                n_selected=e.n_selected,
                selected_points=tuple(e.selected_points) if e.selected_points is not None else None,
                mask=tuple(e.mask) if e.mask is not None else None,
                strokes=tuple(e.strokes) if e.strokes is not None else None,
                created_at=e.created_at,
            ),
            game=None
            if g is None
            else GameRecord(
                id=g.id,
                layout=tuple(g.layout),
                seed=g.seed,
                total_reward=g.total_reward,
                n_steps=g.n_steps,
                started_at=g.started_at,
                finished_at=g.finished_at,
                moves=tuple(
                    MoveRecord(
                        step=m.step,
                        actor=m.actor,
                        object_id=m.object_id,
                        step_reward=m.step_reward,
                        created_at=m.created_at,
                    )
                    for m in moves_by.get(g.id, [])
                ),
            ),
            ratings={r.item: r.value for r in ratings_by.get(a.id, [])},
            trials=tuple(
                TrialRecord(
                    trial=t.trial,
                    seen=tuple(int(i) for i in t.seen),
                    seen_designs=tuple(str(d) for d in t.seen_designs if d is not None),
                    mask=tuple(t.mask),
                    n_strokes=len(t.strokes),
                    iou=t.iou,
                    n_selected=t.n_selected,
                    created_at=t.created_at,
                )
                for t in sorted(trials_by.get(a.id, []), key=lambda t: t.trial)
            ),
        )

    def person(p: Participant) -> ParticipantRecord:
        history = tuple(
            ExclusionRecord(
                id=x.id, reason=x.reason, created_at=x.created_at, revoked_at=x.revoked_at
            )
            for x in exclusions_by.get(p.id, [])
        )
        active = [x for x in history if x.revoked_at is None]
        d = demographics_by.get(p.id)
        return ParticipantRecord(
            id=p.id,
            public_id=p.public_id,
            pool=p.pool,
            platform=p.platform,
            external_id=p.external_id,
            status=p.status,
            page_plan=tuple(p.page_plan),
            page_index=p.page_index,
            started_at=p.started_at,
            consented_at=p.consented_at,
            declined_at=p.declined_at,
            completed_at=p.completed_at,
            last_seen_at=p.last_seen_at,
            completion_code=p.completion_code,
            user_agent=p.user_agent,
            dropped=p.status == "started" and p.last_seen_at < now - cutoff,
            exclusion=active[-1] if active else None,
            exclusions=history,
            robots=tuple(
                robot(a) for a in sorted(assignments_by.get(p.id, []), key=lambda a: a.position)
            ),
            visits=tuple(
                VisitRecord(
                    page_key=v.page_key,
                    page_kind=v.page_kind,
                    entered_at=v.entered_at,
                    submitted_at=v.submitted_at,
                    seconds=v.seconds_on_page,
                    loads=v.loads,
                    client_visible_ms=v.client_visible_ms,
                )
                for v in sorted(visits_by.get(p.id, []), key=lambda v: (v.entered_at, v.id))
            ),
            checks=tuple(
                CheckRecord(
                    kind=c.kind,
                    page_key=c.page_key,
                    attempt=c.attempt,
                    answer=c.answer,
                    correct=c.correct,
                    created_at=c.created_at,
                )
                for c in checks_by.get(p.id, [])
            ),
            demographics=None
            if d is None
            else DemographicsRecord(
                age=d.age,
                gender=d.gender,
                gender_self_described=d.gender_self_described,
                robotics_experience=d.robotics_experience,
            ),
        )

    return StudyData(
        study_id=study.id,
        design=design,
        config=study.config,
        participants=tuple(person(p) for p in people),
        loaded_at=now,
        updated_at=study.updated_at,
    )


@dataclass(frozen=True)
class EventRecord:
    """One entry of the append-only event log."""

    id: int
    participant_id: int | None
    kind: str
    page_key: str | None
    data: Mapping[str, Any]
    created_at: dt.datetime


def load_events(
    session: Session, study_id: int, *, participant_id: int | None = None
) -> list[EventRecord]:
    """The study's event log in order (or one participant's part of it)."""
    q = select(Event).where(Event.study_id == study_id)
    if participant_id is not None:
        q = q.where(Event.participant_id == participant_id)
    return [
        EventRecord(
            id=e.id,
            participant_id=e.participant_id,
            kind=e.kind,
            page_key=e.page_key,
            data=dict(e.data or {}),
            created_at=e.created_at,
        )
        for e in session.scalars(q.order_by(Event.id))
    ]
