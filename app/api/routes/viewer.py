"""The demonstration viewer: the player page and the prepared recordings and robot models."""

from __future__ import annotations

import re
from typing import Annotated

from fastapi import APIRouter, Path
from fastapi.responses import FileResponse

from app.api.deps import RuntimeDep
from app.api.routes.pages import STATIC_DIR
from app.study.errors import NotFoundError

router = APIRouter(tags=["viewer"])

_FILE = re.compile(r"^[0-9a-f]{32}\.(json|glb)$")
_IMMUTABLE = {"Cache-Control": "public, max-age=31536000, immutable"}


@router.get("/viewer/index.html", include_in_schema=False)
def read_viewer_client() -> FileResponse:
    """The player page (plays `?playbackPath=<recording>`)."""
    return FileResponse(STATIC_DIR / "viewer" / "index.html", media_type="text/html")


@router.get("/recordings/{name}", include_in_schema=False)
def read_recording(
    *, runtime: RuntimeDep, name: Annotated[str, Path(max_length=64)]
) -> FileResponse:
    """A recording (`<hash>.json`, stored gzip-compressed) or a robot's model (`<hash>.glb`),
    named by a hash of their content, so cacheable for good."""
    if not _FILE.match(name):
        raise NotFoundError(f"no recording {name!r}")
    if name.endswith(".glb"):
        path = runtime.prepared.recordings_dir / name
        media, headers = "model/gltf-binary", _IMMUTABLE
    else:
        path = runtime.prepared.recordings_dir / f"{name}.gz"
        media, headers = "application/json", {**_IMMUTABLE, "Content-Encoding": "gzip"}
    if not path.is_file():
        raise NotFoundError(f"no recording {name!r}")
    return FileResponse(path, media_type=media, headers=headers)
