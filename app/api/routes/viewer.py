"""The demonstration viewer: viser's own client page and the pre-rendered recordings."""

from __future__ import annotations

import re
from typing import Annotated

from fastapi import APIRouter, Path
from fastapi.responses import FileResponse

from app.api.deps import RuntimeDep
from app.study.errors import NotFoundError
from app.viewer import client_index_html

router = APIRouter(tags=["viewer"])

_RECORDING = re.compile(r"^[0-9a-f]{32}\.viser$")


@router.get("/viewer/index.html", include_in_schema=False)
def read_viewer_client() -> FileResponse:
    """viser's browser client (plays `?playbackPath=<recording>`)."""
    return FileResponse(client_index_html(), media_type="text/html")


@router.get("/recordings/{name}", include_in_schema=False)
def read_recording(
    *, runtime: RuntimeDep, name: Annotated[str, Path(max_length=64)]
) -> FileResponse:
    """A demonstration's recording (named by its content hash, so cacheable for good)."""
    path = runtime.prepared.recordings_dir / name
    if not _RECORDING.match(name) or not path.is_file():
        raise NotFoundError(f"no recording {name!r}")
    return FileResponse(
        path,
        media_type="application/octet-stream",
        headers={"Cache-Control": "public, max-age=31536000, immutable"},
    )
