"""The overview, the results with the paper's statistics, the decisions, the drawings, and their
figures.

Each reads the whole study: in the report process (`app.server.reports`), so an experimenter
looking at a launch slows none of its participants.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Annotated, Literal

from fastapi import APIRouter, Depends, Path, Request, Response

from app.dashboard.control import decisions_fingerprint
from app.dashboard.present import (
    DecisionsPage,
    DrawingsPage,
    OverviewPage,
    PlannerParamsInfo,
    ResultsPage,
    extend,
    preparation,
    science,
)
from app.results.compute import Overview
from app.results.power import PowerSummary, load_power, power_report_path, with_observed
from app.results.records import Inclusion
from app.server.dashboard_deps import (
    NO_STORE,
    InclusionDep,
    ReadSessionDep,
    StudyDep,
    StudyIdDep,
    reported,
    require_admin,
)
from app.server.deps import RuntimeDep, overviews
from app.server.media import answers
from app.server.reports import (
    FigureName,
    decisions_report,
    drawings_figure_report,
    drawings_report,
    figure_report,
    overview_report,
    results_report,
)
from app.server.runtime import StudyRuntime
from app.study.controls import read_controls
from app.study.duration import estimate

if TYPE_CHECKING:
    from app.results.figures import ImageFormat

router = APIRouter(prefix="/api/admin", tags=["admin"], dependencies=[Depends(require_admin)])
Fmt = Annotated[Literal["png", "svg"], Path(description="png or svg")]
RobotId = Annotated[str, Path(pattern=r"^[a-z][a-z0-9_]{0,31}$")]
_MEDIA = {"png": "image/png", "svg": "image/svg+xml"}


def _image(data: bytes, fmt: ImageFormat) -> Response:
    return Response(data, media_type=_MEDIA[fmt], headers=NO_STORE)


def _figure(
    runtime: StudyRuntime, study_id: int, inclusion: Inclusion, name: FigureName, fmt: Fmt
) -> Response:
    return _image(reported(runtime, "figure", figure_report, study_id, inclusion, name, fmt), fmt)


@router.get("/overview")
def read_overview(
    *,
    request: Request,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    study_id: StudyIdDep,
    study: StudyDep,
    inclusion: InclusionDep,
) -> OverviewPage:
    """Participants by state, the robot x condition cells, completion rate, median times."""

    def compute() -> Overview:
        # Reused for a while (`app.server.recent`): every open dashboard asks every few seconds.
        target = runtime.settings.admin_target_per_cell
        return reported(runtime, "overview", overview_report, study_id, inclusion, target)

    # Keyed by the experimenters' decisions as stored, so a change made through another
    # server process (or committed while this one read) is never hidden by a kept value.
    ov = overviews(request).get((study_id, inclusion, decisions_fingerprint(session)), compute)
    controls = read_controls(session, study_id)
    return extend(
        OverviewPage,
        ov,
        study=study,
        recruitment_open=controls.recruitment_open,
        pilot_mode=controls.pilot_mode,
        planner_params=tuple(
            PlannerParamsInfo(
                robot_id=rid,
                robot_name=r.name,
                file=r.planner_params.file,
                sha256=r.planner_params.sha256,
            )
            for rid, r in runtime.prepared.robots.items()
            if r.planner_params is not None
        )
        if study.served
        else (),
        preparation=preparation(runtime.prepared) if study.served else None,
        advertised=estimate(session, runtime.context) if study.served else None,
        power=_power(runtime) if study.served else None,
        science=science(
            runtime.science.status(), {rid: r.name for rid, r in runtime.prepared.robots.items()}
        )
        if study.served and runtime.science is not None
        else None,
    )


def _power(runtime: StudyRuntime) -> PowerSummary | None:
    config = runtime.context.config
    return load_power(power_report_path(runtime.cache_dir, config.id), config.sha256)


@router.get("/decisions")
def read_decisions(*, runtime: RuntimeDep, study_id: StudyIdDep, study: StudyDep) -> DecisionsPage:
    """Approve, reject or return, with the reason, for every crowd-platform participant."""
    return reported(runtime, "decisions page", decisions_report, study_id, study)


@router.get("/results")
def read_results(
    *, runtime: RuntimeDep, study_id: StudyIdDep, study: StudyDep, inclusion: InclusionDep
) -> ResultsPage:
    """Every measure by condition, per robot and over all robots, with the paper's tests; the
    IoU after each demonstration; the adaptive condition's plans; the latest power analysis's
    predicted effects beside the observed ones."""
    page = reported(runtime, "results page", results_report, study_id, inclusion, study)
    power = _power(runtime) if study.served else None
    if power is not None and power.error is None:
        power = with_observed(power, page)
    return dataclasses.replace(page, power=power)


@router.get("/figures/results.{fmt}", **answers(*_MEDIA.values()))
def read_results_figure(
    *, runtime: RuntimeDep, study_id: StudyIdDep, inclusion: InclusionDep, fmt: Fmt
) -> Response:
    """The bar charts (mean ± SE by condition, n on every bar), as PNG or SVG."""
    return _figure(runtime, study_id, inclusion, "results", fmt)


@router.get("/figures/iou-vs-reward.{fmt}", **answers(*_MEDIA.values()))
def read_correlation_figure(
    *, runtime: RuntimeDep, study_id: StudyIdDep, inclusion: InclusionDep, fmt: Fmt
) -> Response:
    """Estimate IoU against team reward with Pearson r, as PNG or SVG."""
    return _figure(runtime, study_id, inclusion, "iou-vs-reward", fmt)


@router.get("/figures/iou-curve.{fmt}", **answers(*_MEDIA.values()))
def read_curve_figure(
    *, runtime: RuntimeDep, study_id: StudyIdDep, inclusion: InclusionDep, fmt: Fmt
) -> Response:
    """The IoU after each demonstration per robot x condition (mean ± SE, n), as PNG or SVG."""
    return _figure(runtime, study_id, inclusion, "iou-curve", fmt)


@router.get("/drawings")
def read_drawings(
    *, runtime: RuntimeDep, study_id: StudyIdDep, study: StudyDep, inclusion: InclusionDep
) -> DrawingsPage:
    """Per robot x condition (x demonstration step), how many estimates and their mean IoU."""
    return reported(runtime, "drawings page", drawings_report, study_id, inclusion, study)


@router.get("/figures/drawings/{robot_id}.{fmt}", **answers(*_MEDIA.values(), errors={404: {}}))
def read_drawings_figure(
    *,
    runtime: RuntimeDep,
    study_id: StudyIdDep,
    inclusion: InclusionDep,
    robot_id: RobotId,
    fmt: Fmt,
) -> Response:
    """One robot's heatmaps, a panel per condition, over its true workspace."""
    args = (study_id, inclusion, robot_id, fmt)
    return _image(reported(runtime, "figure", drawings_figure_report, *args), fmt)
