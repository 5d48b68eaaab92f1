"""The server as its own process (`python -m app`), for tests of restarts and several processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

from app.study.runtime import StudyRuntime
from tests.server import _free_port

REPO = Path(__file__).resolve().parents[1]


class ServerProcess:
    """`python -m app` in its own process, on the database and study of a runtime."""

    def __init__(self, runtime: StudyRuntime, port: int | None = None, **env: str) -> None:
        self.port = port or _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        s = runtime.settings
        self.env = {
            **os.environ,
            "CALIBRATE_DATABASE_URL": s.database_url,
            "CALIBRATE_STUDY_CONFIG": str(s.study_config_path),
            "CALIBRATE_CACHE_DIR": str(s.cache_dir),
            "CALIBRATE_SHOW_PROGRESS": "false",
            "CALIBRATE_PORT": str(self.port),
            **env,
        }
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, timeout: float = 180.0) -> ServerProcess:
        """Start and wait until `/healthz` answers."""
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app"],
            cwd=REPO,
            env=self.env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                raise RuntimeError(f"the server stopped: {err[-2000:]}")
            try:
                if httpx.get(f"{self.url}/healthz", timeout=2).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError("the server did not start in time")

    def kill(self) -> None:
        """`kill -9`: no shut-down of any kind."""
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc is not None and self.proc.stderr:
            self.proc.stderr.close()


@contextmanager
def server_processes() -> Iterator[Callable[..., ServerProcess]]:
    """`start(runtime, port=None, **env)`: a started `python -m app`; all stopped at the end."""
    made: list[ServerProcess] = []

    def start(runtime: StudyRuntime, port: int | None = None, **env: str) -> ServerProcess:
        made.append(ServerProcess(runtime, port, **env).start())
        return made[-1]

    try:
        yield start
    finally:
        for p in made:
            p.stop()
