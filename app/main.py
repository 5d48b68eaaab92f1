"""Assembles the FastAPI application: settings, the prepared study, middleware, routers."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from app import __version__
from app.api.errors import install_error_handlers
from app.api.limits import BodySizeLimit
from app.api.routes import (
    admin,
    demonstrations,
    games,
    health,
    pages,
    participants,
    study,
    viewer,
)
from app.api.routes.pages import STATIC_DIR
from app.settings import Settings
from app.study.runtime import StudyRuntime, build_runtime


def create_app(settings: Settings | None = None, runtime: StudyRuntime | None = None) -> FastAPI:
    """The Calibrate web application.

    Args:
        settings: read from the environment by default.
        runtime: an already prepared study (tests share one); built from `settings` otherwise,
            which migrates the database and plans every demonstration before returning.
    """
    settings = settings or (runtime.settings if runtime else Settings())
    runtime = runtime or build_runtime(settings)
    app = FastAPI(title="Calibrate", version=__version__)
    app.state.settings = settings
    app.state.runtime = runtime
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_request_bytes)
    install_error_handlers(app)
    for module in (health, study, participants, demonstrations, games, viewer, pages, admin):
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    return app
