"""Load benchmark of the study server: N participants at once through the whole real flow.

    python -m analysis.bench_server --participants N [--database-url URL] [--workers W]
        [--url URL] [--json FILE] [--think-seconds S] [--ramp-seconds S] [--no-assets]
        [--dashboard-every S] [--kill-after S] [--demonstrations N] [--real-watch-time]
        [--busy N] [--floor] [--instances N]

Starts the server on 127.0.0.1 (or uses `--url`, which must be a loopback address), then lets
N scripted participants arrive within `--ramp-seconds` (as a Prolific launch does) and take
the study like careful people: entry, every page, every demonstration played and ended once
its required time has passed, the game, the ratings, with `--think-seconds` (on average)
between actions. A participant sends the requests the study page (`static/js/`) sends, no
more and no fewer: the study's facts, the entry, one read of the page, then each page's
answer, which brings the next page; the game is kept from the moves' answers, plays are ended
(and ended again while the server does not count them finished) as `calibration.js` does.
Each also fetches, once, what a fresh browser fetches from the server besides the API: the
study page, its modules and style sheets, and each recording and robot model the player and
the table's picture load (`--no-assets`: the API requests only; the report gives the API
requests' latencies on their own too). Like the browser, a participant retries a request the
server could not take (503, a broken connection, a time-out) with back-off and the same
submission id. Meanwhile `/healthz` and the dashboard's overview are polled (with
`--dashboard-every`, an experimenter also reads the dashboard's other pages, as during a
launch). Afterwards the database is
checked: every participant the clients saw complete is complete with every answer stored
exactly once, nothing was stored twice, and the robot x condition cells are as balanced as
the design promises. The report also gives a timeline of the run (15 s windows: requests
per second and latencies; the last window is a partial one), which tells the arrivals' burst
from the rest, and how late the driver's own event loop ran (`driver_lag`, and per window): the
driver shares the server's cores, and a latency it measures includes its own waiting.

The study is the default one (its robots, pages and conditions), shortened for the benchmark
through its own study file only: two demonstrations per robot (`--demonstrations`), a random
pool of three, and demonstrations that count as watched after a tenth of their length
(`--real-watch-time`: their whole length). The server checks every play's time as always. The
bench study's planned demonstrations are cached in `--cache-dir`.

`--busy N` runs N CPU-bound processes of the benchmark's own beside the server for the whole
run (a busy host). `--floor` then sends the same participant requests (every attempt, in the
same order, each participant arriving when they did and pausing between requests as long as
in the run) through the same client to a minimal app on the same stack, `analysis.floor_app`
(uvicorn as the server runs it, the same `--workers`, a fresh database of the same kind), whose
every GET is one indexed read and every write one indexed insert. The report gives both
servers' CPU per request (user + system, every server process, over the run, divided by the
requests it served) and their ratio, which depends far less on how busy the machine is than
the milliseconds do.

`--instances N` runs N independent servers instead (separate processes and ports, each with
`--workers` processes; N >= 2 on one PostgreSQL database) behind Caddy as the production guide
runs it (`analysis.proxy`: docs/deploy/Caddyfile, HTTPS from Caddy's own authority, which the
driver trusts and nothing else), and sends everything through Caddy. The report adds how the
requests split between the servers (each one's access log, and the instance a logged-in
`/healthz` names), each one's CPU, and Caddy's CPU per request (not in the servers' figure);
with `--floor`, N floor apps behind a Caddy of their own, so that the ratio stays comparable.

The run stops by itself: each participant has a deadline (`--timeout-minutes`), requests
time out after `--request-timeout` s, and the server is stopped at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import gzip
import ipaddress
import json
import os
import random
import re
import secrets
import shutil
import signal
import ssl
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import Counter, defaultdict
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlencode, urljoin, urlsplit

import httpx
import numpy as np
from sqlalchemy import create_engine, func, select
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError
from sqlalchemy.orm import Session

from analysis import cpu_profile
from analysis._cli import free_port, server_command, server_env, write_json
from analysis.driver import (
    ANSWER,
    BENCH_BROWSER,
    ENTRY,
    ESTIMATE,
    MOVES,
    PAGE,
    PLAY_END,
    PLAYS,
    RETRIABLE,
    STUDY,
    Backoff,
    Browser,
    Response,
    TransportError,
    Visitor,
    answer_body,
    log_in,
    study_link,
    submission_id,
)
from analysis.proxy import Caddy
from app.study.pages.bot_steps import band_drawing

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STUDY = REPO / "study_config" / "study.toml"
ADMIN_PASSWORD = "bench-" + secrets.token_hex(8)
# What a page or module refers to: <script src> and <link href> in the HTML, @import in the CSS,
# static and dynamic imports in the JavaScript modules.
_HTML_REFS = re.compile(r'(?:src|href)="(/[^"]*)"')
_CSS_REFS = re.compile(r'@import\s+(?:url\()?["\']([^"\']+)["\']')
_JS_REFS = re.compile(r'(?:\bfrom|\bimport)\s*\(?\s*["\']([^"\']+\.js)["\']')


# ----------------------------------------------------------------------------- measurements


@dataclasses.dataclass
class Sample:
    endpoint: str
    status: int | None  # None: a transport error (refused, reset, time-out)
    ms: float
    timed_out: bool = False
    at_s: float = 0.0  # when the request ended, since the recorder was made


@dataclasses.dataclass(frozen=True)
class Call:
    """One request a participant sent (each attempt of a retried one), as `replay` sends it
    again: when it started and ended (s since the recorder was made) and what it was."""

    start_s: float
    end_s: float
    endpoint: str
    method: str
    path: str
    body: dict[str, Any] | None
    headers: dict[str, str]


class Recorder:
    """Every request's endpoint, status, latency and time, the driver's own delays, and each
    participant's requests in order (`calls`, by participant index)."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        self.t0 = time.monotonic()
        self.lags: list[tuple[float, float]] = []  # (when, ms): see `watch_lag`
        self.calls: dict[int, list[Call]] = defaultdict(list)
        # The `instance` (host:pid) of each `/healthz` poll's answer: behind a balancer, which
        # server processes answered.
        self.instances: Counter[str] = Counter()

    def add(self, endpoint: str, status: int | None, ms: float, *, timed_out: bool = False) -> None:
        at = time.monotonic() - self.t0
        self.samples.append(Sample(endpoint, status, ms, timed_out, at))


def _stats(ms: list[float]) -> dict[str, float]:
    if not ms:
        return {"p50_ms": 0.0, "p95_ms": 0.0, "p99_ms": 0.0, "max_ms": 0.0}
    a = np.asarray(ms)
    return {
        "p50_ms": round(float(np.percentile(a, 50)), 1),
        "p95_ms": round(float(np.percentile(a, 95)), 1),
        "p99_ms": round(float(np.percentile(a, 99)), 1),
        "max_ms": round(float(a.max()), 1),
    }


# ----------------------------------------------------------------------------- a participant


class GaveUpError(Exception):
    """A participant could not go on (the server kept failing, or answered wrongly)."""


@dataclasses.dataclass
class Ledger:
    """What a participant was told was stored (checked against the database afterwards)."""

    external_id: str
    completed: bool = False
    completion_code: str | None = None
    error: str | None = None
    pages: list[str] = dataclasses.field(default_factory=list)
    human_moves: int = 0
    ratings: int = 0
    # The adaptive condition: (robot position, demonstration index, seconds from the estimate's
    # POST to the page saying that demonstration is ready), one per estimate sent.
    adaptive_waits: list[tuple[int, int, float]] = dataclasses.field(default_factory=list)


