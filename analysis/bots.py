"""Scripted participants that take the study through its real HTTP API.

    python -m analysis.bots --url http://127.0.0.1:8000 --n 20 [--concurrency 5]

oTree-style: a bot is a script of page + answer steps, one per page kind, found in the page's
folder (`app/study/pages/<kind>/bot.py`, `app.study.pages.bot_steps`). For every page it first
sends answers that the server must refuse (wrong types, unknown fields, out-of-range values,
the wrong page, a demonstration ended too early, a reused submission id) and checks each gets
the expected 4xx, then sends a valid answer and checks the server moves it to the next page,
which comes with the answer (as the browser shows it, without reading the page again). Bots
enter without platform parameters, as pilots, so they never count towards the live study's
balance.

The last line printed is `completed K/N`; the exit status is non-zero when any response was
not the one expected or any bot did not complete.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import httpx

from analysis.driver import (
    ANSWER,
    ENTRY,
    PAGE,
    PLAY_END,
    PLAYS,
    Backoff,
    Visitor,
    answer_body,
    submission_id,
)
from app.study.pages.bot_steps import (
    GOOD_BROWSER,
    RETRY_SECONDS,
    BotStep,
    UnexpectedResponseError,
    band_drawing,
    bot_steps,
)

__all__ = [
    "CASES",
    "GOOD_BROWSER",
    "BotResult",
    "UnexpectedResponseError",
    "band_drawing",
    "main",
    "run_bots",
]

Case = Literal["diligent", "retrier", "sloppy"]
CASES: tuple[Case, ...] = ("diligent", "retrier", "sloppy")
"""diligent answers right away; retrier sends every answer twice (idempotency); sloppy first
fails the comprehension question and answers the attention check wrongly."""


@dataclass
class BotResult:
    """How one bot fared."""

    index: int
    case: Case
    completed: bool = False
    completion_code: str | None = None
    pages: list[str] = field(default_factory=list)
    refused_as_expected: int = 0
    error: str | None = None


class Bot:
    """One scripted participant."""

    def __init__(
        self,
        base_url: str,
        index: int,
        case: Case,
        *,
        watch_fraction: float,
        timeout: float,
        steps: dict[str, BotStep],
    ) -> None:
        self.http = httpx.Client(base_url=base_url, timeout=timeout)
        self.index = index
        self.steps = steps
        self.result = BotResult(index=index, case=case)
        self.case = case
        self.watch_fraction = watch_fraction
        self.visitor = Visitor(bot=True)  # a pilot: no study link
        self.reached = False

    # -- requests (`app.study.pages.bot_steps.BotDriver`) ----------------------------------

    def sid(self) -> str:
        """A new submission id."""
        return submission_id()

    def _call(
        self, method: str, path: str, body: dict[str, Any] | None, *, auth: bool = True
    ) -> httpx.Response:
        headers = self.visitor.auth() if auth else {}
        # Busy (503), unreachable (a restart) or dropped by a proxy whose server went away
        # (502, 504): retry as the browser does, with back-off and the same body (so the same
        # submission id), for up to RETRY_SECONDS. A 500 is reported, not retried: it is a bug.
        backoff = Backoff()
        while True:
            r: httpx.Response | None = None
            try:
                r = self.http.request(method, path, json=body, headers=headers)
            except httpx.TransportError as exc:
                if not self.reached:  # a server never reached is not restarting: no wait
                    raise UnexpectedResponseError(f"{method} {path}: no server there") from exc
            else:
                self.reached = True
                if r.status_code not in (502, 503, 504):
                    return r
            if backoff.waited >= RETRY_SECONDS:
                waited = backoff.waited
                raise UnexpectedResponseError(f"{method} {path}: no answer after {waited:.0f} s")
            time.sleep(backoff.pause(r))

    def ok(self, method: str, path: str, body: dict[str, Any] | None = None) -> dict[str, Any]:
        """A request that must succeed."""
        r = self._call(method, path, body)
        if r.status_code != 200:
            raise UnexpectedResponseError(
                f"{method} {path}: expected 200, got {r.status_code}: {r.text[:300]}"
            )
        data: dict[str, Any] = r.json()
        return data

    def refused(
        self,
        method: str,
        path: str,
        body: dict[str, Any] | None,
        status: int,
        *,
        auth: bool = True,
    ) -> None:
        """A request that must be refused with `status` and a message."""
        r = self._call(method, path, body, auth=auth)
        detail = (
            r.json().get("detail")
            if r.headers.get("content-type", "").startswith("application/json")
            else None
        )
        if r.status_code != status or not detail:
            raise UnexpectedResponseError(
                f"{method} {path} {body!r:.200}: expected {status} with a message, "
                f"got {r.status_code}: {r.text[:300]}"
            )
        self.result.refused_as_expected += 1

    def page(self) -> dict[str, Any]:
        """The current page."""
        return self.ok("GET", PAGE)

    def submit(self, page: dict[str, Any], data: dict[str, Any]) -> dict[str, Any]:
        """Submit `data` for `page`; the retrier sends it twice and compares."""
        body = answer_body(data, visible_ms=1000)
        path = ANSWER.format(key=page["key"])
        first = self.ok("POST", path, body)
        if self.case == "retrier":
            again = self.ok("POST", path, body)
            if again != first:
                raise UnexpectedResponseError(f"retried submission answered {again} != {first}")
            changed = {**body, "data": {**data, "__changed": 1}}
            self.refused("POST", path, changed, 409)
        return first

    def advance(self, page: dict[str, Any], data: dict[str, Any]) -> dict[str, Any]:
        """Submit and check the server moved on by exactly one page; the next page."""
        return self.moved_on(page, self.submit(page, data))

    def moved_on(self, page: dict[str, Any], answer: dict[str, Any]) -> dict[str, Any]:
        """The page an answer to `page` came back with, checked to be the one after it."""
        if not answer["advanced"]:
            raise UnexpectedResponseError(f"{page['key']}: not advanced: {answer}")
        # As the browser does: an answer the server could not show the next page with (it
        # logged why) is followed by a read of the page.
        nxt: dict[str, Any] = answer.get("page") or self.page()
        if nxt["key"] != answer["next_page"] or nxt["step"] != page["step"] + 1:
            raise UnexpectedResponseError(
                f"after {page['key']} expected {answer['next_page']} at step "
                f"{page['step'] + 1}, got {nxt['key']} at {nxt['step']}"
            )
        return nxt

    def bad(self, page: dict[str, Any], data: dict[str, Any], status: int = 422) -> None:
        """A page answer the server must refuse."""
        self.refused("POST", ANSWER.format(key=page["key"]), answer_body(data), status)

    # -- the script -----------------------------------------------------------------------

    def run(self) -> BotResult:
        """Take the study from entry to the completion code."""
        try:
            self._run()
        except (UnexpectedResponseError, httpx.HTTPError, KeyError, ValueError) as exc:
            self.result.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.http.close()
        return self.result

    def _run(self) -> None:
        self.refused("POST", ENTRY, {"token": "short", "params": {}}, 422)
        self.refused("GET", PAGE, None, 401, auth=False)
        entry = self.visitor.entry()
        first = self.ok("POST", ENTRY, entry)
        again = self.ok("POST", ENTRY, entry)  # a retried entry is the same
        if again["participant_id"] != first["participant_id"] or not again["resumed"]:
            raise UnexpectedResponseError("a retried entry made a new participant")
        page = self.page()
        while page["kind"] != "complete":
            self.result.pages.append(page["key"])
            if page["kind"] not in self.steps:
                raise UnexpectedResponseError(f"unexpected page {page['key']} ({page['kind']})")
            page = self.steps[page["kind"]](self, page)
        code = page["content"]["completion_code"]
        if not code:
            raise UnexpectedResponseError("the completion page shows no code")
        self.bad(page, {}, 409)  # nothing can be submitted after completion
        self.result.completion_code = code
        self.result.completed = True

    def watch(self, demo: dict[str, Any], fraction: float) -> None:
        """Play a demonstration and end the play once it has run long enough."""
        i = demo["index"]
        started = self.ok("POST", PLAYS.format(i=i), {"submission_id": submission_id()})
        end = PLAY_END.format(i=i, n=started["number"])
        need = demo["duration_s"] * fraction
        if need > 1.5:  # ending at once must be refused when watching takes a while
            self.refused("POST", end, {"submission_id": submission_id()}, 409)
        time.sleep(need * self.watch_fraction)
        for _ in range(20):
            r = self._call("POST", end, {"submission_id": submission_id()})
            if r.status_code == 200:
                return
            if r.status_code != 409 or "not finished" not in r.text:
                raise UnexpectedResponseError(f"ending a play: {r.status_code} {r.text}")
            time.sleep(0.3)
        raise UnexpectedResponseError("a play never counted as watched")


def run_bots(
    url: str,
    n: int,
    *,
    concurrency: int = 4,
    watch_fraction: float = 1.0,
    timeout: float = 30.0,
    pages: tuple[tuple[Path, str], ...] = (),
) -> list[BotResult]:
    """Run `n` bots, `concurrency` at a time, cycling through the cases (`pages`: further
    page folders, each with its package, whose kinds' bot steps the bots also take)."""
    cases = itertools.cycle(CASES)
    steps = bot_steps(*pages)
    bots = [
        Bot(url, i, next(cases), watch_fraction=watch_fraction, timeout=timeout, steps=steps)
        for i in range(n)
    ]
    with ThreadPoolExecutor(max_workers=max(1, concurrency)) as pool:
        return list(pool.map(Bot.run, bots))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analysis.bots", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--url", required=True, help="the study server, e.g. http://127.0.0.1:8000")
    parser.add_argument("--n", type=int, default=1, help="how many bots (default 1)")
    parser.add_argument("--concurrency", type=int, default=4, help="bots at once (default 4)")
    parser.add_argument(
        "--watch-fraction",
        type=float,
        default=1.0,
        help="fraction of each demonstration's required watch time to wait before ending it "
        "(the server's check still applies; default 1)",
    )
    args = parser.parse_args(argv)
    if args.n < 1 or args.concurrency < 1:
        parser.error("--n and --concurrency must be at least 1")
    results = run_bots(
        args.url.rstrip("/"),
        args.n,
        concurrency=args.concurrency,
        watch_fraction=args.watch_fraction,
    )
    for r in results:
        status = f"completed, code {r.completion_code}" if r.completed else f"FAILED: {r.error}"
        print(
            f"bot {r.index:3d} {r.case:8s} {len(r.pages):3d} pages, "
            f"{r.refused_as_expected:3d} refusals as expected: {status}"
        )
    done = sum(r.completed for r in results)
    print(f"completed {done}/{len(results)}")
    return 0 if done == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
