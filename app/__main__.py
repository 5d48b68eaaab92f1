"""Start the study server: `python -m app [--host H] [--port P] [--database-url URL]`."""

from __future__ import annotations

import argparse
import sys

import uvicorn
from pydantic import ValidationError

from app.errors import CalibrateError
from app.main import create_app
from app.settings import Settings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app", description=__doc__)
    parser.add_argument("--host", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="port (default 8000)")
    parser.add_argument("--database-url", help="SQLAlchemy URL (default sqlite:///calibrate.db)")
    args = parser.parse_args(argv)
    overrides = {k: v for k, v in vars(args).items() if v is not None}
    try:
        settings = Settings(**overrides)
        app = create_app(settings)
    except (CalibrateError, ValidationError):
        return 2
    uvicorn.run(app, host=settings.host, port=settings.port)
    return 0


if __name__ == "__main__":
    sys.exit(main())