class Person:
    """One scripted participant, paced like a person and retrying like the browser."""

    def __init__(
        self,
        http: Browser,
        rec: Recorder,
        index: int,
        *,
        think_s: float,
        deadline: float,
        rng: random.Random,
        mark_s: float | None = None,
        assets: bool = True,
    ) -> None:
        self.http = http
        # Fetch what a browser fetches besides the API (the study page, its modules and
        # styles, the recordings and robot models the player loads), each once: a browser
        # keeps modules for the page's life and recordings for good (immutable).
        self.assets = assets
        self.fetched: set[str] = set()
        self.rec = rec
        self.index = index
        self.think_s = think_s
        # The adaptive condition's estimate between demonstrations (on average; default: a
        # pause like any other).
        self.mark_s = think_s if mark_s is None else mark_s
        self.deadline = deadline
        self.rng = rng
        self.ledger = Ledger(external_id=secrets.token_hex(12))
        self.visitor = Visitor(study_link(self.ledger.external_id, "bench"))

    async def think(self, scale: float = 1.0) -> None:
        await asyncio.sleep(self.think_s * scale * self.rng.uniform(0.5, 1.5))

    async def call(
        self,
        method: str,
        path: str,
        endpoint: str,
        body: dict[str, Any] | None = None,
        *,
        auth: bool = True,
    ) -> Response:
        """A request, retried with back-off (same body, same submission id) until answered.
        Every attempt is counted in the figures, so a 5xx that a retry hid is reported all the
        same."""
        backoff = Backoff(self.rng)
        # What Chromium sends: the server may answer its files compressed.
        headers = {"Accept-Encoding": "gzip, deflate, br, zstd"}
        if auth:
            headers.update(self.visitor.auth())
        while True:
            if time.monotonic() > self.deadline:
                raise GaveUpError(f"deadline passed at {endpoint}")
            r: Response | None = None
            t0 = time.perf_counter()
            start_s = time.monotonic() - self.rec.t0
            try:
                r = await self.http.request(method, path, json=body, headers=headers)
            except TransportError as exc:
                ms = (time.perf_counter() - t0) * 1000
                self.rec.add(endpoint, None, ms, timed_out=exc.timed_out)
            else:
                self.rec.add(endpoint, r.status_code, (time.perf_counter() - t0) * 1000)
            end_s = time.monotonic() - self.rec.t0
            call = Call(start_s, end_s, endpoint, method, path, body, headers)
            self.rec.calls[self.index].append(call)
            if r is not None and r.status_code not in RETRIABLE:
                return r
            await asyncio.sleep(backoff.pause(r))

    async def ok(
        self, method: str, path: str, endpoint: str, body: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        r = await self.call(method, path, endpoint, body)
        if r.status_code != 200:
            raise GaveUpError(f"{endpoint}: {r.status_code} {r.text[:200]}")
        data: dict[str, Any] = r.json()
        return data

    async def page(self) -> dict[str, Any]:
        return await self.ok("GET", PAGE, f"GET {PAGE}")

    async def asset(self, path: str, endpoint: str) -> bytes:
        """A file the browser loads (once; b"" when it has it already or assets are off)."""
        if not self.assets or path in self.fetched:
            return b""
        self.fetched.add(path)
        r = await self.call("GET", path, endpoint, auth=False)
        if r.status_code != 200:
            raise GaveUpError(f"{endpoint} {path}: {r.status_code}")
        if r.headers.get("content-encoding") == "gzip":
            return gzip.decompress(r.content)
        return r.content

    async def open_study_page(self, params: dict[str, str]) -> None:
        """The study page and every module and style sheet it loads (static/index.html)."""
        html = (await self.asset(f"/?{urlencode(params)}", "GET /")).decode()
        todo = _HTML_REFS.findall(html)
        while todo:
            path = todo.pop(0)
            if path in self.fetched or not path.startswith("/static/"):
                continue
            text = (await self.asset(path, "GET /static/{file}")).decode()
            refs = _JS_REFS if path.endswith(".js") else _CSS_REFS
            todo += [urlsplit(urljoin(path, ref)).path for ref in refs.findall(text)]

    async def recording(self, url: str | None) -> None:
        """A recording the player loads, with its robot's model."""
        if not url or url in self.fetched:
            return
        body = await self.asset(url, "GET /recordings/{file}")
        if body:
            await self.asset(urljoin(url, json.loads(body)["model"]), "GET /recordings/{file}")

    async def submit(self, key: str, data: dict[str, Any]) -> dict[str, Any]:
        """A page's answer; one that advanced carries the next page (shown from it, as the
        browser does, without reading the page again)."""
        body = answer_body(data, visible_ms=5000)
        answer = await self.ok("POST", ANSWER.format(key=key), f"POST {ANSWER}", body)
        if answer["advanced"] and not answer.get("page"):
            raise GaveUpError(f"{key}: an answer that advanced came without its page")
        return answer

    async def run(self) -> Ledger:
        try:
            await self._run()
        except (GaveUpError, KeyError, ValueError, IndexError) as exc:
            self.ledger.error = f"{type(exc).__name__}: {exc}"
        return self.ledger

    async def _run(self) -> None:
        # The requests of static/js/main.js: the study's facts, the entry, the page; then
        # each page's answer, which brings the next page.
        await self.open_study_page(self.visitor.params)
        await self.ok("GET", STUDY, f"GET {STUDY}")
        await self.ok("POST", ENTRY, f"POST {ENTRY}", self.visitor.entry())
        page = await self.page()
        while page["kind"] != "complete":
            self.ledger.pages.append(page["key"])
            await self.think()
            answer = await self.answer(page)
            if not answer["advanced"]:
                raise GaveUpError(f"{page['key']} not accepted: {answer}")
            page = answer["page"]
        self.ledger.completion_code = page["content"]["completion_code"]
        self.ledger.completed = bool(self.ledger.completion_code)

    async def answer(self, page: dict[str, Any]) -> dict[str, Any]:
        kind, key, c = page["kind"], page["key"], page["content"]
        if kind == "browser_check":
            return await self.submit(key, BENCH_BROWSER)
        if kind == "consent":
            return await self.submit(key, {"agree": True})
        if kind == "demographics":
            return await self.submit(
                key,
                {
                    "age": 20 + self.index % 50,
                    "gender": "prefer_not_to_say",
                    "robotics_experience": "a_little",
                },
            )
        if kind == "instructions":
            # A person reads the text and usually picks the right option; the script tries
            # the options in turn (a wrong one keeps it on the page, as it would a person).
            for choice in range(len(c["options"])):
                answer = await self.submit(key, {"choice": choice})
                if answer["advanced"]:
                    return answer
                await self.think(0.5)
            raise GaveUpError("no comprehension option accepted")
        if kind == "calibration":
            if c.get("adaptive"):
                await self.adaptive_calibration(page)
            else:
                for d in c["demonstrations"]:
                    await self.watch(d, float(c["min_watch_fraction"]))
            return await self.submit(key, {})
        if kind == "trial":
            await self.watch(c["demonstration"], float(c["min_watch_fraction"]))
            await self.recording(c["view"]["still_url"])  # the drawing canvas (plane.js)
            return await self.submit(key, band_drawing(c, c["trial"]))
        if kind in ("estimation", "collaboration"):
            await self.recording(c["view"]["still_url"])  # the table's picture (plane.js)
        if kind == "estimation":
            if c["mode"] == "query_points":
                ids = [q["id"] for q in c["query_points"]]
                return await self.submit(key, {"points": ids[self.index % 2 :: 2]})
            return await self.submit(key, band_drawing(c))
        if kind == "collaboration":
            # As the collaboration page's page.js: the table is kept here and updated from
            # each move's answer (the objects the participant and the robot took).
            left = {o["id"] for o in c["objects"] if o["taken_by"] is None}
            done = bool(c["done"])
            while not done:
                move = {
                    "submission_id": submission_id(),
                    "object_id": self.rng.choice(sorted(left)),
                }
                m = await self.ok("POST", MOVES, f"POST {MOVES}", move)
                self.ledger.human_moves += 1
                left -= {m["human_object"], m["robot_object"]}
                done = bool(m["done"])
                await self.think(0.5)
            return await self.submit(key, {})
        if kind == "ratings":
            items = [i["key"] for i in c["items"]]
            ratings = {k: 1 + (self.index + n) % 7 for n, k in enumerate(items)}
            if "attention" in ratings:
                ratings["attention"] = 2  # the attention item asks for this answer
            # The attention item is stored as a check answer, not as a rating.
            self.ledger.ratings += len(ratings) - ("attention" in ratings)
            return await self.submit(key, {"ratings": ratings})
        if kind == "debrief":
            return await self.submit(key, {"comments": f"bench participant {self.index}"})
        raise GaveUpError(f"unknown page kind {kind}")

    async def adaptive_calibration(self, page: dict[str, Any]) -> None:
        """Watch each demonstration; after each but the last, mark an estimate, then read the
        page (as the browser does, every `poll_ms`) until the next demonstration is ready."""
        c = page["content"]
        demos = list(c["demonstrations"])
        estimate, poll_s = c["adaptive"]["estimate"], c["adaptive"]["poll_ms"] / 1000
        for i in range(len(demos)):
            if demos[i]["state"] != "ready":
                raise GaveUpError(f"demonstration {i} is {demos[i]['state']}, not ready")
            await self.watch(demos[i], float(c["min_watch_fraction"]))
            if i == len(demos) - 1:
                break
            await self.recording(estimate["view"]["still_url"])
            await asyncio.sleep(self.mark_s * self.rng.uniform(0.5, 1.5))  # marking it
            if estimate["mode"] == "query_points":
                ids = [q["id"] for q in estimate["query_points"]]
                data: dict[str, Any] = {"points": ids[(self.index + i) % 2 :: 2]}
            else:
                data = band_drawing(estimate, i)
            body = {"client_id": submission_id(), "data": data}
            t0 = time.monotonic()
            given = await self.ok("POST", ESTIMATE.format(i=i), f"POST {ESTIMATE}", body)
            # As calibration.js's waitFor: read the page at once when the answer says the
            # next one is ready, else every `poll_ms` until it is.
            wait = 0.0 if given["next"] == "ready" else poll_s
            while True:
                await asyncio.sleep(wait)
                wait = poll_s
                demos[i + 1] = (await self.page())["content"]["demonstrations"][i + 1]
                if demos[i + 1]["state"] == "ready":
                    break
            wait = time.monotonic() - t0
            self.ledger.adaptive_waits.append((page["robot"]["position"], i + 1, wait))

    async def watch(self, demo: dict[str, Any], fraction: float) -> None:
        """Play a demonstration to its required length, then end the play."""
        i = demo["index"]
        await self.recording(demo["recording_url"])  # loaded before the play is logged
        body = {"submission_id": submission_id()}
        started = await self.ok("POST", PLAYS.format(i=i), f"POST {PLAYS}", body)
        await asyncio.sleep(float(demo["duration_s"]) * fraction + 0.3)
        end = PLAY_END.format(i=i, n=started["number"])
        # As calibration.js's endPlay: a play the server does not count as finished yet is
        # ended again after 0.7 s, five times at most.
        for attempt in range(6):
            r = await self.call("POST", end, f"POST {PLAY_END}", {"submission_id": submission_id()})
            if r.status_code == 200:
                return
            if r.status_code != 409 or "not finished" not in r.text:
                raise GaveUpError(f"ending a play: {r.status_code} {r.text[:200]}")
            if attempt < 5:
                await asyncio.sleep(0.7)
        raise GaveUpError("a play never counted as watched")


# ----------------------------------------------------------------------------- observers


async def _timed_get(
    http: httpx.AsyncClient, rec: Recorder, path: str, params: dict[str, str] | None = None
) -> httpx.Response | None:
    """GET `path`, its status (None: a transport error) and latency recorded under its path;
    the response (None: none came)."""
    t0 = time.perf_counter()
    try:
        r = await http.get(path, params=params)
    except httpx.TransportError:
        rec.add(f"GET {path}", None, (time.perf_counter() - t0) * 1000)
        return None
    rec.add(f"GET {path}", r.status_code, (time.perf_counter() - t0) * 1000)
    return r


async def poll(http: httpx.AsyncClient, rec: Recorder, stop: asyncio.Event, *, admin: bool) -> None:
    """Poll `/healthz` every second (logged in, its answer names the server process that
    answered: counted in `rec.instances`) and, logged in, the dashboard's overview every 5 s
    (as its page refreshes)."""
    admin = admin and await log_in(http, ADMIN_PASSWORD)
    tick = 0
    while not stop.is_set():
        r = await _timed_get(http, rec, "/healthz")
        with contextlib.suppress(ValueError, AttributeError):
            if r is not None and (instance := r.json().get("instance")):
                rec.instances[str(instance)] += 1
        if admin and tick % 5 == 0:
            await _timed_get(http, rec, "/api/admin/overview")
        tick += 1
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), timeout=1.0)


