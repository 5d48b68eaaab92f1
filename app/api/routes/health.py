"""Liveness and readiness."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from app import __version__

router = APIRouter(tags=["health"])


class Health(BaseModel):
    """What `/healthz` reports."""

    status: str
    version: str


@router.get("/healthz")
def read_health() -> Health:
    """The server is up."""
    return Health(status="ok", version=__version__)
