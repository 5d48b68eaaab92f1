"""Start the study server.

    python -m app [--host H] [--port P] [--database-url URL] [--study-config PATH]

Migrates the database, plans and records every demonstration of the study (cached on disk,
with a progress bar), then serves. Settings not given here come from the environment
(`CALIBRATE_*`) or `.env`.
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

import uvicorn
from pydantic import ValidationError

from app.errors import CalibrateError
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
        "--study-config", type=Path, help="study file (default study_config/study.toml)"
    )
    parser.add_argument("--cache-dir", type=Path, help="planner and recording cache")
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in vars(args).items() if v is not None}
    try:
        settings = Settings(**overrides)
        password, generated = settings.ensure_admin_password()
        app = create_app(settings)
    except ValidationError as exc:
        sys.stderr.write(f"invalid settings:\n{exc}\n")
        return 2
    except CalibrateError as exc:
        sys.stderr.write(f"cannot start the study:\n{exc}\n")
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
    uvicorn.run(app, host=settings.host, port=settings.port)
    return 0


if __name__ == "__main__":
    sys.exit(main())
