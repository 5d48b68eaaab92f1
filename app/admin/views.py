"""What the dashboard's API sends and accepts: one pydantic model per boundary."""

from __future__ import annotations

import datetime as dt
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LoginIn(_In):
    """The login form."""

    password: str = Field(min_length=1, max_length=512)


class SessionOut(BaseModel):
    """A dashboard session."""

    ok: bool = True
    expires_in_s: float


class LoggedOut(BaseModel):
    """The session is over."""

    ok: bool = True


class ExclusionIn(_In):
    """Why a participant is left out of the results."""

    reason: str = Field(min_length=1, max_length=2000)


class ControlsIn(_In):
    """Switches to change (a missing one is left as it is)."""

    recruitment_open: bool | None = None
    pilot_mode: bool | None = None


class StudyOut(BaseModel):
    """A study in the database."""

    id: int
    key: str
    title: str
    served: bool = Field(description="Whether this server runs it (the live study).")
    participants: int
    created_at: dt.datetime
    updated_at: dt.datetime


class ControlsOut(BaseModel):
    """The switches of the study this server runs, and every study in the database."""

    study: StudyOut
    recruitment_open: bool
    pilot_mode: bool
    updated_at: dt.datetime | None
    studies: list[StudyOut]
    entry_link: str
    bots_command: str


class RobotSummaryOut(BaseModel):
    """One robot of a participant, in the participants table."""

    position: int
    robot_id: str
    condition: str
    iou: float | None
    reward: float | None


class ExclusionOut(BaseModel):
    """An exclusion decision."""

    reason: str
    created_at: dt.datetime
    revoked_at: dt.datetime | None


class ParticipantRowOut(BaseModel):
    """A row of the participants table."""

    public_id: str
    pool: str
    platform: str
    is_bot: bool
    external_id: str | None
    state: str
    status: str
    included: bool
    exclusion: ExclusionOut | None
    current_page: str
    page_number: int
    pages: int
    started_at: dt.datetime
    last_seen_at: dt.datetime
    completed_at: dt.datetime | None
    seconds_total: float | None
    robots: list[RobotSummaryOut]


class VisitOut(BaseModel):
    """A page in a participant's timeline."""

    page_key: str
    page_kind: str
    entered_at: dt.datetime
    submitted_at: dt.datetime | None
    seconds: float | None
    loads: int


class EventOut(BaseModel):
    """An entry of the event log."""

    kind: str
    page_key: str | None
    created_at: dt.datetime
    data: dict[str, object]


class CheckOut(BaseModel):
    """A comprehension or attention-check answer."""

    kind: str
    attempt: int
    answer: str
    correct: bool
    created_at: dt.datetime


class DemographicsOut(BaseModel):
    """The demographics form."""

    age: int
    gender: str
    gender_self_described: str | None
    robotics_experience: str


class DemonstrationOut(BaseModel):
    """A demonstration the participant saw, playable in the viewer."""

    index: int
    viewer_url: str
    recording_url: str
    duration_s: float
    plays: int
    watched_at: dt.datetime | None


class EstimateOut(BaseModel):
    """A participant's estimate."""

    mode: str
    iou: float
    n_selected: int
    n_strokes: int | None
    selected_points: list[str] | None
    created_at: dt.datetime


class MoveOut(BaseModel):
    """A move of the collaboration game."""

    step: int
    actor: str
    object_id: str | None
    reachable: bool | None
    step_reward: float | None
    created_at: dt.datetime


class GameOut(BaseModel):
    """The collaboration game."""

    total_reward: float | None
    n_steps: int
    started_at: dt.datetime
    finished_at: dt.datetime | None
    moves: list[MoveOut]


class RatingOut(BaseModel):
    """A Likert answer."""

    item: str
    statement: str
    value: int


class TrialOut(BaseModel):
    """A pre-study drawing, painted after one trial."""

    trial: int
    design_id: str | None
    seen_designs: list[str]
    iou: float
    n_selected: int
    created_at: dt.datetime
    map_url: str


