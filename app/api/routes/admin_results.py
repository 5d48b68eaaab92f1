"""The overview, the results with the paper's statistics, the drawings, and their figures."""

from __future__ import annotations

from typing import Annotated, Literal
from urllib.parse import urlencode

from fastapi import APIRouter, Depends, HTTPException, Path, Response

from app.admin.control import read_controls
from app.admin.deps import (
    NO_STORE,
    InclusionDep,
    MapsDep,
    ReadSessionDep,
    StudyDataDep,
    StudyOutDep,
    require_admin,
)
from app.admin.present import participant_row, results_out
from app.admin.views import (
    CellOut,
    DrawingRobotOut,
    DrawingsOut,
    HeatmapOut,
    OverviewOut,
    PageTimeOut,
    ResultsOut,
)
from app.api.deps import RuntimeDep
from app.db.models import utcnow
from app.results.compute import compute_heatmaps, compute_overview, compute_results
from app.results.data import Inclusion
from app.results.figures import (
    ImageFormat,
    correlation_figure,
    figure_bytes,
    heatmap_figure,
    results_figure,
)

router = APIRouter(prefix="/api/admin", tags=["admin"], dependencies=[Depends(require_admin)])
Fmt = Annotated[Literal["png", "svg"], Path(description="png or svg")]
RobotId = Annotated[str, Path(pattern=r"^[a-z][a-z0-9_]{0,31}$")]
_MEDIA = {"png": "image/png", "svg": "image/svg+xml"}


def _query(study_id: int, inclusion: Inclusion) -> str:
    q: dict[str, str] = {"study": str(study_id)}
    if inclusion.include_pilots:
        q["include_pilots"] = "true"
    if inclusion.include_excluded:
        q["include_excluded"] = "true"
    return urlencode(q)


def _image(data: bytes, fmt: ImageFormat) -> Response:
    return Response(data, media_type=_MEDIA[fmt], headers=NO_STORE)


@router.get("/overview")
def read_overview(
    *,
    session: ReadSessionDep,
    runtime: RuntimeDep,
    data: StudyDataDep,
    maps: MapsDep,
    study: StudyOutDep,
    inclusion: InclusionDep,
) -> OverviewOut:
    """Participants by state, the robot x condition cells, completion rate, median times."""
    ov = compute_overview(data, inclusion, runtime.settings.admin_target_per_cell)
    controls = read_controls(session, data.study_id)
    pools = ("live", "pilot") if inclusion.include_pilots else ("live",)
    recent = sorted(
        (p for p in data.participants if p.pool in pools), key=lambda p: p.last_seen_at
    )[-8:]
    return OverviewOut(
        study=study,
        generated_at=utcnow(),
        include_pilots=inclusion.include_pilots,
        recruitment_open=controls.recruitment_open,
        pilot_mode=controls.pilot_mode,
        states=dict(ov.states),
        by_pool={k: dict(v) for k, v in ov.by_pool.items()},
        cells=[
            CellOut(
                robot_id=c.robot_id,
                robot_name=maps[c.robot_id].name if c.robot_id in maps else c.robot_id,
                condition=c.condition,
                completed=c.completed,
                in_progress=c.in_progress,
                excluded=c.excluded,
                target=c.target,
            )
            for c in ov.cells
        ],
        consented=ov.consented,
        completed=ov.completed,
        completion_rate=ov.completion_rate,
        page_times=[
            PageTimeOut(
                page_key=t.page_key,
                page_kind=t.page_kind,
                median_seconds=t.median_seconds,
                n=t.n,
            )
            for t in ov.page_times
        ],
        median_total_seconds=ov.median_total_seconds,
        recent=[participant_row(p) for p in reversed(recent)],
    )


@router.get("/results")
def read_results(
    *, data: StudyDataDep, maps: MapsDep, study: StudyOutDep, inclusion: InclusionDep
) -> ResultsOut:
    """Every measure by condition, per robot and over all robots, with the paper's tests."""
    results = compute_results(data, inclusion, {k: m.name for k, m in maps.items()})
    q = _query(data.study_id, inclusion)
    figures = {
        "results": f"/api/admin/figures/results.svg?{q}",
        "results_png": f"/api/admin/figures/results.png?{q}",
        "iou_vs_reward": f"/api/admin/figures/iou-vs-reward.svg?{q}",
        "statistics_csv": f"/api/admin/exports/statistics.csv?{q}",
    }
    return results_out(results, study, figures)


@router.get("/figures/results.{fmt}")
def read_results_figure(
    *, data: StudyDataDep, maps: MapsDep, inclusion: InclusionDep, fmt: Fmt
) -> Response:
    """The bar charts (mean ± SE by condition, n on every bar), as PNG or SVG."""
    results = compute_results(data, inclusion, {k: m.name for k, m in maps.items()})
    return _image(figure_bytes(results_figure(results), fmt), fmt)


@router.get("/figures/iou-vs-reward.{fmt}")
def read_correlation_figure(
    *, data: StudyDataDep, maps: MapsDep, inclusion: InclusionDep, fmt: Fmt
) -> Response:
    """Estimate IoU against team reward with Pearson r, as PNG or SVG."""
    results = compute_results(data, inclusion, {k: m.name for k, m in maps.items()})
    return _image(figure_bytes(correlation_figure(results), fmt), fmt)


@router.get("/drawings")
def read_drawings(
    *, data: StudyDataDep, maps: MapsDep, study: StudyOutDep, inclusion: InclusionDep
) -> DrawingsOut:
    """Per robot x condition (x demonstration step), how many estimates and their mean IoU."""
    heat = compute_heatmaps(data, inclusion, maps)
    q = _query(data.study_id, inclusion)
    robots = []
    for rid in data.design.robots:
        mine = [h for h in heat if h.robot_id == rid]
        robots.append(
            DrawingRobotOut(
                robot_id=rid,
                robot_name=maps[rid].name if rid in maps else rid,
                mode=data.design.estimation.get(rid, "query_points"),
                figure_url=f"/api/admin/figures/drawings/{rid}.svg?{q}",
                heatmaps=[
                    HeatmapOut(
                        robot_id=h.robot_id,
                        condition=h.condition,
                        step=h.step,
                        mode=h.mode,
                        n=h.n,
                        mean_iou=h.mean_iou,
                    )
                    for h in mine
                ],
            )
        )
    return DrawingsOut(
        study=study,
        include_pilots=inclusion.include_pilots,
        include_excluded=inclusion.include_excluded,
        robots=robots,
    )


@router.get("/figures/drawings/{robot_id}.{fmt}", responses={404: {}})
def read_drawings_figure(
    *, data: StudyDataDep, maps: MapsDep, inclusion: InclusionDep, robot_id: RobotId, fmt: Fmt
) -> Response:
    """One robot's heatmaps, a panel per condition, over its true workspace."""
    if robot_id not in maps:
        raise HTTPException(
            status_code=404,
            detail=f"no robot {robot_id!r} in this study; robots: {', '.join(maps)}",
        )
    heat = [h for h in compute_heatmaps(data, inclusion, maps) if h.robot_id == robot_id]
    fig = heatmap_figure(heat, maps[robot_id], data.design.conditions)
    return _image(figure_bytes(fig, fmt), fmt)