DASHBOARD_READS = (
    "/api/admin/participants",
    "/api/admin/results",
    "/api/admin/figures/results.png",
    "/api/admin/figures/iou-vs-reward.png",
    "/api/admin/decisions",
    "/api/admin/exports/decisions.csv",
)
"""What an experimenter watching a launch opens, in order: the participants, the results page
with its two figures, the decisions page and its CSV (for approvals). The benchmark's
participants fire the study's too_fast rule (their watch times are a tenth of the real ones), so
the results count the rule-excluded too, or there would be nothing to fit."""


async def read_dashboard(
    http: httpx.AsyncClient, rec: Recorder, stop: asyncio.Event, every_s: float
) -> None:
    """Every `every_s` seconds, log in and read `DASHBOARD_READS` one after another."""
    if not await log_in(http, ADMIN_PASSWORD):
        return
    while not stop.is_set():
        for path in DASHBOARD_READS:
            await _timed_get(http, rec, path, {"include_rule_excluded": "true"})
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), timeout=every_s)


LAG_PROBE_S = 0.05


async def watch_lag(rec: Recorder, stop: asyncio.Event) -> None:
    """How late the driver's event loop wakes from a `LAG_PROBE_S` sleep, all run long. A
    response that arrives while the loop is busy elsewhere (or the driver waits for a core)
    is read that much later, so each latency measured includes up to that much of the
    driver's own waiting: where the lag is small, the latencies are the server's."""
    while not stop.is_set():
        start = time.monotonic()
        await asyncio.sleep(LAG_PROBE_S)
        now = time.monotonic()
        rec.lags.append((now - rec.t0, 1000 * (now - start - LAG_PROBE_S)))


async def drive(
    url: str,
    n: int,
    *,
    think_s: float,
    mark_s: float | None = None,
    ramp_s: float,
    timeout_min: float,
    request_timeout: float,
    fault: tuple[float, Callable[[], None]] | None = None,
    assets: bool = True,
    dashboard_every_s: float | None = None,
    tls: ssl.SSLContext | None = None,
) -> tuple[list[Ledger], Recorder, float]:
    """Run `n` participants against `url`; returns their ledgers, the samples and the time.

    `fault`: (after how many seconds, what to do then, e.g. kill and restart the server).
    `dashboard_every_s`: also read the dashboard's pages (`read_dashboard`) so often.
    `tls`: the TLS context of an https `url` (the balancer's, `Servers.tls`).
    """
    rec = Recorder()
    timeout = httpx.Timeout(request_timeout)
    # One connection per participant, as each has their own browser.
    clients = [Browser(url, request_timeout, tls) for _ in range(n)]
    async with contextlib.AsyncExitStack() as stack:
        for c in clients:
            stack.push_async_callback(c.aclose)
        await stack.enter_async_context(_observed(url, rec, timeout, dashboard_every_s, tls))
        t0 = time.monotonic()
        deadline = t0 + timeout_min * 60
        people = [
            Person(
                c,
                rec,
                i,
                think_s=think_s,
                mark_s=mark_s,
                deadline=deadline,
                rng=random.Random(i),
                assets=assets,
            )
            for i, c in enumerate(clients)
        ]

        async def arrive(p: Person) -> Ledger:
            await asyncio.sleep(random.uniform(0, ramp_s))
            return await p.run()

        async def strike(after_s: float, act: Callable[[], None]) -> None:
            await asyncio.sleep(after_s)
            await asyncio.to_thread(act)

        faults = [asyncio.create_task(strike(*fault))] if fault else []
        ledgers = await asyncio.gather(*(arrive(p) for p in people))
        elapsed = time.monotonic() - t0
        for f in faults:
            await f
    return list(ledgers), rec, elapsed