class RobotDetailOut(BaseModel):
    """Everything a participant did with one robot."""

    position: int
    robot_id: str
    robot_name: str
    condition: str
    sequence_seed: int
    estimation_mode: str
    estimate_map_url: str
    demonstrations: list[DemonstrationOut]
    estimate: EstimateOut | None
    game: GameOut | None
    ratings: list[RatingOut]
    trials: list[TrialOut]
    seconds: dict[str, float | None]


class ParticipantDetailOut(BaseModel):
    """A participant's page."""

    participant: ParticipantRowOut
    user_agent: str | None
    consented_at: dt.datetime | None
    declined_at: dt.datetime | None
    completion_code: str | None
    demographics: DemographicsOut | None
    checks: list[CheckOut]
    visits: list[VisitOut]
    events: list[EventOut]
    robots: list[RobotDetailOut]
    exclusions: list[ExclusionOut]


class CellOut(BaseModel):
    """A robot x condition cell of the overview."""

    robot_id: str
    robot_name: str
    condition: str
    completed: int
    in_progress: int
    excluded: int
    target: int | None


class PageTimeOut(BaseModel):
    """Median seconds on a page."""

    page_key: str
    page_kind: str
    median_seconds: float | None
    n: int


class OverviewOut(BaseModel):
    """The study at a glance."""

    study: StudyOut
    generated_at: dt.datetime
    include_pilots: bool
    recruitment_open: bool
    pilot_mode: bool
    states: dict[str, int]
    by_pool: dict[str, dict[str, int]]
    cells: list[CellOut]
    consented: int
    completed: int
    completion_rate: float | None
    page_times: list[PageTimeOut]
    median_total_seconds: float | None
    recent: list[ParticipantRowOut]


class SummaryOut(BaseModel):
    """Mean, SD, SE and n of a group."""

    n: int
    mean: float | None
    sd: float | None
    se: float | None


class KruskalOut(BaseModel):
    """Kruskal-Wallis H across conditions."""

    statistic: float | None
    df: int
    p: float | None
    n: dict[str, int]
    note: str


class PairOut(BaseModel):
    """Post-hoc Mann-Whitney U of one pair, Holm-corrected."""

    a: str
    b: str
    n_a: int
    n_b: int
    statistic: float | None
    p: float | None
    p_holm: float | None
    note: str


class MeasureResultOut(BaseModel):
    """One measure in one scope."""

    key: str
    by_condition: dict[str, SummaryOut]
    kruskal: KruskalOut
    pairs: list[PairOut]


class CorrelationOut(BaseModel):
    """Pearson r between IoU and reward."""

    n: int
    r: float | None
    p: float | None
    note: str


class ScopeOut(BaseModel):
    """One robot's results, or all robots pooled."""

    scope: str
    label: str
    n_by_condition: dict[str, int]
    measures: list[MeasureResultOut]
    correlation: CorrelationOut


class MeasureOut(BaseModel):
    """A measure's name."""

    key: str
    label: str
    description: str


class ResultsOut(BaseModel):
    """The results page."""

    study: StudyOut
    include_pilots: bool
    include_excluded: bool
    n_participants: int
    conditions: list[str]
    measures: list[MeasureOut]
    scopes: list[ScopeOut]
    figures: dict[str, str]


class HeatmapOut(BaseModel):
    """One robot x condition x step of the drawings page."""

    robot_id: str
    condition: str
    step: int
    mode: str
    n: int
    mean_iou: float | None


class DrawingRobotOut(BaseModel):
    """One robot of the drawings page, with its figure."""

    robot_id: str
    robot_name: str
    mode: str
    figure_url: str
    heatmaps: list[HeatmapOut]


class DrawingsOut(BaseModel):
    """The drawings page."""

    study: StudyOut
    include_pilots: bool
    include_excluded: bool
    robots: list[DrawingRobotOut]


class ExportOut(BaseModel):
    """A download."""

    name: str
    url: str
    description: str
    kind: Literal["csv", "zip", "json"]


class ExportsOut(BaseModel):
    """Every download of a study."""

    study: StudyOut
    exports: list[ExportOut]
