"""The server as its own process (`python -m app`), for tests of restarts and several processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx
from sqlalchemy import func, select

from app.db.models import Event, Move, Participant, Submission
from app.server.runtime import StudyRuntime
from app.study.flow import missing_answers
from tests.live_server import _free_port

REPO = Path(__file__).resolve().parents[1]


class ServerProcess:
    """`python -m app` in its own process, on the database and study of a runtime."""

    def __init__(
        self, runtime: StudyRuntime, port: int | None = None, env: Mapping[str, str] = {}
    ) -> None:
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
            # every participant of a test comes from 127.0.0.1
            "CALIBRATE_ENTRY_LIMIT_PER_ADDRESS": str(s.entry_limit_per_address),
            **env,
        }
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, timeout: float = 180.0) -> ServerProcess:
        """Start and wait until `/healthz` answers."""
        return self.launch().wait_ready(timeout)

    def launch(self) -> ServerProcess:
        """Start the process (it is not serving yet: `wait_ready`)."""
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app"],
            cwd=REPO,
            env=self.env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        return self

    def wait_ready(self, timeout: float = 180.0) -> ServerProcess:
        """Wait until `/healthz` answers."""
        assert self.proc is not None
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


class Servers:
    """`start(runtime, port=None, env={})`: a started `python -m app` with `env` added to its
    environment; `start.together(runtime, n, env={})`: `n` of them, starting at the same time
    (a start takes seconds, mostly imports: they overlap)."""

    def __init__(self) -> None:
        self.made: list[ServerProcess] = []

    def __call__(
        self, runtime: StudyRuntime, port: int | None = None, env: Mapping[str, str] = {}
    ) -> ServerProcess:
        return self._start([ServerProcess(runtime, port, env)])[0]

    def together(
        self, runtime: StudyRuntime, n: int, env: Mapping[str, str] = {}
    ) -> list[ServerProcess]:
        return self._start([ServerProcess(runtime, None, env) for _ in range(n)])

    def _start(self, servers: list[ServerProcess]) -> list[ServerProcess]:
        self.made += [p.launch() for p in servers]
        return [p.wait_ready() for p in servers]


@contextmanager
def server_processes() -> Iterator[Servers]:
    """Server processes (`Servers`) for the block; all stopped at the end."""
    servers = Servers()
    try:
        yield servers
    finally:
        for p in servers.made:
            p.stop()


def alive(pid: int) -> bool:
    """Whether process `pid` runs (a zombie, exited but not yet reaped, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def busy_participants(runtime: StudyRuntime) -> int:
    """Participants who consented and are under way."""
    with runtime.sessions() as s:
        return int(
            s.scalar(
                select(func.count())
                .select_from(Participant)
                .where(Participant.consented_at.is_not(None), Participant.status == "started")
            )
            or 0
        )


def each_completed_once(runtime: StudyRuntime, n: int) -> None:
    """`n` participants, all completed, every answer stored once, no move or submission twice."""
    with runtime.sessions() as s:
        people = s.scalars(select(Participant)).all()
        assert len(people) == n and {p.status for p in people} == {"completed"}
        for p in people:
            assert missing_answers(s, runtime.context, p, before=p.page_plan[-1]) == []
        twice = s.execute(
            select(Event.participant_id, Event.page_key)
            .where(Event.kind == "page_submitted")
            .group_by(Event.participant_id, Event.page_key)
            .having(func.count() > 1)
        ).all()
        assert twice == []
        moves = [
            tuple(r)
            for r in s.execute(
                select(Move.game_id, Move.object_id).where(Move.object_id.is_not(None))
            )
        ]
        assert len(moves) == len(set(moves))
        ids = [tuple(r) for r in s.execute(select(Submission.participant_id, Submission.client_id))]
        assert len(ids) == len(set(ids))