@contextlib.asynccontextmanager
async def _observed(
    url: str,
    rec: Recorder,
    timeout: httpx.Timeout,
    dashboard_every_s: float | None,
    tls: ssl.SSLContext | None = None,
) -> AsyncIterator[None]:
    """While the block runs: `/healthz` and the overview polled, the dashboard read every
    `dashboard_every_s` if given, the driver's lag watched; all stopped at the block's end
    (the dashboard's reads after the last participant measure nothing, so they are cut)."""
    stop = asyncio.Event()
    async with contextlib.AsyncExitStack() as stack:
        verify: ssl.SSLContext | bool = tls or True
        observer = await stack.enter_async_context(
            httpx.AsyncClient(base_url=url, timeout=timeout, verify=verify)
        )
        watcher = asyncio.create_task(poll(observer, rec, stop, admin=True))
        reader = None
        if dashboard_every_s:
            experimenter = await stack.enter_async_context(
                httpx.AsyncClient(base_url=url, timeout=timeout, verify=verify)
            )
            reader = asyncio.create_task(read_dashboard(experimenter, rec, stop, dashboard_every_s))
        lag = asyncio.create_task(watch_lag(rec, stop))
        try:
            yield
        finally:
            stop.set()
            await watcher
            await lag
            if reader is not None:
                reader.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await reader


async def replay(
    url: str,
    calls: dict[int, list[Call]],
    *,
    request_timeout: float,
    dashboard_every_s: float | None = None,
    tls: ssl.SSLContext | None = None,
) -> tuple[Recorder, float]:
    """Send each participant's `calls` again to `url` (the floor app), through the same client:
    each participant arriving when they did, each request once (a retried one as often as it
    was sent), after the same pause since their previous request ended as in the run recorded
    (their thinking, watching, backing off). The health and dashboard polls run as in `drive`
    (`tls`: as there). Returns the samples and the time taken."""
    rec = Recorder()
    timeout = httpx.Timeout(request_timeout)
    async with contextlib.AsyncExitStack() as stack:
        await stack.enter_async_context(_observed(url, rec, timeout, dashboard_every_s, tls))
        t0 = time.monotonic()

        async def resend(sent: list[Call]) -> None:
            http = Browser(url, request_timeout, tls)
            stack.push_async_callback(http.aclose)
            await asyncio.sleep(sent[0].start_s)
            for before, c in zip([None, *sent], sent, strict=False):
                if before is not None:
                    await asyncio.sleep(max(0.0, c.start_s - before.end_s))
                started = time.perf_counter()
                try:
                    r = await http.request(c.method, c.path, json=c.body, headers=c.headers)
                except TransportError as exc:
                    ms = (time.perf_counter() - started) * 1000
                    rec.add(c.endpoint, None, ms, timed_out=exc.timed_out)
                else:
                    rec.add(c.endpoint, r.status_code, (time.perf_counter() - started) * 1000)

        await asyncio.gather(*(resend(sent) for sent in calls.values() if sent))
        elapsed = time.monotonic() - t0
    return rec, elapsed


# ----------------------------------------------------------------------------- the database check


def integrity(database_url: str, study_key: str, ledgers: list[Ledger]) -> dict[str, Any]:
    """Check the database against what the participants were told.

    Returns:
        `lost_or_doubled` (answers missing from, or stored twice in, the database), `problems`
        (what they are) and `balance` (per robot: participants per condition).
    """
    from app.db.models import (
        Assignment,
        Event,
        Game,
        Move,
        Participant,
        Rating,
        Study,
    )
    from app.study.flow import missing_answers
    from app.study.plan import page_plan
    from app.study.study_file import StudyConfig

    engine = create_engine(database_url)
    problems: list[str] = []
    balance: dict[str, dict[str, int]] = {}
    try:
        with Session(engine) as s:
            study = s.scalar(select(Study).where(Study.key == study_key))
            if study is None:
                return {"lost_or_doubled": len(ledgers), "problems": ["no bench study"]}
            config = StudyConfig.model_validate(study.config)
            ctx = _context(config, study.id)
            by_ext = {
                p.external_id: p
                for p in s.scalars(select(Participant).where(Participant.study_id == study.id))
            }
            plan_len = len(page_plan(config))
            for led in ledgers:
                p = by_ext.get(led.external_id)
                if p is None:
                    if led.completed or led.pages:
                        problems.append(f"{led.external_id}: entered but not stored")
                    continue
                if led.completed and p.status != "completed":
                    problems.append(f"{led.external_id}: completed but stored as {p.status}")
                if p.status != "completed":
                    continue
                if led.completion_code and p.completion_code != led.completion_code:
                    problems.append(f"{led.external_id}: another completion code")
                missing = missing_answers(s, ctx, p, before=p.page_plan[-1])
                problems += [f"{led.external_id}: missing {m}" for m in missing]
                asg_ids = [a.id for a in p.assignments]
                n_ratings = s.scalar(
                    select(func.count())
                    .select_from(Rating)
                    .where(Rating.assignment_id.in_(asg_ids))
                )
                if n_ratings != led.ratings:
                    problems.append(f"{led.external_id}: {n_ratings} ratings, sent {led.ratings}")
                n_moves = s.scalar(
                    select(func.count())
                    .select_from(Move)
                    .join(Game, Move.game_id == Game.id)
                    .where(Game.assignment_id.in_(asg_ids), Move.actor == "human")
                )
                if n_moves != led.human_moves:
                    problems.append(f"{led.external_id}: {n_moves} moves, made {led.human_moves}")
                if len(p.page_plan) != plan_len:
                    problems.append(f"{led.external_id}: a plan of {len(p.page_plan)} pages")
            # An answer stored twice logs its page twice.
            twice = s.execute(
                select(Event.participant_id, Event.page_key)
                .where(Event.study_id == study.id, Event.kind == "page_submitted")
                .group_by(Event.participant_id, Event.page_key)
                .having(func.count() > 1)
            ).all()
            problems += [f"participant row {pid}: {key} submitted twice" for pid, key in twice]
            # An object taken twice in one game: a move stored twice.
            taken_twice = s.execute(
                select(Move.game_id, Move.object_id)
                .join(Game, Move.game_id == Game.id)
                .join(Assignment, Game.assignment_id == Assignment.id)
                .join(Participant, Assignment.participant_id == Participant.id)
                .where(Participant.study_id == study.id, Move.object_id.is_not(None))
                .group_by(Move.game_id, Move.object_id)
                .having(func.count() > 1)
            ).all()
            problems += [f"game row {g}: object {o} taken twice" for g, o in taken_twice]
            cells = s.execute(
                select(Assignment.robot_id, Assignment.condition, func.count())
                .join(Participant, Assignment.participant_id == Participant.id)
                .where(Participant.study_id == study.id, Participant.status == "completed")
                .group_by(Assignment.robot_id, Assignment.condition)
            ).all()
            by_robot: dict[str, dict[str, int]] = defaultdict(dict)
            for robot, cond, count in cells:
                by_robot[robot][cond] = int(count)
            for robot in (r.id for r in config.robots):
                counts = [by_robot[robot].get(c, 0) for c in config.design.conditions]
                balance[robot] = dict(zip(config.design.conditions, counts, strict=True))
                if config.kind != "prestudy" and max(counts) - min(counts) > 1:
                    problems.append(f"{robot}: cells unbalanced {balance[robot]}")
    finally:
        engine.dispose()
    return {"lost_or_doubled": len(problems), "problems": problems, "balance": balance}


