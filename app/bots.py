"""Scripted participants that take the study through its real HTTP API.

    python -m app.bots --url http://127.0.0.1:8000 --n 20 [--concurrency 5]

oTree-style: a bot is a script of page + answer steps. For every page it first sends answers
that the server must refuse (wrong types, unknown fields, out-of-range values, the wrong page,
a demonstration ended too early, a reused submission id) and checks each gets the expected 4xx,
then sends a valid answer and checks the server moves it to the next page, which comes with
the answer (as the browser shows it, without reading the page again). Bots enter without
platform parameters, as pilots, so they never count towards the live study's balance.

The last line printed is `completed K/N`; the exit status is non-zero when any response was
not the one expected or any bot did not complete.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import itertools
import secrets
import sys
import time
import uuid
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal

import httpx

RETRY_SECONDS = 180.0
"""How long a bot keeps retrying a request the server cannot take (a restart takes a while)."""
Case = Literal["diligent", "retrier", "sloppy"]
CASES: tuple[Case, ...] = ("diligent", "retrier", "sloppy")
"""diligent answers right away; retrier sends every answer twice (idempotency); sloppy first
fails the comprehension question and answers the attention check wrongly."""


GOOD_BROWSER: dict[str, Any] = {
    "webgl": True,
    "is_phone": False,
    "screen_width": 1920,
    "screen_height": 1080,
    "viewport_width": 1400,
    "viewport_height": 900,
}
"""A desktop browser with WebGL, as the browser check reports it."""


def band_drawing(content: dict[str, Any], band: int = 0) -> dict[str, Any]:
    """A drawing answer: two rows of the grid painted (which two moves with `band`)."""
    rows, cols = content["grid"]["shape"]
    x0, x1, y0, y1 = content["grid"]["extent"]
    r0 = (rows // 2 - 1 + band) % (rows - 1)
    mask = ["1" * cols if r in (r0, r0 + 1) else "0" * cols for r in range(rows)]
    y = y0 + (r0 + 1) * (y1 - y0) / rows
    stroke = {"tool": "paint", "radius": content["brush_radius"], "points": [[x0, y], [x1, y]]}
    return {"mask": mask, "strokes": [stroke]}


class UnexpectedResponseError(Exception):
    """The server answered something the script did not expect."""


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


def _sid() -> str:
    return uuid.uuid4().hex


def _token() -> str:
    return base64.urlsafe_b64encode(secrets.token_bytes(32)).rstrip(b"=").decode()


class Bot:
    """One scripted participant."""

    def __init__(
        self, base_url: str, index: int, case: Case, *, watch_fraction: float, timeout: float
    ) -> None:
        self.http = httpx.Client(base_url=base_url, timeout=timeout)
        self.result = BotResult(index=index, case=case)
        self.case = case
        self.watch_fraction = watch_fraction
        self.token = _token()
        self.reached = False

    # -- requests -------------------------------------------------------------------------

    def _call(
        self, method: str, path: str, body: dict[str, Any] | None, *, auth: bool = True
    ) -> httpx.Response:
        headers = {"Authorization": f"Bearer {self.token}"} if auth else {}
        # Busy (503) or unreachable (a restart): retry as the browser does, with back-off and
        # the same body (so the same submission id), for up to RETRY_SECONDS.
        delay, waited = 0.5, 0.0
        while True:
            try:
                r = self.http.request(method, path, json=body, headers=headers)
            except httpx.TransportError as exc:
                if not self.reached:  # a server never reached is not restarting: no wait
                    raise UnexpectedResponseError(f"{method} {path}: no server there") from exc
            else:
                self.reached = True
                if r.status_code != 503:
                    return r
                with contextlib.suppress(ValueError):
                    delay = max(delay, float(r.headers.get("retry-after", delay)))
            if waited >= RETRY_SECONDS:
                raise UnexpectedResponseError(f"{method} {path}: no answer after {waited:.0f} s")
            time.sleep(delay)
            waited += delay
            delay = min(2 * delay, 8.0)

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
        return self.ok("GET", "/api/participant/page")

    def submit(self, page: dict[str, Any], data: dict[str, Any]) -> dict[str, Any]:
        """Submit `data` for `page`; the retrier sends it twice and compares."""
        body = {"submission_id": _sid(), "data": data, "visible_ms": 1000}
        path = f"/api/participant/pages/{page['key']}"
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
        body = {"submission_id": _sid(), "data": data}
        self.refused("POST", f"/api/participant/pages/{page['key']}", body, status)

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
        self.refused("POST", "/api/participants", {"token": "short", "params": {}}, 422)
        self.refused("GET", "/api/participant/page", None, 401, auth=False)
        entry = {"token": self.token, "params": {}, "bot": True}
        first = self.ok("POST", "/api/participants", entry)
        again = self.ok("POST", "/api/participants", entry)  # a retried entry is the same
        if again["participant_id"] != first["participant_id"] or not again["resumed"]:
            raise UnexpectedResponseError("a retried entry made a new participant")
        page = self.page()
        handlers: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
            "browser_check": self.on_browser_check,
            "consent": self.on_consent,
            "demographics": self.on_demographics,
            "instructions": self.on_instructions,
            "calibration": self.on_calibration,
            "estimation": self.on_estimation,
            "collaboration": self.on_collaboration,
            "ratings": self.on_ratings,
            "trial": self.on_trial,
            "debrief": self.on_debrief,
        }
        while page["kind"] != "complete":
            self.result.pages.append(page["key"])
            if page["kind"] not in handlers:
                raise UnexpectedResponseError(f"unexpected page {page['key']} ({page['kind']})")
            page = handlers[page["kind"]](page)
        code = page["content"]["completion_code"]
        if not code:
            raise UnexpectedResponseError("the completion page shows no code")
        self.bad(page, {}, 409)  # nothing can be submitted after completion
        self.result.completion_code = code
        self.result.completed = True

    def on_browser_check(self, page: dict[str, Any]) -> dict[str, Any]:
        """A desktop browser with WebGL."""
        self.bad(page, {"webgl": "maybe", "is_phone": False})
        ok = {**GOOD_BROWSER, "webgl2": True, "renderer": "bot"}
        self.bad(page, {**ok, "extra": 1})
        return self.advance(page, ok)

    def on_consent(self, page: dict[str, Any]) -> dict[str, Any]:
        """Agree (after an answer of the wrong type, and one for a page not reached yet)."""
        self.bad(page, {"agree": "yes please"})
        self.refused(
            "POST",
            "/api/participant/pages/debrief",
            {"submission_id": _sid(), "data": {}},
            409,
        )
        return self.advance(page, {"agree": True})

    def on_demographics(self, page: dict[str, Any]) -> dict[str, Any]:
        """An adult, after a minor and a self-description without its text."""
        good = {"age": 30 + self.result.index % 40, "gender": "prefer_not_to_say"}
        good["robotics_experience"] = "a_little"
        self.bad(page, {**good, "age": 12})
        self.bad(page, {**good, "gender": "self_describe"})
        return self.advance(page, good)

    def on_instructions(self, page: dict[str, Any]) -> dict[str, Any]:
        """The right option (the sloppy bot first picks a wrong one and is kept on the page)."""
        options = page["content"]["options"]
        self.bad(page, {"choice": len(options) + 5})
        if self.case == "sloppy":
            answer = self.submit(page, {"choice": len(options) - 1})
            if answer["advanced"] or not answer["message"]:
                raise UnexpectedResponseError(f"a wrong comprehension answer passed: {answer}")
        # The bot knows the right answer the way a participant would: from reading the text.
        for choice in range(len(options)):
            answer = self.submit(page, {"choice": choice})
            if answer["advanced"]:
                return self.moved_on(page, answer)
        raise UnexpectedResponseError("no option of the comprehension question was accepted")

    def on_calibration(self, page: dict[str, Any]) -> dict[str, Any]:
        """Watch every demonstration to the end (the first one also twice, as a replay); in
        the adaptive condition, mark the estimate after each but the last and wait for the
        next to be planned."""
        content = page["content"]
        demos = content["demonstrations"]
        if any(d["watched"] for d in demos):
            raise UnexpectedResponseError("a fresh calibration page shows watched demonstrations")
        self.bad(page, {}, 409)  # not watched yet
        base = "/api/participant/demonstrations"
        self.refused("POST", f"{base}/{len(demos)}/plays", {"submission_id": _sid()}, 404)
        if len(demos) > 1:
            self.refused("POST", f"{base}/1/plays", {"submission_id": _sid()}, 409)
        fraction = float(content["min_watch_fraction"])
        adaptive = content["adaptive"]
        for k in range(len(demos)):
            d = demos[k] if adaptive is None else self.ready_demonstration(k)
            for _ in range(2 if k == 0 else 1):
                self.watch(d, fraction)
            if adaptive is not None and k < len(demos) - 1:
                self.estimate(page, k, adaptive["estimate"])
        return self.advance(page, {})

    def ready_demonstration(self, index: int) -> dict[str, Any]:
        """Demonstration `index` of the calibration page once it is planned (polled as the
        page does; the server shows the belief condition's when planning runs late)."""
        waited = 0.0
        while True:
            content = self.page()["content"]
            d: dict[str, Any] = content["demonstrations"][index]
            if d["state"] == "ready":
                return d
            if d["state"] != "planning":
                raise UnexpectedResponseError(f"motion {index + 1} is {d['state']}, not planned")
            if waited > RETRY_SECONDS:
                raise UnexpectedResponseError(f"motion {index + 1} was never ready")
            pause = content["adaptive"]["poll_ms"] / 1000
            time.sleep(pause)
            waited += pause

    def estimate(self, page: dict[str, Any], index: int, canvas: dict[str, Any]) -> None:
        """The estimate after motion `index`: refused answers first (the wrong mode's, after
        the last motion, before the next motion is watched), then a valid one, then again."""
        path = f"/api/participant/demonstrations/{index}/estimate"
        T = len(page["content"]["demonstrations"])
        if canvas["mode"] == "query_points":
            ids = [q["id"] for q in canvas["query_points"]]
            good: dict[str, Any] = {"points": ids[(self.result.index + index) % 2 :: 2]}
            wrong: dict[str, Any] = band_drawing({**canvas})
            self.refused("POST", path, {"client_id": _sid(), "data": {"points": ["nope"]}}, 422)
        else:
            good = band_drawing(canvas, index)
            wrong = {"points": []}
            rows = len(good["mask"])
            short = {**good, "mask": good["mask"][: rows - 1]}
            self.refused("POST", path, {"client_id": _sid(), "data": short}, 422)
        self.refused("POST", path, {"client_id": _sid(), "data": wrong}, 422)
        last = f"/api/participant/demonstrations/{T - 1}/estimate"
        self.refused("POST", last, {"client_id": _sid(), "data": good}, 404)
        if index + 1 <= T - 2:
            ahead = f"/api/participant/demonstrations/{index + 1}/estimate"
            self.refused("POST", ahead, {"client_id": _sid(), "data": good}, 409)
        body = {"client_id": _sid(), "data": good}
        first = self.ok("POST", path, body)
        if first.get("index") != index or first.get("next") not in ("planning", "ready"):
            raise UnexpectedResponseError(f"an estimate was answered {first}")
        if self.case == "retrier" and self.ok("POST", path, body) != first:
            raise UnexpectedResponseError("a retried estimate was answered differently")
        self.refused("POST", path, {"client_id": _sid(), "data": good}, 409)  # given already

    def watch(self, demo: dict[str, Any], fraction: float) -> None:
        """Play a demonstration and end the play once it has run long enough."""
        base = "/api/participant/demonstrations"
        i = demo["index"]
        started = self.ok("POST", f"{base}/{i}/plays", {"submission_id": _sid()})
        end = f"{base}/{i}/plays/{started['number']}/end"
        need = demo["duration_s"] * fraction
        if need > 1.5:  # ending at once must be refused when watching takes a while
            self.refused("POST", end, {"submission_id": _sid()}, 409)
        time.sleep(need * self.watch_fraction)
        for _ in range(20):
            r = self._call("POST", end, {"submission_id": _sid()})
            if r.status_code == 200:
                return
            if r.status_code != 409 or "not finished" not in r.text:
                raise UnexpectedResponseError(f"ending a play: {r.status_code} {r.text}")
            time.sleep(0.3)
        raise UnexpectedResponseError("a play never counted as watched")

    def on_trial(self, page: dict[str, Any]) -> dict[str, Any]:
        """A pre-study trial: draw too early (refused), watch the motion, then draw."""
        c = page["content"]
        d = c["demonstration"]
        drawing = band_drawing(c, c["trial"])
        if not d["watched"]:
            self.bad(page, drawing, 409)  # not watched yet
        other = {"submission_id": _sid()}
        base = "/api/participant/demonstrations"
        self.refused("POST", f"{base}/{d['index'] + 1}/plays", other, 404)  # not this trial's
        self.watch(d, float(c["min_watch_fraction"]))
        rows = len(drawing["mask"])
        self.bad(page, {**drawing, "mask": drawing["mask"][: rows - 1]})  # a row short
        return self.advance(page, drawing)

    def on_estimation(self, page: dict[str, Any]) -> dict[str, Any]:
        """Select half of the query points, or paint a band of the grid."""
        c = page["content"]
        if c["mode"] == "query_points":
            ids = [q["id"] for q in c["query_points"]]
            self.bad(page, {"points": ["nope"]})
            self.bad(page, {"points": ids[:1], "mask": ["0"], "strokes": []})
            return self.advance(page, {"points": ids[self.result.index % 2 :: 2]})
        rows, cols = c["grid"]["shape"]
        self.bad(page, {"mask": ["1" * cols] * (rows + 1), "strokes": []})
        self.bad(page, {"mask": ["1" * cols] * rows})  # strokes missing
        drawing = band_drawing(c)
        stroke = drawing["strokes"][0]
        self.bad(page, {**drawing, "strokes": [{**stroke, "points": [[1e6, 1e6]]}]})
        return self.advance(page, drawing)

    def on_collaboration(self, page: dict[str, Any]) -> dict[str, Any]:
        """Take objects one by one until the robot and the bot have cleared the table."""
        self.bad(page, {}, 409)  # the table is not clear yet
        self.refused(
            "POST",
            "/api/participant/game/moves",
            {"submission_id": _sid(), "object_id": "o99"},
            422,
        )
        # The table as the browser keeps it: updated from each move's answer.
        objects = [o["id"] for o in page["content"]["objects"]]
        taken = [o["id"] for o in page["content"]["objects"] if o["taken_by"] is not None]
        done = bool(page["content"]["done"])
        for _ in range(len(objects) + 1):
            if done:
                break
            left = [o for o in objects if o not in taken]
            move = {"submission_id": _sid(), "object_id": left[-1]}
            answer = self.ok("POST", "/api/participant/game/moves", move)
            retried = self.case == "retrier"
            if retried and self.ok("POST", "/api/participant/game/moves", move) != answer:
                raise UnexpectedResponseError("a retried move was answered differently")
            if taken:
                self.refused(
                    "POST",
                    "/api/participant/game/moves",
                    {"submission_id": _sid(), "object_id": taken[0]},
                    409,
                )
            taken += [o for o in (answer["human_object"], answer["robot_object"]) if o]
            done = bool(answer["done"])
        else:
            raise UnexpectedResponseError("the game did not end")
        return self.advance(page, {})

    def on_ratings(self, page: dict[str, Any]) -> dict[str, Any]:
        """Rate every statement; answer the attention check (wrongly, if sloppy)."""
        items = [i["key"] for i in page["content"]["items"]]
        good = {k: 1 + (self.result.index + n) % 7 for n, k in enumerate(items)}
        if "attention" in items:
            good["attention"] = 6 if self.case == "sloppy" else 2
        self.bad(page, {"ratings": {**good, items[0]: 8}})
        self.bad(page, {"ratings": {k: v for k, v in good.items() if k != items[-1]}})
        return self.advance(page, {"ratings": good})

    def on_debrief(self, page: dict[str, Any]) -> dict[str, Any]:
        """Finish, with a comment."""
        self.bad(page, {"comments": "x" * 6000})
        return self.advance(page, {"comments": f"bot {self.result.index} ({self.case})"})


def run_bots(
    url: str,
    n: int,
    *,
    concurrency: int = 4,
    watch_fraction: float = 1.0,
    timeout: float = 30.0,
) -> list[BotResult]:
    """Run `n` bots, `concurrency` at a time, cycling through the cases."""
    cases = itertools.cycle(CASES)
    bots = [
        Bot(url, i, next(cases), watch_fraction=watch_fraction, timeout=timeout) for i in range(n)
    ]
    with ThreadPoolExecutor(max_workers=max(1, concurrency)) as pool:
        return list(pool.map(Bot.run, bots))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.bots", description=__doc__.split("\n")[0])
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
