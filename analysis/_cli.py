"""Shared command-line plumbing: domain errors become one clear line and exit status 2."""

from __future__ import annotations

import sys
from collections.abc import Callable

from app.errors import CalibrateError


def run_cli(main: Callable[[], int]) -> None:
    """Run `main`, turning a `CalibrateError` into `error: <message>` on stderr, exit 2."""
    try:
        code = main()
    except CalibrateError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    sys.exit(code)
