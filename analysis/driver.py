"""The study server's HTTP API as a participant's browser speaks it, for the scripts that take
the study from outside: the scripted participants (`analysis.bots`) and the benchmarks
(`analysis.bench_server`, `analysis.bench_adaptive`, `analysis.bench_prepare`).

- `Visitor`: who a participant is to the server, the token their browser keeps (sent as a
  bearer token on every request) and the study link's parameters they enter with;
- the participant API's paths and bodies: the entry, the page, a page's answer with a fresh
  submission id;
- `Backoff`: the pauses before a request the server could not take (a 503, a restart) goes
  again, as the browser sends it again: with the same body, so the same submission id;
- `log_in`: the experimenter's log-in to the dashboard;
- `Browser`: one participant's keep-alive HTTP/1.1 connection over asyncio streams, for the
  load benchmarks. The bots, a few threads at a time, keep httpx's client; both answers have
  `status_code`, `headers`, `text` and `json()`.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import dataclasses
import json
import random
import secrets
import ssl
import sys
import uuid
from collections.abc import Mapping
from typing import Any, Protocol
from urllib.parse import urlsplit

import httpx

from app.study.pages.bot_steps import GOOD_BROWSER

# The participant API's paths (fill in with `.format`); as written, the endpoints the
# benchmarks report their figures under.
STUDY = "/api/study"
ENTRY = "/api/participants"
PAGE = "/api/participant/page"
ANSWER = "/api/participant/pages/{key}"
PLAYS = "/api/participant/demonstrations/{i}/plays"
PLAY_END = "/api/participant/demonstrations/{i}/plays/{n}/end"
ESTIMATE = "/api/participant/demonstrations/{i}/estimate"
MOVES = "/api/participant/game/moves"
ADMIN_SESSION = "/api/admin/session"
BENCH_BROWSER: dict[str, Any] = {**GOOD_BROWSER, "webgl2": True, "renderer": "bench"}
"""The browser check's answer of a benchmark's participant."""


def token() -> str:
    """A participant's token, as the study page makes one (32 random bytes, base64url)."""
    return base64.urlsafe_b64encode(secrets.token_bytes(32)).rstrip(b"=").decode()


def submission_id() -> str:
    """A new submission id: the server stores a request with one once, however often sent."""
    return uuid.uuid4().hex


def study_link(external_id: str, study_id: str) -> dict[str, str]:
    """The parameters a Prolific study link brings (the entry's `params`)."""
    return {"PROLIFIC_PID": external_id, "STUDY_ID": study_id, "SESSION_ID": secrets.token_hex(8)}


def answer_body(data: dict[str, Any], *, visible_ms: int | None = None) -> dict[str, Any]:
    """A page's answer with a new submission id (and how long the page was visible)."""
    body: dict[str, Any] = {"submission_id": submission_id(), "data": data}
    if visible_ms is not None:
        body["visible_ms"] = visible_ms
    return body


@dataclasses.dataclass
class Visitor:
    """A participant to the server: their browser's token and the study link's `params` (none:
    a pilot; `bot`: marked as an automated participant)."""

    params: dict[str, str] = dataclasses.field(default_factory=dict)
    bot: bool = False
    token: str = dataclasses.field(default_factory=token)

    def entry(self) -> dict[str, Any]:
        """The entry's body (`POST ENTRY`); sent again, it resumes the same participant."""
        body: dict[str, Any] = {"token": self.token, "params": self.params}
        if self.bot:
            body["bot"] = True
        return body

    def auth(self) -> dict[str, str]:
        """The header that says whose request it is."""
        return {"Authorization": f"Bearer {self.token}"}


RETRIABLE = frozenset({408, 425, 429, 500, 502, 503, 504})
"""The answers the browser sends again (`RETRYABLE` in static/js/api.js)."""


class Answered(Protocol):
    """An answer of the server, httpx's or `Response`."""

    @property
    def headers(self) -> Mapping[str, str]: ...


class Backoff:
    """The pauses between one request's attempts: 0.5 s, doubled after each up to 8 s, never
    shorter than the server's `Retry-After`; with `rng`, each spread by up to a fifth either
    way (so that participants turned away together do not come back together)."""

    def __init__(self, rng: random.Random | None = None) -> None:
        self.delay = 0.5
        self.waited = 0.0
        """The pauses so far (s)."""
        self.rng = rng

    def pause(self, answer: Answered | None = None) -> float:
        """The pause before the next attempt, after `answer` (None: no answer came)."""
        if answer is not None:
            with contextlib.suppress(ValueError):
                self.delay = max(self.delay, float(answer.headers.get("retry-after", self.delay)))
        wait = self.delay * (self.rng.uniform(0.8, 1.2) if self.rng else 1.0)
        self.waited += wait
        self.delay = min(2 * self.delay, 8.0)
        return wait


