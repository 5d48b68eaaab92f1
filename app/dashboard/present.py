"""The dashboard's pages as the API sends them: the results' records with the links between
the dashboard's routes.

The records (`app.results.records`, `app.results.compute`) are serialised as they are; a page
type here adds only what a record cannot know: the study the page looks at, the URLs of
figures, maps and recordings, and the robots' names from their files. A page that extends a
record inherits its fields, so nothing is copied field by field.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal, TypeVar
from urllib.parse import quote, urlencode

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.core.simulated_human.science import ConditionFigures
from app.db.models import Participant, Study
from app.preparation.science import RobotScience
from app.results.compute import Heatmap, Overview, Results
from app.results.curves import IouCurves
from app.results.plans import PlanSummaries
from app.results.power import PowerSummary
from app.results.records import (
    DemographicsRecord,
    EventRecord,
    ExclusionRecord,
    Hidden,
    Inclusion,
    ParticipantRecord,
    RobotRecord,
    UnderInclusion,
    VisitRecord,
    record,
)
from app.results.rules import CheckRecord
from app.study.controls import Controls
from app.study.duration import DurationEstimate
from app.study.prepared import PreparedStudy

VIEWER_URL = "/viewer/index.html"
RECORDINGS_URL = "/recordings"
ADMIN_API = "/api/admin"
Base = TypeVar("Base")
Page = TypeVar("Page")


def extend(page: type[Page], base: object, **extra: Any) -> Page:
    """A page type that extends a record's dataclass, from the record and the page's fields."""
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}  # type: ignore[arg-type]
    return page(**fields, **extra)


@dataclass(frozen=True)
class StudyInfo:
    """A study in the database (`served`: whether this server runs it, the live study)."""

    id: int
    key: str
    title: str
    served: bool
    participants: int
    created_at: dt.datetime
    updated_at: dt.datetime


def study_info(session: Session, study: Study, served_id: int) -> StudyInfo:
    """A study row with its participant count."""
    n = session.scalar(
        select(func.count()).select_from(Participant).where(Participant.study_id == study.id)
    )
    return StudyInfo(
        id=study.id,
        key=study.key,
        title=study.title,
        served=study.id == served_id,
        participants=int(n or 0),
        created_at=study.created_at,
        updated_at=study.updated_at,
    )


def all_studies(session: Session, served_id: int) -> list[StudyInfo]:
    """Every study in the database, the served one first."""
    rows = list(session.scalars(select(Study).order_by(Study.id)))
    out = [study_info(session, s, served_id) for s in rows]
    return sorted(out, key=lambda s: (not s.served, -s.id))


# ----------------------------------------------------------------------------- links


def query(study_id: int, inclusion: Inclusion | None = None) -> str:
    """The query string naming the study viewed and the inclusion switches that are on."""
    q: dict[str, str] = {"study": str(study_id)}
    if inclusion is not None and inclusion.include_pilots:
        q["include_pilots"] = "true"
    if inclusion is not None and inclusion.include_excluded:
        q["include_excluded"] = "true"
    if inclusion is not None and inclusion.include_rule_excluded:
        q["include_rule_excluded"] = "true"
    return urlencode(q)


def viewer_url(recording: str) -> str:
    """The viewer page playing one recording."""
    return f"{VIEWER_URL}?playbackPath={quote(f'{RECORDINGS_URL}/{recording}', safe='')}"


def robot_with_links(
    robot: RobotRecord, public_id: str, study_id: int, names: Mapping[str, str]
) -> RobotRecord:
    """A participant's robot with its name, its map's URL, and its recordings' and drawings'."""
    base = f"{ADMIN_API}/participants/{public_id}/robots/{robot.position}"
    q = query(study_id)
    return dataclasses.replace(
        robot,
        robot_name=names.get(robot.robot_id, robot.robot_id),
        estimate_map_url=f"{base}/estimate.svg?{q}",
        demonstrations=tuple(
            dataclasses.replace(
                d,
                viewer_url=viewer_url(d.recording),
                recording_url=f"{RECORDINGS_URL}/{d.recording}",
            )
            for d in robot.demonstrations
        ),
        trials=tuple(
            dataclasses.replace(t, map_url=f"{base}/trials/{t.trial}.svg?{q}") for t in robot.trials
        ),
    )


# ----------------------------------------------------------------------------- pages


@dataclass(frozen=True)
class ParticipantPage:
    """A participant's page: their row of the participants table, then all they did."""

    participant: ParticipantRecord
    user_agent: str | None
    consented_at: dt.datetime | None
    declined_at: dt.datetime | None
    completion_code: str | None
    demographics: DemographicsRecord | None
    checks: tuple[CheckRecord, ...]
    visits: tuple[VisitRecord, ...]
    events: tuple[EventRecord, ...]
    robots: tuple[RobotRecord, ...]
    exclusions: tuple[ExclusionRecord, ...]


