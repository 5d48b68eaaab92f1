"""The downloads: tidy CSV per table, every drawn cell, everything as JSON, the statistics."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Path, Response
from fastapi.responses import StreamingResponse

from app.admin.present import ExportsPage, exports_page
from app.api.admin_deps import ReadSessionDep, StudyDataDep, StudyDep, ViewDep, require_admin
from app.api.media import answers
from app.db.models import utcnow
from app.results.compute import compute_results
from app.results.curves import compute_curves
from app.results.data import load_events
from app.results.export import COLUMNS, TABLE_DESCRIPTIONS, Exporter, dump, dump_bytes
from app.results.tables import curve_csv, statistics_csv

router = APIRouter(
    prefix="/api/admin/exports", tags=["admin"], dependencies=[Depends(require_admin)]
)
_CSV = "text/csv"
Table = Annotated[str, Path(pattern=r"^[a-z_]{1,32}$", description="A table's name.")]


def _name(study_key: str, stem: str, ext: str) -> dict[str, str]:
    stamp = utcnow().strftime("%Y%m%d-%H%M")
    return {
        "Content-Disposition": f'attachment; filename="{study_key}_{stem}_{stamp}.{ext}"',
        "Cache-Control": "no-store",
    }


@router.get("")
def read_exports(*, study: StudyDep) -> ExportsPage:
    """Every download, with what it holds."""
    return exports_page(study, TABLE_DESCRIPTIONS)


@router.get("/statistics.csv", **answers(_CSV))
def read_statistics_csv(*, view: ViewDep) -> Response:
    """The statistics table the report writes, for the participants the results count."""
    results = compute_results(view.data, view.inclusion, view.robot_names)
    return Response(
        statistics_csv(results),
        media_type=f"{_CSV}; charset=utf-8",
        headers=_name(view.study.key, "statistics", "csv"),
    )


@router.get("/iou_curve.csv", **answers(_CSV))
def read_curve_csv(*, view: ViewDep) -> Response:
    """The IoU after each demonstration per robot x condition x k, for the participants the
    results count (`analysis.report` writes the same)."""
    curves = compute_curves(view.data, view.inclusion, view.robot_names)
    return Response(
        curve_csv(curves),
        media_type=f"{_CSV}; charset=utf-8",
        headers=_name(view.study.key, "iou_curve", "csv"),
    )


@router.get("/tables.zip", **answers("application/zip"))
def read_tables_zip(*, view: ViewDep) -> Response:
    """Every CSV in one zip archive."""
    return Response(
        Exporter(view.data, view.maps).zip_bytes(),
        media_type="application/zip",
        headers=_name(view.study.key, "tables", "zip"),
    )


@router.get("/dump.json")
def read_dump(*, session: ReadSessionDep, data: StudyDataDep, study: StudyDep) -> Response:
    """Everything of the study as one JSON document."""
    payload = dump(
        data,
        load_events(session, data.study_id),
        key=study.key,
        title=study.title,
        exported_at=utcnow(),
    )
    return Response(
        dump_bytes(payload),
        media_type="application/json",
        headers=_name(study.key, "dump", "json"),
    )


@router.get("/{table}.csv", **answers(_CSV, errors={404: {}}))
def read_table_csv(*, view: ViewDep, table: Table) -> StreamingResponse:
    """One table as CSV (streamed: the drawn cells can run to millions of rows)."""
    if table not in COLUMNS:
        raise HTTPException(
            status_code=404, detail=f"no export {table!r}; exports: {', '.join(COLUMNS)}"
        )
    return StreamingResponse(
        Exporter(view.data, view.maps).iter_csv(table),
        media_type=f"{_CSV}; charset=utf-8",
        headers=_name(view.study.key, table, "csv"),
    )
