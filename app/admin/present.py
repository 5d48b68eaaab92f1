"""Records and results turned into the dashboard's API models."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from urllib.parse import quote

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.admin.views import (
    CheckOut,
    CorrelationOut,
    DemographicsOut,
    DemonstrationOut,
    EstimateOut,
    EventOut,
    ExclusionOut,
    GameOut,
    KruskalOut,
    MeasureOut,
    MeasureResultOut,
    MoveOut,
    PairOut,
    ParticipantDetailOut,
    ParticipantRowOut,
    RatingOut,
    ResultsOut,
    RobotDetailOut,
    RobotSummaryOut,
    ScopeOut,
    StudyOut,
    SummaryOut,
    TrialOut,
    VisitOut,
)
from app.db.models import Participant, Study
from app.results.compute import Results
from app.results.data import (
    DEFAULT_INCLUSION,
    EventRecord,
    ExclusionRecord,
    ParticipantRecord,
)
from app.results.study import RobotMap

VIEWER_URL = "/viewer/index.html"
RECORDINGS_URL = "/recordings"
_ROBOT_PAGES = ("calibration", "estimation", "collaboration", "ratings")


def study_out(session: Session, study: Study, served_id: int) -> StudyOut:
    """A study row with its participant count."""
    n = session.scalar(
        select(func.count()).select_from(Participant).where(Participant.study_id == study.id)
    )
    return StudyOut(
        id=study.id,
        key=study.key,
        title=study.title,
        served=study.id == served_id,
        participants=int(n or 0),
        created_at=study.created_at,
        updated_at=study.updated_at,
    )


def all_studies(session: Session, served_id: int) -> list[StudyOut]:
    """Every study in the database, the served one first."""
    rows = list(session.scalars(select(Study).order_by(Study.id)))
    out = [study_out(session, s, served_id) for s in rows]
    return sorted(out, key=lambda s: (not s.served, -s.id))


def _exclusion(x: ExclusionRecord | None) -> ExclusionOut | None:
    if x is None:
        return None
    return ExclusionOut(reason=x.reason, created_at=x.created_at, revoked_at=x.revoked_at)


def participant_row(p: ParticipantRecord) -> ParticipantRowOut:
    """A participant as a row of the participants table.

    `included` says whether they count in the default results (completed, live, not excluded),
    as the exports' `included` column does, whichever switches the page has on.
    """
    return ParticipantRowOut(
        public_id=p.public_id,
        pool=p.pool,
        platform=p.platform,
        is_bot=p.is_bot,
        external_id=p.external_id,
        state=p.state,
        status=p.status,
        included=DEFAULT_INCLUSION.admits(p),
        exclusion=_exclusion(p.exclusion),
        current_page=p.current_page,
        page_number=min(p.page_index + 1, len(p.page_plan)),
        pages=len(p.page_plan),
        started_at=p.started_at,
        last_seen_at=p.last_seen_at,
        completed_at=p.completed_at,
        seconds_total=p.seconds_total,
        robots=[
            RobotSummaryOut(
                position=r.position,
                robot_id=r.robot_id,
                condition=r.condition,
                iou=r.estimate.iou if r.estimate else None,
                reward=r.game.total_reward if r.game else None,
            )
            for r in p.robots
        ],
    )


def viewer_url(recording: str) -> str:
    """The viewer page playing one recording."""
    return f"{VIEWER_URL}?playbackPath={quote(f'{RECORDINGS_URL}/{recording}', safe='')}"


def participant_detail(
    p: ParticipantRecord,
    events: Sequence[EventRecord],
    maps: Mapping[str, RobotMap],
    likert: Mapping[str, str],
    study_id: int,
) -> ParticipantDetailOut:
    """Everything about one participant."""
    d = p.demographics
    robots = []
    for r in p.robots:
        g = r.game
        reach = {str(o.get("id")): bool(o.get("reachable")) for o in g.layout} if g else {}
        e = r.estimate
        robots.append(
            RobotDetailOut(
                position=r.position,
                robot_id=r.robot_id,
                robot_name=maps[r.robot_id].name if r.robot_id in maps else r.robot_id,
                condition=r.condition,
                sequence_seed=r.sequence_seed,
                estimation_mode=r.estimation_mode,
                estimate_map_url=(
                    f"/api/admin/participants/{p.public_id}/robots/{r.position}/estimate.svg"
                    f"?study={study_id}"
                ),
                demonstrations=[
                    DemonstrationOut(
                        index=x.index,
                        viewer_url=viewer_url(x.recording),
                        recording_url=f"{RECORDINGS_URL}/{x.recording}",
                        duration_s=x.duration_s,
                        plays=len(x.plays),
                        watched_at=x.watched_at,
                    )
                    for x in r.demonstrations
                ],
                estimate=None
                if e is None
                else EstimateOut(
                    mode=e.mode,
                    iou=e.iou,
                    n_selected=e.n_selected,
                    n_strokes=e.n_strokes,
                    selected_points=list(e.selected_points)
                    if e.selected_points is not None
                    else None,
                    created_at=e.created_at,
                ),
                game=None
                if g is None
                else GameOut(
                    total_reward=g.total_reward,
                    n_steps=g.n_steps,
                    started_at=g.started_at,
                    finished_at=g.finished_at,
                    moves=[
                        MoveOut(
                            step=m.step,
                            actor=m.actor,
                            object_id=m.object_id,
                            reachable=reach.get(m.object_id) if m.object_id else None,
                            step_reward=m.step_reward,
                            created_at=m.created_at,
                        )
                        for m in g.moves
                    ],
                ),
                ratings=[
                    RatingOut(item=k, statement=likert.get(k, k), value=v)
                    for k, v in sorted(r.ratings.items())
                ],
                trials=[
                    TrialOut(
                        trial=t.trial,
                        design_id=t.design,
                        seen_designs=list(t.seen_designs),
                        iou=t.iou,
                        n_selected=t.n_selected,
                        created_at=t.created_at,
                        map_url=(
                            f"/api/admin/participants/{p.public_id}/robots/{r.position}"
                            f"/trials/{t.trial}.svg?study={study_id}"
                        ),
                    )
                    for t in r.trials
                ],
                seconds={k: p.seconds_on(f"robot{r.position}.{k}") for k in _ROBOT_PAGES},
            )
        )
    return ParticipantDetailOut(
        participant=participant_row(p),
        user_agent=p.user_agent,
        consented_at=p.consented_at,
        declined_at=p.declined_at,
        completion_code=p.completion_code,
        demographics=None
        if d is None
        else DemographicsOut(
            age=d.age,
            gender=d.gender,
            gender_self_described=d.gender_self_described,
            robotics_experience=d.robotics_experience,
        ),
        checks=[
            CheckOut(
                kind=c.kind,
                attempt=c.attempt,
                answer=c.answer,
                correct=c.correct,
                created_at=c.created_at,
            )
            for c in p.checks
        ],
        visits=[
            VisitOut(
                page_key=v.page_key,
                page_kind=v.page_kind,
                entered_at=v.entered_at,
                submitted_at=v.submitted_at,
                seconds=v.seconds,
                loads=v.loads,
            )
            for v in p.visits
        ],
        events=[
            EventOut(kind=e.kind, page_key=e.page_key, created_at=e.created_at, data=dict(e.data))
            for e in events
        ],
        robots=robots,
        exclusions=[x for x in (_exclusion(x) for x in p.exclusions) if x is not None],
    )


def results_out(results: Results, study: StudyOut, figures: dict[str, str]) -> ResultsOut:
    """The results page's data."""
    return ResultsOut(
        study=study,
        include_pilots=results.inclusion.include_pilots,
        include_excluded=results.inclusion.include_excluded,
        n_participants=results.n_participants,
        conditions=list(results.conditions),
        measures=[
            MeasureOut(key=m.key, label=m.label, description=m.description)
            for m in results.measures
        ],
        scopes=[
            ScopeOut(
                scope=s.scope,
                label=s.label,
                n_by_condition=dict(s.n_by_condition),
                measures=[
                    MeasureResultOut(
                        key=mr.measure.key,
                        by_condition={
                            c: SummaryOut(n=x.n, mean=x.mean, sd=x.sd, se=x.se)
                            for c, x in mr.by_condition.items()
                        },
                        kruskal=KruskalOut(
                            statistic=mr.kruskal.statistic,
                            df=mr.kruskal.df,
                            p=mr.kruskal.p,
                            n=dict(mr.kruskal.n),
                            note=mr.kruskal.note,
                        ),
                        pairs=[
                            PairOut(
                                a=pr.a,
                                b=pr.b,
                                n_a=pr.n_a,
                                n_b=pr.n_b,
                                statistic=pr.statistic,
                                p=pr.p,
                                p_holm=pr.p_holm,
                                note=pr.note,
                            )
                            for pr in mr.pairs
                        ],
                    )
                    for mr in s.measures
                ],
                correlation=CorrelationOut(
                    n=s.correlation.n,
                    r=s.correlation.r,
                    p=s.correlation.p,
                    note=s.correlation.note,
                ),
            )
            for s in results.scopes
        ],
        figures=figures,
    )
