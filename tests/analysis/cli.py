"""Run an `analysis` command as a user does: a fresh interpreter, from the repository root."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping

from app.db.migrate import REPO_ROOT


def run_module(
    module: str, *args: str, env: Mapping[str, str] | None = None, timeout: float = 600
) -> subprocess.CompletedProcess[str]:
    """`python -m module args...` with `env` added to the environment, its output captured."""
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        check=False,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )
