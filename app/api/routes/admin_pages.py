"""The dashboard's HTML pages (static shells; their scripts read the admin API).

Every page but the login page needs a dashboard session: without one the browser is sent to
`/admin/login?next=<page>`.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Path
from fastapi.responses import FileResponse, RedirectResponse

from app.admin.deps import require_admin_page
from app.api.routes.pages import STATIC_DIR

ADMIN_STATIC = STATIC_DIR / "admin"
public = APIRouter(prefix="/admin", tags=["admin-pages"], include_in_schema=False)
router = APIRouter(
    prefix="/admin",
    tags=["admin-pages"],
    include_in_schema=False,
    dependencies=[Depends(require_admin_page)],
)
PublicId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$")]


def _page(name: str) -> FileResponse:
    return FileResponse(
        ADMIN_STATIC / f"{name}.html", media_type="text/html", headers={"Cache-Control": "no-store"}
    )


@public.get("/login")
def read_login_page() -> FileResponse:
    """The login form (its script sends the browser on to `?next=`, a dashboard page)."""
    return _page("login")


@router.get("")
def read_overview_page() -> FileResponse:
    """Participants by state, the cells, completion and times, refreshed live."""
    return _page("overview")


@router.get("/")
def read_overview_page_slash() -> RedirectResponse:
    """`/admin/` is `/admin`."""
    return RedirectResponse("/admin", status_code=308)


@router.get("/participants")
def read_participants_page() -> FileResponse:
    """The filterable participants table."""
    return _page("participants")


@router.get("/participants/{public_id}")
def read_participant_page(*, public_id: PublicId) -> FileResponse:
    """One participant: timeline, estimates, game, ratings, demonstrations."""
    del public_id  # the page's script reads it from the address
    return _page("participant")


@router.get("/drawings")
def read_drawings_page() -> FileResponse:
    """Heatmaps of every estimate per robot x condition."""
    return _page("drawings")


@router.get("/results")
def read_results_page() -> FileResponse:
    """Bar charts and the paper's tests."""
    return _page("results")


@router.get("/control")
def read_control_page() -> FileResponse:
    """Recruitment, pilot mode, and the studies in the database."""
    return _page("control")


@router.get("/exports")
def read_exports_page() -> FileResponse:
    """The downloads."""
    return _page("exports")
