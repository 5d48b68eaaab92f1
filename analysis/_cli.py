"""Shared command-line plumbing: domain errors become one clear line and exit status 2; a
benchmark's JSON file and a free loopback port for the servers benchmarks start."""

from __future__ import annotations

import json
import socket
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.errors import CalibrateError


def run_cli(main: Callable[[], int]) -> None:
    """Run `main`, turning a `CalibrateError` into `error: <message>` on stderr, exit 2."""
    try:
        code = main()
    except CalibrateError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    sys.exit(code)


def write_json(path: Path, data: Any) -> None:
    """Write `data` as indented JSON to `path`, making its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port
