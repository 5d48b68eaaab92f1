"""Plays of the calibration page's demonstrations: each start and end is logged and checked."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from app.api.deps import MeDep
from app.study.answers import ActionSubmission
from app.study.flow import end_play, start_play
from app.study.views import ErrorOut, PlayOut

router = APIRouter(prefix="/api/participant/demonstrations", tags=["demonstrations"])

_ERRORS: dict[int | str, dict[str, object]] = {s: {"model": ErrorOut} for s in (401, 404, 409, 422)}
Index = Annotated[int, Path(ge=0, le=100)]
Number = Annotated[int, Path(ge=1, le=100_000)]


@router.post("/{index}/plays", responses=_ERRORS)
async def create_play(
    *,
    me: MeDep,
    index: Index,
    body: ActionSubmission,
) -> PlayOut:
    """A play (first or replay) of demonstration `index` begins."""
    return await me.write(start_play, index, body.submission_id)


@router.post("/{index}/plays/{number}/end", responses=_ERRORS)
async def end_demonstration_play(
    *,
    me: MeDep,
    index: Index,
    number: Number,
    body: ActionSubmission,
) -> PlayOut:
    """Play `number` of demonstration `index` reached its end (checked against its start)."""
    return await me.write(end_play, index, number, body.submission_id)