def participant_page(
    p: ParticipantRecord,
    events: Sequence[EventRecord],
    names: Mapping[str, str],
    study_id: int,
) -> ParticipantPage:
    """Everything about one participant, with the links of their robots (the page's other
    fields are the record's of the same name)."""
    return record(
        ParticipantPage,
        p,
        participant=p,
        events=tuple(events),
        robots=tuple(robot_with_links(r, p.public_id, study_id, names) for r in p.robots),
    )


@dataclass(frozen=True)
class PlannerParamsInfo:
    """The planner parameter file a robot of the live study was planned with."""

    robot_id: str
    robot_name: str
    file: str
    sha256: str


@dataclass(frozen=True)
class RobotPreparation:
    """How many of a robot's sequences are ready to assign (the rest are being prepared)."""

    robot_id: str
    robot_name: str
    ready: int
    expected: int
    random_ready: int
    random_expected: int
    """The pool's seeds less those left out (`random_skipped`)."""
    random_skipped: int = 0


@dataclass(frozen=True)
class SkippedSeed:
    """A random-pool seed that could not be planned and is left out (a notice: participants
    are assigned the pool's other seeds)."""

    robot_id: str
    robot_name: str
    seed: int
    reason: str


@dataclass(frozen=True)
class Preparation:
    """`app.study.prepared.PrepareStatus` as the dashboard shows it (and `/healthz` reports
    it), each robot named and in study order; participants are only assigned ready sequences."""

    done: bool
    error: str | None
    seconds: float | None
    robots: tuple[RobotPreparation, ...]
    skipped: tuple[SkippedSeed, ...] = ()


def preparation(prepared: PreparedStudy) -> Preparation:
    """The live study's `Preparation`, from `PreparedStudy.status`."""
    status = prepared.status()
    design = prepared.config.design
    pool = design.random_pool_size if "random" in design.conditions else 0
    return Preparation(
        done=status.done,
        error=status.error,
        seconds=status.seconds,
        robots=tuple(
            RobotPreparation(
                robot_id=rid,
                robot_name=prepared.robots[rid].name,
                ready=r.sequences,
                expected=r.expected,
                random_ready=r.random_ready,
                random_expected=pool - r.skipped if prepared.config.kind == "main" else 0,
                random_skipped=r.skipped,
            )
            for rid, r in status.robots.items()
        ),
        skipped=tuple(
            SkippedSeed(
                robot_id=k.robot_id,
                robot_name=prepared.robots[k.robot_id].name,
                seed=k.seed,
                reason=k.reason,
            )
            for k in status.skipped
        ),
    )


@dataclass(frozen=True)
class ScienceInfo:
    """One robot's science check (`app.preparation.science`) as the overview shows it.

    Attributes:
        robot_id, robot_name: the robot.
        state: checking (in the background), done or error.
        ok: the check passed (None until done).
        warnings: what is wrong, one sentence each.
        T: the study's demonstrations per person.
        conditions: belief's, static's and random's simulated figures.
        error: why the check failed.
    """

    robot_id: str
    robot_name: str
    state: str
    ok: bool | None = None
    warnings: tuple[str, ...] = ()
    T: int | None = None
    conditions: tuple[ConditionFigures, ...] = ()
    error: str | None = None


def science(checks: Sequence[RobotScience], names: Mapping[str, str]) -> tuple[ScienceInfo, ...]:
    """The overview's science card, from `ScienceCheck.status`."""
    out = []
    for c in checks:
        v = c.verdict
        out.append(
            ScienceInfo(
                robot_id=c.robot_id,
                robot_name=names.get(c.robot_id, c.robot_id),
                state=c.state,
                ok=None if v is None else v.ok,
                warnings=() if v is None else v.warnings(),
                T=None if v is None else v.T,
                conditions=() if v is None else v.conditions,
                error=c.error,
            )
        )
    return tuple(out)


@dataclass(frozen=True)
class OverviewPage(Overview):
    """The study at a glance, with its switches and (for the live study) the planner files
    its demonstrations were planned with (empty for another study of the database)."""

    study: StudyInfo
    recruitment_open: bool
    pilot_mode: bool
    planner_params: tuple[PlannerParamsInfo, ...] = ()
    preparation: Preparation | None = None
    """The live study's demonstrations: ready and still being prepared (None for another
    study of the database)."""
    advertised: DurationEstimate | None = None
    """The duration participants are told (app.study.duration; the live study only)."""
    power: PowerSummary | None = None
    """The study's latest power analysis (app.results.power; the live study only)."""
    science: tuple[ScienceInfo, ...] | None = None
    """Each robot's science check (the live study only; None when the server does not run
    it)."""


@dataclass(frozen=True)
class ResultsPage(Results):
    """The results page: every scope's results, the IoU after each demonstration, and the
    figures' URLs."""

    study: StudyInfo
    figures: Mapping[str, str]
    curves: IouCurves
    plans: PlanSummaries
    power: PowerSummary | None = None
    """The latest power analysis's predicted effects beside the observed ones (the live study
    only)."""


