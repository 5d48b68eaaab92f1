"""The overview, the results with the paper's statistics, the drawings, and their figures."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Literal, TypeVar

from fastapi import APIRouter, Depends, HTTPException, Path, Request, Response

from app.admin.control import decisions_fingerprint
from app.admin.present import (
    DecisionsPage,
    DrawingsPage,
    OverviewPage,
    PlannerParamsInfo,
    ResultsPage,
    decisions_page,
    drawings_page,
    extend,
    preparation,
    results_page,
)
from app.api.admin_deps import (
    NO_STORE,
    InclusionDep,
    ReadSessionDep,
    StudyDep,
    StudyIdDep,
    ViewDep,
    require_admin,
)
from app.api.deps import RuntimeDep, overviews
from app.api.media import answers
from app.api.reports import FigureName, figure_report, overview_report, run_report
from app.errors import CalibrateError
from app.results.compute import Overview, compute_heatmaps, compute_results
from app.results.curves import compute_curves
from app.results.data import Inclusion
from app.results.export import Exporter
from app.results.plans import compute_plans
from app.study.controls import read_controls
from app.study.duration import estimate
from app.study.runtime import StudyRuntime

if TYPE_CHECKING:
    from app.results.figures import ImageFormat

router = APIRouter(prefix="/api/admin", tags=["admin"], dependencies=[Depends(require_admin)])
Fmt = Annotated[Literal["png", "svg"], Path(description="png or svg")]
RobotId = Annotated[str, Path(pattern=r"^[a-z][a-z0-9_]{0,31}$")]
_MEDIA = {"png": "image/png", "svg": "image/svg+xml"}
T = TypeVar("T")


def _image(data: bytes, fmt: ImageFormat) -> Response:
    return Response(data, media_type=_MEDIA[fmt], headers=NO_STORE)


def _reported(what: str, fn: Callable[..., T], *args: object) -> T:
    """`fn(*args)` in the report process; 409 when the study cannot be read, 503 when it takes
    longer than the report process allows."""
    try:
        return run_report(fn, *args)
    except CalibrateError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from exc
    except TimeoutError as exc:
        raise HTTPException(
            status_code=503,
            detail=f"the {what} is taking too long to compute; try again in a minute",
            headers={"Retry-After": "60"},
        ) from exc


def _figure(
    runtime: StudyRuntime, study_id: int, inclusion: Inclusion, name: FigureName, fmt: Fmt
) -> Response:
    """A results figure drawn in the report process, so an experimenter looking at the results
    during a launch slows none of its participants."""
    s = runtime.settings
    data = _reported(
        "figure",
        figure_report,
        s.database_url,
        s.sqlite_busy_timeout_ms,
        s.config_dir,
        study_id,
        inclusion,
        name,
        fmt,
    )
    return _image(data, fmt)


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
        # Reads every participant of the study: in the report process (`app.api.reports`),
        # and reused for a while (`app.api.recent`), so experimenters watching a launch slow
        # none of its participants.
        s = runtime.settings
        return _reported(
            "overview",
            overview_report,
            s.database_url,
            s.sqlite_busy_timeout_ms,
            s.config_dir,
            study_id,
            inclusion,
            s.admin_target_per_cell,
        )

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
    )


@router.get("/decisions")
def read_decisions(*, view: ViewDep) -> DecisionsPage:
    """Approve, reject or return, with the reason, for every crowd-platform participant."""
    rows = list(Exporter(view.data, view.maps).rows("decisions"))
    platform = str(view.data.config.get("recruitment", {}).get("platform", "prolific"))
    reject_at = view.data.design.exclusion.reject_attention_failures
    return decisions_page(view.study, platform, reject_at, rows)


@router.get("/results")
def read_results(*, view: ViewDep) -> ResultsPage:
    """Every measure by condition, per robot and over all robots, with the paper's tests; the
    IoU after each demonstration; the adaptive condition's plans."""
    results = compute_results(view.data, view.inclusion, view.robot_names)
    curves = compute_curves(view.data, view.inclusion, view.robot_names)
    plans = compute_plans(view.data, view.inclusion, view.robot_names)
    return results_page(results, curves, plans, view.study)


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
def read_drawings(*, view: ViewDep) -> DrawingsPage:
    """Per robot x condition (x demonstration step), how many estimates and their mean IoU."""
    design = view.data.design
    heat = compute_heatmaps(view.data, view.inclusion, view.maps)
    modes = {rid: design.estimation.get(rid, "query_points") for rid in design.robots}
    return drawings_page(heat, modes, view.maps, view.study, view.inclusion)


@router.get("/figures/drawings/{robot_id}.{fmt}", **answers(*_MEDIA.values(), errors={404: {}}))
def read_drawings_figure(*, view: ViewDep, robot_id: RobotId, fmt: Fmt) -> Response:
    """One robot's heatmaps, a panel per condition, over its true workspace."""
    if robot_id not in view.maps:
        raise HTTPException(
            status_code=404,
            detail=f"no robot {robot_id!r} in this study; robots: {', '.join(view.maps)}",
        )
    from app.results.figures import figure_bytes, heatmap_figure  # on use (matplotlib)

    heat = compute_heatmaps(view.data, view.inclusion, view.maps)
    mine = [h for h in heat if h.robot_id == robot_id]
    fig = heatmap_figure(mine, view.maps[robot_id], view.data.design.conditions)
    return _image(figure_bytes(fig, fmt), fmt)