async def log_in(http: httpx.AsyncClient, password: str) -> bool:
    """Log `http` in to the dashboard (its cookie jar keeps the session); whether it worked."""
    r = await http.post(ADMIN_SESSION, json={"password": password})
    if r.status_code != 200:
        sys.stderr.write(f"dashboard login failed: {r.status_code} {r.text[:200]}\n")
    return r.status_code == 200


# ----------------------------------------------------------------------------- the load client


class TransportError(Exception):
    """No answer: the connection was refused, closed or reset, or the answer took too long."""

    def __init__(self, message: str, *, timed_out: bool = False) -> None:
        super().__init__(message)
        self.timed_out = timed_out


@dataclasses.dataclass(frozen=True)
class Response:
    """An answer of the server."""

    status_code: int
    headers: dict[str, str]  # names in lower case
    content: bytes

    @property
    def text(self) -> str:
        return self.content.decode("utf-8", "replace")

    def json(self) -> Any:
        return json.loads(self.content)


class Browser:
    """One participant's keep-alive HTTP/1.1 connection (TLS for an https address; opened
    again when the server closed it), speaking just what the study's JSON API needs.

    httpx spends several ms of CPU per request, more than the server takes to answer; with
    hundreds of participants on the server's own cores the driver would measure itself.
    """

    def __init__(self, url: str, timeout: float, tls: ssl.SSLContext | None = None) -> None:
        """`tls`: the context of an https `url` (e.g. one trusting only a test's own authority;
        default: the system's)."""
        parts = urlsplit(url)
        https = parts.scheme == "https"
        self.host = parts.hostname or "127.0.0.1"
        self.port = parts.port or (443 if https else 80)
        self.tls = (tls or ssl.create_default_context()) if https else None
        self.timeout = timeout
        self._io: tuple[asyncio.StreamReader, asyncio.StreamWriter] | None = None

    async def aclose(self) -> None:
        self._close()

    def _close(self) -> None:
        if self._io is not None:
            self._io[1].close()
            self._io = None

    async def request(
        self,
        method: str,
        path: str,
        *,
        json: dict[str, Any] | None = None,
        headers: dict[str, str] | None = None,
    ) -> Response:
        body = b"" if json is None else _json_dumps(json).encode()
        head = [f"{method} {path} HTTP/1.1", f"Host: {self.host}:{self.port}"]
        head += [f"Content-Length: {len(body)}", "Content-Type: application/json"]
        head += [f"{k}: {v}" for k, v in (headers or {}).items()]
        data = ("\r\n".join(head) + "\r\n\r\n").encode() + body
        try:
            return await asyncio.wait_for(self._exchange(data), self.timeout)
        except TimeoutError:
            self._close()
            raise TransportError("timed out", timed_out=True) from None
        except (OSError, asyncio.IncompleteReadError, ValueError) as exc:
            self._close()
            raise TransportError(f"{type(exc).__name__}: {exc}") from exc

    async def _exchange(self, data: bytes) -> Response:
        if self._io is not None and self._io[0].at_eof():
            self._close()  # the server closed the idle connection (keep-alive time-out)
        reused = self._io is not None
        try:
            return await self._send(data)
        except (ConnectionError, asyncio.IncompleteReadError):
            if not reused:
                raise
        # The server closed a kept-alive connection as the request went out, before reading
        # it (as browsers do, the request goes again on a new connection).
        self._close()
        return await self._send(data)

    async def _send(self, data: bytes) -> Response:
        if self._io is None:
            self._io = await asyncio.open_connection(self.host, self.port, ssl=self.tls)
        reader, writer = self._io
        writer.write(data)
        await writer.drain()
        line = await reader.readline()
        if not line:
            raise ConnectionResetError("the server closed the connection")
        status = int(line.split()[1])
        headers: dict[str, str] = {}
        while (h := await reader.readline()) not in (b"\r\n", b""):
            name, _, value = h.decode("latin-1").partition(":")
            headers[name.strip().lower()] = value.strip()
        if "content-length" in headers:
            content = await reader.readexactly(int(headers["content-length"]))
        elif headers.get("transfer-encoding") == "chunked":
            chunks = []
            while size := int((await reader.readline()).split(b";")[0], 16):
                chunks.append(await reader.readexactly(size))
                await reader.readexactly(2)
            await reader.readexactly(2)
            content = b"".join(chunks)
        else:
            content = await reader.read()
            self._close()
        if headers.get("connection", "").lower() == "close":
            self._close()
        return Response(status, headers, content)


def _json_dumps(data: Any) -> str:
    return json.dumps(data, separators=(",", ":"))
