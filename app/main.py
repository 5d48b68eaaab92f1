"""Assembles the FastAPI application: settings, routers, nothing else."""

from __future__ import annotations

from fastapi import FastAPI

from app import __version__
from app.api.routes import health
from app.settings import Settings


def create_app(settings: Settings | None = None) -> FastAPI:
    """The Calibrate web application for `settings` (read from the environment by default)."""
    settings = settings or Settings()
    app = FastAPI(title="Calibrate", version=__version__)
    app.state.settings = settings
    app.include_router(health.router)
    return app
