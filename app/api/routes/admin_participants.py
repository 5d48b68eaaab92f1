"""The participants table, a participant's page, exclusions, and estimate maps."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Path, Response
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.admin.control import ExclusionError, exclude, reinclude
from app.admin.present import ParticipantPage, participant_page
from app.admin.views import ExclusionIn
from app.api.admin_deps import (
    NO_STORE,
    ReadSessionDep,
    StudyIdDep,
    read_maps,
    read_study_data,
    reported,
    require_admin,
)
from app.api.deps import RuntimeDep, SessionDep
from app.api.media import answers
from app.api.reports import participants_report
from app.db.models import Participant
from app.results.data import ParticipantRecord, RobotRecord, load_events
from app.results.study import RobotMap
from app.study.runtime import StudyRuntime

router = APIRouter(
    prefix="/api/admin/participants", tags=["admin"], dependencies=[Depends(require_admin)]
)
PublicId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="The public id.")]
Position = Annotated[int, Path(ge=1, le=100)]
Trial = Annotated[int, Path(ge=1, le=100)]
_SVG = "image/svg+xml"
_ERRORS: dict[int | str, dict[str, object]] = {401: {}, 404: {}, 409: {}, 422: {}}


def _find(data_participant: ParticipantRecord | None, public_id: str) -> ParticipantRecord:
    if data_participant is None:
        raise HTTPException(status_code=404, detail=f"no participant {public_id} in this study")
    return data_participant


@router.get("")
def read_participants(*, runtime: RuntimeDep, study_id: StudyIdDep) -> list[ParticipantRecord]:
    """Every participant of the study, newest first (read in the report process,
    `app.api.reports`: it is every participant with all they did)."""
    return reported(runtime, "participants table", participants_report, study_id)


@router.get("/{public_id}", responses=_ERRORS)
def read_participant(
    *,
    session: ReadSessionDep,
    study_id: StudyIdDep,
    runtime: RuntimeDep,
    public_id: PublicId,
) -> ParticipantPage:
    """Everything one participant did, with their timeline and the event log."""
    data = read_study_data(session, study_id, public_id)
    p = _find(data.participant(public_id), public_id)
    maps = read_maps(data.design, runtime)
    events = load_events(session, study_id, participant_id=p.id)
    return participant_page(p, events, maps, study_id)


def _participant_row(session: SessionDep, study_id: int, public_id: str) -> Participant:
    p = session.scalar(
        select(Participant).where(
            Participant.study_id == study_id, Participant.public_id == public_id
        )
    )
    if p is None:
        raise HTTPException(status_code=404, detail=f"no participant {public_id} in this study")
    return p


@router.put("/{public_id}/exclusion", responses=_ERRORS)
def create_exclusion(
    *,
    session: SessionDep,
    study_id: StudyIdDep,
    public_id: PublicId,
    body: ExclusionIn,
) -> ParticipantRecord:
    """Exclude a participant from the results, with a reason (nothing is deleted)."""
    p = _participant_row(session, study_id, public_id)
    try:
        exclude(session, p, body.reason)
    except ExclusionError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from exc
    record = read_study_data(session, study_id, public_id).participant(public_id)
    return _find(record, public_id)


@router.delete("/{public_id}/exclusion", responses=_ERRORS)
def delete_exclusion(
    *, session: SessionDep, study_id: StudyIdDep, public_id: PublicId
) -> ParticipantRecord:
    """Include an excluded participant again (the exclusion stays on record, revoked)."""
    p = _participant_row(session, study_id, public_id)
    try:
        reinclude(session, p)
    except ExclusionError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from exc
    record = read_study_data(session, study_id, public_id).participant(public_id)
    return _find(record, public_id)


def _robot_at(
    session: Session, study_id: int, runtime: StudyRuntime, public_id: str, position: int
) -> tuple[RobotMap, RobotRecord]:
    """The robot a participant met at `position`, with its map; 404 when there is none."""
    data = read_study_data(session, study_id, public_id)
    p = _find(data.participant(public_id), public_id)
    maps = read_maps(data.design, runtime)
    robot = next((r for r in p.robots if r.position == position), None)
    if robot is None or robot.robot_id not in maps:
        raise HTTPException(status_code=404, detail=f"no robot at position {position}")
    return maps[robot.robot_id], robot


@router.get("/{public_id}/robots/{position}/estimate.svg", **answers(_SVG, errors=_ERRORS))
def read_estimate_map(
    *,
    session: ReadSessionDep,
    study_id: StudyIdDep,
    runtime: RuntimeDep,
    public_id: PublicId,
    position: Position,
) -> Response:
    """A participant's estimate of the robot at `position`, over its true workspace."""
    # The figures' module imports matplotlib (about 0.4 s): on first use, not at every
    # server process's start.
    from app.results.figures import estimate_figure, figure_bytes

    truth, robot = _robot_at(session, study_id, runtime, public_id, position)
    svg = figure_bytes(estimate_figure(truth, robot), "svg")
    return Response(svg, media_type=_SVG, headers=NO_STORE)


@router.get("/{public_id}/robots/{position}/trials/{trial}.svg", **answers(_SVG, errors=_ERRORS))
def read_trial_map(
    *,
    session: ReadSessionDep,
    study_id: StudyIdDep,
    runtime: RuntimeDep,
    public_id: PublicId,
    position: Position,
    trial: Trial,
) -> Response:
    """A pre-study drawing, painted after trial `trial`, over the robot's true workspace."""
    truth, robot = _robot_at(session, study_id, runtime, public_id, position)
    if not any(t.trial == trial for t in robot.trials):
        raise HTTPException(status_code=404, detail=f"no drawing after trial {trial}")
    from app.results.figures import estimate_figure, figure_bytes  # on use (matplotlib)

    svg = figure_bytes(estimate_figure(truth, robot, trial=trial), "svg")
    return Response(svg, media_type=_SVG, headers=NO_STORE)