def _context(config: Any, study_id: int) -> Any:
    """A `StudyContext` good enough for `missing_answers` (it reads the config only)."""
    from app.study.flow import StudyContext
    from app.study.pages.registry import PAGES

    return StudyContext(config=config, prepared=None, study_id=study_id, registry=PAGES)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- the server


def bench_study(
    path: Path,
    base: Path,
    *,
    demonstrations: int = 2,
    conditions: list[str] | None = None,
    watch_fraction: float = 0.1,
) -> str:
    """Write the benchmark's study file (the default study, shortened to `demonstrations` per
    robot, a play counting as watched after `watch_fraction` of it, its `conditions` if given);
    returns its id."""
    from analysis.bench_fit import _dump_toml as dump_toml  # the analyses' TOML writer

    with base.open("rb") as fh:
        data = tomllib.load(fh)
    data["id"] = "bench-" + data["id"]
    data["design"].update(demonstrations=demonstrations, random_pool_size=3)
    if conditions is not None:
        data["design"]["conditions"] = conditions
    data["calibration"] = {"min_watch_fraction": watch_fraction, "clock_slack_seconds": 0.0}
    data["recruitment"].update(completion_code="BENCH-CODE")
    path.write_text(dump_toml(data))
    return str(data["id"])


def _is_loopback(url: str) -> bool:
    host = urlsplit(url).hostname or ""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@contextlib.contextmanager