def results_page(
    results: Results, curves: IouCurves, plans: PlanSummaries, study: StudyInfo
) -> ResultsPage:
    """The results with the URLs of their figures and statistics."""
    q = query(study.id, results.inclusion)
    figures = {
        "results": f"{ADMIN_API}/figures/results.svg?{q}",
        "results_png": f"{ADMIN_API}/figures/results.png?{q}",
        "iou_vs_reward": f"{ADMIN_API}/figures/iou-vs-reward.svg?{q}",
        "iou_curve": f"{ADMIN_API}/figures/iou-curve.svg?{q}",
        "iou_curve_png": f"{ADMIN_API}/figures/iou-curve.png?{q}",
        "iou_curve_csv": f"{ADMIN_API}/exports/iou_curve.csv?{q}",
        "statistics_csv": f"{ADMIN_API}/exports/statistics.csv?{q}",
        "adaptive_plans_csv": f"{ADMIN_API}/exports/adaptive_plans.csv?{q}",
    }
    return extend(ResultsPage, results, study=study, figures=figures, curves=curves, plans=plans)


@dataclass(frozen=True)
class DrawingRobot:
    """One robot of the drawings page: its heatmaps and their figure's URL."""

    robot_id: str
    robot_name: str
    mode: str
    figure_url: str
    heatmaps: tuple[Heatmap, ...]


@dataclass(frozen=True)
class DrawingsPage(UnderInclusion):
    """The drawings page: each robot's heatmaps of the participants the switches admit."""

    study: StudyInfo
    inclusion: Annotated[Inclusion, Hidden]
    robots: tuple[DrawingRobot, ...]


def drawings_page(
    heatmaps: Sequence[Heatmap],
    robots: Mapping[str, str],
    names: Mapping[str, str],
    study: StudyInfo,
    inclusion: Inclusion,
) -> DrawingsPage:
    """Each robot's heatmaps (`robots`: robot id -> estimation mode, in config order)."""
    q = query(study.id, inclusion)
    return DrawingsPage(
        study=study,
        inclusion=inclusion,
        robots=tuple(
            DrawingRobot(
                robot_id=rid,
                robot_name=names.get(rid, rid),
                mode=mode,
                figure_url=f"{ADMIN_API}/figures/drawings/{rid}.svg?{q}",
                heatmaps=tuple(h for h in heatmaps if h.robot_id == rid),
            )
            for rid, mode in robots.items()
        ),
    )


@dataclass(frozen=True)
class Download:
    """A download of the exports page."""

    name: str
    url: str
    description: str
    kind: Literal["csv", "zip", "json"]


@dataclass(frozen=True)
class ExportsPage:
    """Every download of a study."""

    study: StudyInfo
    exports: tuple[Download, ...]


def exports_page(
    study: StudyInfo, tables: Mapping[str, str], inclusion: Inclusion | None = None
) -> ExportsPage:
    """Each table's CSV (`tables`: stem -> what a row is), the statistics, the zip, the dump.

    Every link carries the inclusion switches: the statistics and the IoU curve count whom
    they admit (as the results page does), the tables export everyone whatever they say.
    """
    q = query(study.id, inclusion)
    files: list[tuple[str, str, Literal["csv", "zip", "json"]]] = [
        *((f"{t}.csv", d, "csv") for t, d in tables.items()),
        ("statistics.csv", "the results page's statistics, one row per reported number", "csv"),
        (
            "iou_curve.csv",
            "the IoU after each demonstration, one row per robot x condition x k (mean, SE, n)",
            "csv",
        ),
        ("tables.zip", "every table's CSV in one archive", "zip"),
        (
            "dump.json",
            "everything: the study's config, every participant with all they did, "
            "and the event log",
            "json",
        ),
    ]
    return ExportsPage(
        study=study,
        exports=tuple(
            Download(name=n, url=f"{ADMIN_API}/exports/{n}?{q}", description=d, kind=k)
            for n, d, k in files
        ),
    )


@dataclass(frozen=True)
class DecisionsPage:
    """What to tell the crowd platform about each of its participants (`decisions.csv`'s
    rows), the counts per decision, and the rule that decides rejections."""

    study: StudyInfo
    platform: str
    reject_attention_failures: int
    counts: Mapping[str, int]
    rows: tuple[Mapping[str, Any], ...]
    csv_url: str


def decisions_page(
    study: StudyInfo, platform: str, reject_at: int, rows: Sequence[Mapping[str, Any]]
) -> DecisionsPage:
    """The decisions page from `decisions.csv`'s rows."""
    counts: dict[str, int] = {}
    for r in rows:
        counts[str(r["decision"])] = counts.get(str(r["decision"]), 0) + 1
    return DecisionsPage(
        study=study,
        platform=platform,
        reject_attention_failures=reject_at,
        counts=counts,
        rows=tuple(rows),
        csv_url=f"{ADMIN_API}/exports/decisions.csv?{query(study.id)}",
    )


@dataclass(frozen=True)
class ControlsPage(Controls):
    """The switches of the study this server runs, and every study in the database."""

    study: StudyInfo
    studies: tuple[StudyInfo, ...]
    entry_link: str
    bots_command: str
