"""Start the study server.

    python -m app [--host H] [--port P] [--database-url URL] [--study-config PATH] [--workers N]

Migrates the database, plans and records every demonstration of the study (cached on disk,
with a progress bar), then serves. Settings not given here come from the environment
(`CALIBRATE_*`) or `.env`.

With `--workers N` the study is prepared once here, then N server processes share the port
and the database (everything they share lives in it: participants, dashboard logins, the
login lock-out). On SQLite the workers' writes take turns on a file lock beside the database
(`app.db.session`); PostgreSQL lets them write at once.
"""

from __future__ import annotations

import os

# One BLAS thread, set before numpy loads: start-up planning runs many tiny dense optimiser
# steps, which OpenBLAS's threads slow down about five-fold on a small shared machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import sys
from pathlib import Path
from typing import Any

import uvicorn
from pydantic import ValidationError
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError

from app.core.errors import CalibrateError
from app.main import create_app
from app.settings import Settings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m app", description="Start the Calibrate study server."
    )
    parser.add_argument("--host", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port (default 8000)")
    parser.add_argument("--database-url", help="SQLAlchemy URL (default sqlite:///calibrate.db)")
    parser.add_argument(
        "--study-config",
        type=Path,
        help="study file (default study_config/study.toml); its robots and params/ are read "
        "from its folder when that has a robots/ folder, unless CALIBRATE_CONFIG_DIR is set",
    )
    parser.add_argument("--cache-dir", type=Path, help="planner and recording cache")
    parser.add_argument("--workers", type=int, help="server processes (default 1)")
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in vars(args).items() if v is not None}
    try:
        settings = Settings(**overrides)
        password, generated = settings.ensure_admin_password()
    except ValidationError as exc:
        sys.stderr.write(f"invalid settings:\n{exc}\n")
        return 2
    url = make_url(settings.database_url).render_as_string(hide_password=True)
    try:
        app = create_app(settings)
    except CalibrateError as exc:
        sys.stderr.write(f"cannot start the study:\n{exc}\n")
        return 2
    except SQLAlchemyError as exc:
        # A database the server cannot open or write (read-only, full, no permission, no
        # server): one line naming it, no traceback.
        reason = getattr(exc, "orig", None) or exc
        sys.stderr.write(f"cannot start the study: the database {url} cannot be used: {reason}\n")
        return 2
    except OSError as exc:  # a file or folder it cannot create, read or write, named in exc
        sys.stderr.write(f"cannot start the study (database {url}): {exc}\n")
        return 2
    if generated:
        # Development only (production refuses to start without one): shown once, not stored.
        sys.stderr.write(
            f"admin password (set CALIBRATE_ADMIN_PASSWORD to choose one): "
            f"{password.get_secret_value()}\n"
        )
    sys.stderr.write(
        f"study '{settings.study_config_path}' ready on http://{settings.host}:{settings.port}/\n"
    )
    # Forwarded headers are the app's business (`trusted_proxies`), not uvicorn's default of
    # believing any local process. A stop waits at most 10 s for requests in flight.
    common: dict[str, Any] = {"host": settings.host, "port": settings.port}
    if settings.workers == 1:
        uvicorn.run(app, **common, proxy_headers=False, timeout_graceful_shutdown=10)
        return 0
    # The workers are new processes that read their settings from the environment.
    app.state.runtime.engine.dispose()
    for name, value in overrides.items():
        os.environ[f"CALIBRATE_{name.upper()}"] = str(value)
    os.environ["CALIBRATE_ADMIN_PASSWORD"] = password.get_secret_value()
    os.environ["CALIBRATE_SHOW_PROGRESS"] = "false"
    uvicorn.run(
        "app.main:create_app_from_environment",
        factory=True,
        workers=settings.workers,
        **common,
        proxy_headers=False,
        timeout_graceful_shutdown=10,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