def fresh_database(url: str | None, tmp: Path, *, floor: bool = False) -> Any:
    """A new, empty database: a SQLite file in `tmp` (`url` itself if it names one), or a new
    database on the PostgreSQL server of `url` (dropped afterwards). `floor`: the floor app's,
    a SQLite file in `tmp` even when `url` names one."""
    if url is None or make_url(url).get_backend_name() == "sqlite":
        if floor:
            yield f"sqlite:///{tmp / 'floor.db'}"
            return
        yield f"sqlite:///{tmp / 'bench.db'}" if url is None else url
        return
    base = make_url(url)
    name = f"calibrate_bench_{secrets.token_hex(4)}"
    admin = create_engine(base.set(database="postgres"), isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.exec_driver_sql(f'CREATE DATABASE "{name}"')
    try:
        yield base.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.exec_driver_sql(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.dispose()


def start_server(
    database_url: str,
    study: Path,
    cache_dir: Path,
    workers: int,
    log: Path,
    extra: list[str],
    port: int | None = None,
    settings: dict[str, str] | None = None,
) -> tuple[subprocess.Popen[bytes], str]:
    """`python -m app` on a free loopback port (or `port`), in a process group of its own
    (its workers too), with `settings` (`CALIBRATE_*`) added; waits until `/healthz` says ok."""
    port = port or free_port()
    # Every participant comes from 127.0.0.1: no entry limit per address.
    env = server_env(ADMIN_PASSWORD, CALIBRATE_ENTRY_LIMIT_PER_ADDRESS="0", **(settings or {}))
    more = ["--study-config", str(study), "--workers", str(workers), *extra]
    cmd = server_command(port, database_url, cache_dir, *more)
    with log.open("ab") as out:
        proc = subprocess.Popen(
            cmd, cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60 * 60  # the first start plans the bench study
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server stopped (exit {proc.returncode}); see {log}")
        try:
            if httpx.get(f"{url}/healthz", timeout=5).json().get("status") == "ok":
                return proc, url
        except (httpx.HTTPError, ValueError):
            pass
        time.sleep(0.5)
    proc.kill()
    raise RuntimeError("the server did not become ready within an hour")


def start_floor(database_url: str, workers: int, log: Path) -> tuple[subprocess.Popen[bytes], str]:
    """`python -m analysis.floor_app` on a free loopback port, started as `start_server` starts
    the study server (its own process group); waits until it answers `/healthz`."""
    port = free_port()
    cmd = [sys.executable, "-m", "analysis.floor_app", "--port", str(port)]
    cmd += ["--database-url", database_url, "--workers", str(workers)]
    with log.open("ab") as out:
        proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the floor app stopped (exit {proc.returncode}); see {log}")
        try:
            if httpx.get(f"{url}/healthz", timeout=5).json().get("status") == "ok":
                return proc, url
        except (httpx.HTTPError, ValueError):
            pass
        time.sleep(0.2)
    stop_server(proc)
    raise RuntimeError("the floor app did not become ready within 2 minutes")


@contextlib.contextmanager
def busy_processes(n: int) -> Any:
    """`n` CPU-bound processes of the benchmark's own beside the server (a busy host), stopped
    (by their ids) at the end."""
    procs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
        for _ in range(n)
    ]
    try:
        yield procs
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def stop_server(proc: subprocess.Popen[bytes]) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def tree_cpu_seconds(pid: int) -> float:
    """CPU time (user + system) of process `pid` and its descendants so far (Linux), those
    that ended and were waited for too (their parents' `cutime` and `cstime`): a child that
    ends between two readings (the start-up planning's) takes its CPU along otherwise, and the
    difference could come out below zero."""
    parent: dict[int, int] = {}
    cpu: dict[int, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        child = int(stat.parent.name)
        parent[child] = int(fields[1])
        cpu[child] = sum(int(f) for f in fields[11:15]) / tick
    total = 0.0
    for p, t in cpu.items():
        q = p
        while q not in (pid, 0, 1) and q in parent:
            q = parent[q]
        total += t if q == pid else 0.0
    return total


class Server:
    """The server this benchmark started, which `kill_and_restart` can `kill -9`."""

    def __init__(
        self,
        database_url: str,
        study: Path,
        cache_dir: Path,
        workers: int,
        log: Path,
        extra: list[str] | None = None,
    ):
        self.args: tuple[str, Path, Path, int, Path, list[str]]
        self.args = (database_url, study, cache_dir, workers, log, extra or [])
        self.proc, self.url = start_server(*self.args)
        self.port = int(urlsplit(self.url).port or 0)
        self.cpu_s = 0.0  # of the processes killed, since `mark`
        self._mark = 0.0
        self.outage_s: float | None = None

    def mark(self) -> None:
        """Count the server's CPU from now on."""
        self._mark = tree_cpu_seconds(self.proc.pid)

    def cpu_since_mark(self) -> float:
        return self.cpu_s + tree_cpu_seconds(self.proc.pid) - self._mark

    def kill_and_restart(self) -> None:
        """`kill -9` every server process, then start again on the same database and port."""
        t0 = time.monotonic()
        self.cpu_s += tree_cpu_seconds(self.proc.pid) - self._mark
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        self.proc, _ = start_server(*self.args, port=self.port)
        self.outage_s = time.monotonic() - t0
        self.mark()

    def stop(self) -> None:
        stop_server(self.proc)


Started = tuple[subprocess.Popen[bytes], str]
"""A server started (`start_server`, `start_floor`): its process and its address."""
_ACCESS_LINE = re.compile(r'^INFO: +\S+ - "[A-Z]+ (\S+) HTTP/[0-9.]+" \d{3}', re.MULTILINE)


class Servers:
    """`n` servers started one after another by `start(log, settings)` (each its own process
    and port, writing to `log`), and, when `balanced`, Caddy in front of them
    (`analysis.proxy`: the production Caddyfile, TLS from Caddy's own authority), its requests
    taking turns between them: two hosts' worth on one. `url` is Caddy's (or the one server's),
    `tls` the context that trusts Caddy's authority only. Behind Caddy each server is given the
    settings of one behind a proxy (Caddy's address trusted, Caddy's address as its public one).
    """

    def __init__(
        self,
        n: int,
        folder: Path,
        start: Callable[[Path, dict[str, str]], Started],
        *,
        balanced: bool,
        name: str = "server",
    ) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.proxy = Caddy(folder / "caddy", free_port()) if balanced else None
        settings: dict[str, str] = {}
        if self.proxy is not None:
            settings["CALIBRATE_TRUSTED_PROXIES"] = "127.0.0.1"
            settings["CALIBRATE_PUBLIC_URL"] = self.proxy.url
        self.logs = [folder / f"{name}-{i + 1}.log" for i in range(n)]
        self.started: list[Started] = []
        try:
            # One after another: the first migrates the new database and plans the study into
            # the shared cache, which two starting at once would both set out to do.
            for log in self.logs:
                self.started.append(start(log, settings))
            if self.proxy is not None:
                self.proxy.start([urlsplit(url).netloc for _, url in self.started])
        except BaseException:
            self.stop()
            raise
        self.url = self.proxy.url if self.proxy is not None else self.started[0][1]
        self.tls = self.proxy.ssl_context() if self.proxy is not None else None
        self._mark: list[float] = []
        self.cpu_s: list[float] = []  # each server's since `mark`, then Caddy's (if any)
        self.outage_s: float | None = None  # nothing is killed here

    def _cpu(self) -> list[float]:
        pids = [proc.pid for proc, _ in self.started]
        if self.proxy is not None and self.proxy.proc is not None:
            pids.append(self.proxy.proc.pid)
        return [tree_cpu_seconds(pid) for pid in pids]

    def mark(self) -> None:
        """Count the servers' CPU (and Caddy's) from now on."""
        self._mark = self._cpu()

    def cpu_since_mark(self) -> float:
        """The servers' CPU seconds since `mark` (not Caddy's: `split`)."""
        self.cpu_s = [b - a for a, b in zip(self._mark, self._cpu(), strict=True)]
        return sum(self.cpu_s[: len(self.started)])

    def stop(self) -> None:
        for proc, _ in self.started:
            stop_server(proc)
        if self.proxy is not None:
            self.proxy.stop()

    def split(self, requests: int) -> dict[str, Any]:
        """After `stop`: per server, its address, the requests it answered (its access log's
        lines, `/healthz` left out: Caddy's health checks go there too) and its share, its CPU
        seconds since `mark`; Caddy's CPU seconds, in all and per one of the `requests` the
        driver sent (as `add_cpu` counts the servers')."""
        served = [
            sum(not path.startswith("/healthz") for path in _ACCESS_LINE.findall(log.read_text()))
            for log in self.logs
        ]
        out: dict[str, Any] = {
            "instances": [
                {
                    "address": urlsplit(url).netloc,
                    "requests": n,
                    "share": round(n / max(1, sum(served)), 3),
                    "cpu_s": round(cpu, 1),
                }
                for (_, url), n, cpu in zip(self.started, served, self.cpu_s, strict=False)
            ]
        }
        if self.proxy is not None and len(self.cpu_s) > len(self.started):
            caddy = self.cpu_s[-1]
            out["caddy_cpu_s"] = round(caddy, 1)
            out["caddy_cpu_ms_per_request"] = round(1000 * caddy / max(1, requests), 2)
        return out


# ----------------------------------------------------------------------------- report


def summarise(
    n: int, ledgers: list[Ledger], rec: Recorder, check: dict[str, Any], database: str
) -> dict[str, Any]:
    traffic = summarise_traffic(rec)
    return {
        "participants": n,
        "completed": sum(led.completed for led in ledgers),
        **{k: traffic.pop(k) for k in ("p50_ms", "p95_ms", "p99_ms", "max_ms", "requests")},
        "api": traffic.pop("api"),
        "status_counts": traffic.pop("status_counts"),
        "transport_errors": traffic.pop("transport_errors"),
        "timeouts": traffic.pop("timeouts"),
        "lost_or_doubled": int(check["lost_or_doubled"]),
        "database": database,
        "endpoints": traffic.pop("endpoints"),
        "balance": check.get("balance", {}),
        "problems": check.get("problems", [])[:50],
        "errors": [led.error for led in ledgers if led.error][:50],
        **traffic,
    }


def summarise_traffic(rec: Recorder) -> dict[str, Any]:
    """The figures of the requests `rec` recorded: the participants' latencies (and the API
    requests' alone), the statuses, per endpoint, the requests by method, the timeline."""
    statuses: Counter[str] = Counter(str(s.status) for s in rec.samples if s.status is not None)
    endpoints: dict[str, Any] = {}
    by: dict[str, list[Sample]] = defaultdict(list)
    for s in rec.samples:
        by[s.endpoint].append(s)
    for ep, ss in sorted(by.items()):
        endpoints[ep] = {
            "count": len(ss),
            **_stats([s.ms for s in ss if s.status is not None]),
            "status_counts": dict(Counter(str(s.status) for s in ss if s.status is not None)),
            "transport_errors": sum(s.status is None for s in ss),
        }
    participant = [s for s in rec.samples if not s.endpoint.startswith("GET /healthz")]
    participant = [s for s in participant if "/api/admin/" not in s.endpoint]
    return {
        **_stats([s.ms for s in participant if s.status is not None]),
        "requests": len(participant),
        # The API requests alone (the figures above include the files browsers fetch).
        "api": {
            "requests": len(api := [s for s in participant if " /api/" in s.endpoint]),
            **_stats([s.ms for s in api if s.status is not None]),
        },
        "status_counts": dict(statuses),
        "transport_errors": sum(s.status is None for s in rec.samples),
        # of which time-outs; the rest are connections closed or refused (a kept-alive
        # connection the server closed just as the client reused it is retried at once)
        "timeouts": sum(s.timed_out for s in rec.samples),
        "endpoints": endpoints,
        # the participant requests by method (the same in a run and its replay on the floor)
        "methods": dict(Counter(s.endpoint.split(" ", 1)[0] for s in participant)),
        "driver_lag": _stats([ms for _, ms in rec.lags]),
        "timeline": _timeline(participant, rec.lags),
    }


def add_cpu(
    out: dict[str, Any], requests: int, driver_cpu: float, server_cpu: float | None
) -> None:
    """Add to `out` the CPU seconds of this driver and the server (None: not started here), in
    all and per request, and the load average."""
    n = max(1, requests)
    out["driver_cpu_s"] = round(driver_cpu, 1)
    out["driver_cpu_ms_per_request"] = round(1000 * driver_cpu / n, 2)
    if server_cpu is not None:
        out["server_cpu_s"] = round(server_cpu, 1)
        out["server_cpu_ms_per_request"] = round(1000 * server_cpu / n, 2)
    out["load_average"] = [round(x, 2) for x in os.getloadavg()]


def passed(out: dict[str, Any]) -> bool:
    """Every participant completed, nothing lost or doubled, no 5xx; behind the balancer, every
    server answered some; and the floor (if run) answered every request it was sent (else its
    CPU per request means little)."""
    bad = sum(int(k) >= 500 for k in out["status_counts"])
    for run in (out, out.get("floor", {})):
        bad += sum(i["requests"] == 0 for i in run.get("balancer", {}).get("instances", []))
    if "floor" in out:
        f = out["floor"]
        bad += f["transport_errors"] + sum(n for k, n in f["status_counts"].items() if k != "200")
    return out["completed"] == out["participants"] and not out["lost_or_doubled"] and not bad


TIMELINE_S = 15.0


def _timeline(samples: list[Sample], lags: list[tuple[float, float]]) -> list[dict[str, float]]:
    """The participant requests by `TIMELINE_S` window of the run: when the slow ones came
    (the arrivals' burst, or later), and the driver's own lag then (`lag_p99_ms`)."""
    windows: dict[int, list[Sample]] = defaultdict(list)
    for s in samples:
        if s.status is not None:
            windows[int(s.at_s // TIMELINE_S)].append(s)
    late: dict[int, list[float]] = defaultdict(list)
    for at, ms in lags:
        late[int(at // TIMELINE_S)].append(ms)
    return [
        {
            "from_s": k * TIMELINE_S,
            "per_s": round(len(ss) / TIMELINE_S, 1),
            "api_per_s": round(sum(" /api/" in s.endpoint for s in ss) / TIMELINE_S, 1),
            **_stats([s.ms for s in ss]),
            "lag_p99_ms": _stats(late[k])["p99_ms"],
        }
        for k, ss in sorted(windows.items())
    ]


def print_report(out: dict[str, Any], elapsed: float) -> None:
    print(
        f"{out['participants']} participants on {out['database']}: {out['completed']} completed "
        f"in {elapsed:.0f} s; {out['requests']} participant requests "
        f"({out['requests'] / max(elapsed, 1e-9):.0f}/s)"
    )
    print(
        f"all participant requests: p50 {out['p50_ms']} ms, p95 {out['p95_ms']} ms, "
        f"p99 {out['p99_ms']} ms, max {out['max_ms']} ms"
    )
    a = out["api"]
    print(
        f"of which {a['requests']} API requests: p50 {a['p50_ms']} ms, p95 {a['p95_ms']} ms, "
        f"p99 {a['p99_ms']} ms, max {a['max_ms']} ms"
    )
    print(
        f"statuses {out['status_counts']}, transport errors {out['transport_errors']} "
        f"(time-outs {out['timeouts']})"
    )
    print(f"{'endpoint':58s} {'n':>6s} {'p50':>7s} {'p95':>7s} {'p99':>7s} {'max':>7s}  statuses")
    for ep, e in out["endpoints"].items():
        print(
            f"{ep:58s} {e['count']:6d} {e['p50_ms']:7.1f} {e['p95_ms']:7.1f} {e['p99_ms']:7.1f} "
            f"{e['max_ms']:7.1f}  {e['status_counts']} {e['transport_errors'] or ''}"
        )
    print(
        f"{'from (s)':>8s} {'req/s':>6s} {'API/s':>6s} {'p50':>7s} {'p99':>7s} {'max':>7s} "
        f"{'lag p99':>8s}"
    )
    for w in out["timeline"]:
        print(
            f"{w['from_s']:8.0f} {w['per_s']:6.1f} {w['api_per_s']:6.1f} {w['p50_ms']:7.1f} "
            f"{w['p99_ms']:7.1f} {w['max_ms']:7.1f} {w['lag_p99_ms']:8.1f}"
        )
    g = out["driver_lag"]
    print(
        f"the driver's own lag (its event loop, late by): p50 {g['p50_ms']} ms, "
        f"p99 {g['p99_ms']} ms, max {g['max_ms']} ms"
    )
    print(f"integrity: {out['lost_or_doubled']} lost or doubled; cells {out['balance']}")
    if "restart" in out:
        r = out["restart"]
        print(f"kill -9 after {r['killed_after_s']} s; back (healthy) after {r['outage_s']} s")
    server = f"server {out['server_cpu_ms_per_request']} ms, " if "server_cpu_s" in out else ""
    print(
        f"CPU per request: {server}this driver {out['driver_cpu_ms_per_request']} ms; "
        f"load average {out['load_average']}"
    )
    if "balancer" in out:
        print(f"through Caddy: {_split_line(out['balancer'])}")
        print(f"/healthz polls answered by: {out['balancer']['health_polls']}")
    if "floor" in out:
        f, a = out["floor"], out["floor"]["api"]
        print(
            f"floor (analysis.floor_app, the same requests replayed): {f['requests']} participant "
            f"requests in {f['elapsed_s']:.0f} s: p50 {f['p50_ms']} ms, p99 {f['p99_ms']} ms, "
            f"max {f['max_ms']} ms; API p50 {a['p50_ms']} ms, p99 {a['p99_ms']} ms; "
            f"statuses {f['status_counts']}, transport errors {f['transport_errors']}"
        )
        print(f"requests by method: app {out['methods']}, floor {f['methods']}")
        print(
            f"server CPU per request: app {out['server_cpu_ms_per_request']} ms, floor "
            f"{f['server_cpu_ms_per_request']} ms, ratio {out['cpu_ratio']} (target <= 2.0)"
        )
        if "balancer" in f:
            print(f"floor through Caddy: {_split_line(f['balancer'])}")
    if "profile" in out:
        prof = out["profile"]
        shares = ", ".join(f"{g} {share:.0%}" for g, _, share in prof["by_group"][:8])
        print(f"where the server's CPU went ({prof['samples']} py-spy samples): {shares}")
        print(f"  python -m analysis.cpu_profile {prof['file']}  prints the whole table")
    for p in out["problems"]:
        print(f"  problem: {p}")
    for e in out["errors"][:10]:
        print(f"  participant error: {e}")


def _split_line(b: dict[str, Any]) -> str:
    """How the requests split between the servers behind Caddy, and Caddy's CPU."""
    each = ", ".join(
        f"{i['address']} {i['requests']} requests ({100 * i['share']:.0f}%, CPU {i['cpu_s']} s)"
        for i in b["instances"]
    )
    caddy = b.get("caddy_cpu_ms_per_request")
    return f"{each}; Caddy's CPU {caddy} ms per request" if caddy is not None else each


def add_run_arguments(parser: argparse.ArgumentParser, *, ramp_s: float) -> None:
    """The options of a run that this benchmark and `analysis.bench_adaptive` share: the server,
    its database and study, the arrivals' spread (default `ramp_s`), the deadlines, the JSON."""
    parser.add_argument("--database-url", help="SQLite file or PostgreSQL server to use")
    parser.add_argument("--workers", type=int, default=1, help="server processes (default 1)")
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--ramp-seconds", type=float, default=ramp_s, help="arrivals spread (s)")
    parser.add_argument("--timeout-minutes", type=float, default=20.0, help="deadline (min)")
    parser.add_argument("--request-timeout", type=float, default=30.0, help="per request (s)")
    parser.add_argument(
        "--cache-dir", type=Path, default=REPO / ".calibrate_cache", help="planner cache"
    )
    parser.add_argument("--study-config", type=Path, default=DEFAULT_STUDY, help="base study")


def parse_arguments(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line's options, checked (a bad one exits 2 with a line naming it)."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis.bench_server", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--participants", type=int, required=True, help="participants at once")
    parser.add_argument("--url", help="a running server on 127.0.0.1 instead of starting one")
    parser.add_argument(
        "--think-seconds",
        type=float,
        default=5.0,
        help="mean pause between a participant's actions (s; people take longer)",
    )
    add_run_arguments(parser, ramp_s=30.0)
    parser.add_argument(
        "--no-assets",
        action="store_true",
        help="send only the API requests, not the study page's files, recordings and models "
        "that browsers also fetch from the server",
    )
    parser.add_argument(
        "--dashboard-every",
        type=float,
        metavar="SECONDS",
        help="an experimenter also reads the participants, the results page with its figures, "
        "the decisions and decisions.csv, one after another, every SECONDS",
    )
    parser.add_argument(
        "--kill-after",
        type=float,
        help="kill -9 the server this many seconds into the run, then start it again on the "
        "same database and port (the participants retry as browsers do)",
    )
    parser.add_argument(
        "--demonstrations",
        type=int,
        default=2,
        help="demonstrations per robot in the bench study (1..10, default 2)",
    )
    parser.add_argument(
        "--real-watch-time",
        action="store_true",
        help="a demonstration counts as watched after its real length (default: a tenth)",
    )
    parser.add_argument(
        "--busy",
        type=int,
        default=0,
        metavar="N",
        help="run N CPU-bound processes of the benchmark's own beside the server all run long",
    )
    parser.add_argument(
        "--floor",
        action="store_true",
        help="then send the same requests, paced the same, to a minimal app on the same stack "
        "(analysis.floor_app) and report the ratio of the servers' CPU per request",
    )
    parser.add_argument(
        "--instances",
        type=int,
        metavar="N",
        help="run N independent servers (each with --workers processes, its own port) on the "
        "one database behind Caddy (docs/deploy/Caddyfile, HTTPS), and send everything "
        "through Caddy (the floor too); N >= 2 needs a PostgreSQL --database-url",
    )
    parser.add_argument(
        "--profile",
        type=Path,
        metavar="FILE",
        help="sample the study server's processes with py-spy while the participants run "
        "(start-up excluded) into FILE, and report where its CPU went (analysis.cpu_profile)",
    )
    args = parser.parse_args(argv)
    if args.profile is not None:
        if args.url or args.instances:
            parser.error(
                "--profile samples a single server started here: not with --url or --instances"
            )
        if cpu_profile.py_spy() is None:
            parser.error("--profile needs py-spy (pip install -e '.[test]')")
    if args.participants < 1 or args.workers < 1:
        parser.error("--participants and --workers must be at least 1")
    if args.think_seconds < 0 or args.ramp_seconds < 0 or args.request_timeout <= 0:
        parser.error("--think-seconds, --ramp-seconds must be >= 0, --request-timeout > 0")
    if args.url and not _is_loopback(args.url):
        parser.error("--url: load is only ever sent to this machine (127.0.0.1)")
    if args.url and not args.database_url:
        parser.error("--url needs --database-url too, for the integrity check")
    if args.dashboard_every is not None and args.dashboard_every <= 0:
        parser.error("--dashboard-every must be more than 0 seconds")
    if args.kill_after is not None and (args.url or args.kill_after <= 0):
        parser.error("--kill-after needs a server started here (no --url) and seconds > 0")
    if not 1 <= args.demonstrations <= 10:
        parser.error("--demonstrations must be from 1 to 10 (the study file's range)")
    if args.busy < 0:
        parser.error("--busy must be 0 or more processes")
    if args.floor and (args.url or args.kill_after is not None):
        parser.error("--floor compares a clean run started here: not with --url or --kill-after")
    if args.instances is not None:
        if not 1 <= args.instances <= 8:
            parser.error("--instances must be from 1 to 8")
        if args.url or args.kill_after is not None:
            parser.error("--instances starts its servers here: not with --url or --kill-after")
        try:
            backend = make_url(args.database_url).get_backend_name() if args.database_url else None
        except ArgumentError:
            parser.error(f"--database-url {args.database_url!r} is not a database URL")
        if args.instances > 1 and backend != "postgresql":
            parser.error("--instances 2 or more share one database: a PostgreSQL --database-url")
        if shutil.which("caddy") is None:
            parser.error("--instances needs Caddy on PATH (Debian: apt-get install caddy)")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_arguments(argv)
    # A stop (timeout, kill) unwinds normally, so the server started here is stopped too.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    with tempfile.TemporaryDirectory(prefix="calibrate-bench-") as tmp_name:
        tmp = Path(tmp_name)
        study_path = tmp / "bench_study.toml"
        key = bench_study(
            study_path,
            args.study_config,
            demonstrations=args.demonstrations,
            watch_fraction=1.0 if args.real_watch_time else 0.1,
        )
        server: Server | Servers | None = None
        tls = None
        with contextlib.ExitStack() as stack:
            if args.url:
                url, db_url = args.url.rstrip("/"), args.database_url
                key = _served_study_key(url)
            elif args.instances:
                db_url = stack.enter_context(fresh_database(args.database_url, tmp))

                def start(log: Path, settings: dict[str, str]) -> Started:
                    cache, workers = args.cache_dir, args.workers
                    return start_server(db_url, study_path, cache, workers, log, [], None, settings)

                server = Servers(args.instances, tmp, start, balanced=True)
                url, tls = server.url, server.tls
            else:
                db_url = stack.enter_context(fresh_database(args.database_url, tmp))
                log = tmp / "server.log"
                server = Server(db_url, study_path, args.cache_dir, args.workers, log)
                url = server.url
            fault = None
            if isinstance(server, Server) and args.kill_after:
                fault = (args.kill_after, server.kill_and_restart)
            stack.enter_context(busy_processes(args.busy))
            try:
                if server:
                    server.mark()
                cpu0 = time.process_time()
                sampling: contextlib.AbstractContextManager[None] = contextlib.nullcontext()
                if args.profile is not None and isinstance(server, Server):
                    sampling = cpu_profile.record(server.proc.pid, args.profile)
                with sampling:
                    ledgers, rec, elapsed = asyncio.run(
                        drive(
                            url,
                            args.participants,
                            think_s=args.think_seconds,
                            ramp_s=args.ramp_seconds,
                            timeout_min=args.timeout_minutes,
                            request_timeout=args.request_timeout,
                            fault=fault,
                            assets=not args.no_assets,
                            dashboard_every_s=args.dashboard_every,
                            tls=tls,
                        )
                    )
                driver_cpu = time.process_time() - cpu0
                server_cpu = server.cpu_since_mark() if server else None
                load = os.getloadavg()  # at the run's end, not after the floor's
            finally:
                if server is not None:
                    server.stop()
            balancer = None
            if isinstance(server, Servers):  # read its logs before the folder goes
                balancer = {**server.split(len(rec.samples)), "health_polls": dict(rec.instances)}
            floor = None
            if args.floor:
                floor_db = stack.enter_context(fresh_database(args.database_url, tmp, floor=True))
                floor = run_floor(floor_db, args.workers, tmp / "floor", rec, args)
            check = integrity(db_url, key, ledgers)
            database = make_url(db_url).get_backend_name()
    out = summarise(args.participants, ledgers, rec, check, database)
    add_cpu(out, len(rec.samples), driver_cpu, server_cpu)
    out["load_average"] = [round(x, 2) for x in load]
    out["demonstrations"] = args.demonstrations
    out["watch_fraction"] = 1.0 if args.real_watch_time else 0.1
    out["busy"] = args.busy
    out["elapsed_s"] = round(elapsed, 1)
    if server and server.outage_s is not None:
        out["restart"] = {"killed_after_s": args.kill_after, "outage_s": round(server.outage_s, 1)}
    if balancer is not None:
        out["balancer"] = balancer
    if args.profile is not None:
        profile = cpu_profile.read(args.profile)
        out["profile"] = {
            "file": str(args.profile),
            "samples": profile.samples,
            "by_group": [[g, n, round(profile.share(n), 4)] for g, n in profile.by_group],
            "top_functions": [[f, n] for f, n in profile.by_function[:25]],
        }
    if floor is not None:
        out["floor"] = floor
        out["cpu_ratio"] = round(
            out["server_cpu_ms_per_request"] / max(floor["server_cpu_ms_per_request"], 1e-9), 2
        )
    print_report(out, elapsed)
    if args.json:
        write_json(args.json, out)
    return 0 if passed(out) else 1


def run_floor(
    database_url: str, workers: int, folder: Path, recorded: Recorder, args: argparse.Namespace
) -> dict[str, Any]:
    """Replay the participants' requests `recorded` against the floor app (`analysis.floor_app`,
    with `workers` processes on `database_url`; `--instances` of it behind Caddy as the study
    server was); its figures, with its server's CPU (and how the requests split, Caddy's CPU)."""
    balanced = bool(args.instances)
    floor = Servers(
        args.instances or 1,
        folder,
        lambda log, _settings: start_floor(database_url, workers, log),
        balanced=balanced,
        name="floor",
    )
    try:
        floor.mark()
        cpu0 = time.process_time()
        rec, elapsed = asyncio.run(
            replay(
                floor.url,
                recorded.calls,
                request_timeout=args.request_timeout,
                dashboard_every_s=args.dashboard_every,
                tls=floor.tls,
            )
        )
        driver_cpu = time.process_time() - cpu0
        server_cpu = floor.cpu_since_mark()
    finally:
        floor.stop()
    out = summarise_traffic(rec)
    out["elapsed_s"] = round(elapsed, 1)
    add_cpu(out, len(rec.samples), driver_cpu, server_cpu)
    if balanced:
        out["balancer"] = floor.split(len(rec.samples))
    return out


def _served_study_key(url: str) -> str:
    r = httpx.get(f"{url}/healthz", timeout=10)
    key: str = r.json()["study"]
    return key


if __name__ == "__main__":
    sys.exit(main())
