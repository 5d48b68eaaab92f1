"""Drafts in real Chromium: what a participant marked, chose or typed and has not sent yet is
kept in the browser (static/js/lib/drafts.js) until the server has the page's answer.

A reload in the middle of a page shows it as it was, and what is then sent is what was marked
before the reload; a page's draft is gone once the server accepted the page. A tab left on a
page the participant answered in another tab says so (the banner, with a button to the current
page) instead of jumping on, whether another tab of this browser moved on (the `storage`
event) or the stale tab sends its answer (the server's 409). On the adaptive calibration page
each quick estimate starts from the one before. Screenshots go to `test-output/e2e/drafts/`
(and the stale-tab banner's to /tmp/drafts_*.png).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect
from sqlalchemy import select

from app.db.models import Assignment, Demographics, Drawing, Participant, Rating
from app.server.runtime import StudyRuntime
from tests.conftest import REPO, StudyData
from tests.e2e.test_accessibility import (
    axe_installed,  # noqa: F401 - the autouse fixture: axe-core must be there
    axe_violations,
)
from tests.e2e.test_adaptive import adaptive_study, mark_estimate, watch_next
from tests.e2e.test_participant import (
    api_page,
    click_plane,
    do_browser_check,
    do_calibration,
    do_collaboration,
    do_consent,
    do_demographics,
    do_instructions,
    to_canvas,
    wait_kind,
)

SHOTS = REPO / "test-output" / "e2e" / "drafts"
DRAFTS = "() => Object.keys(localStorage).filter((k) => k.includes(':draft:'))"
# The drafts of the page shown now, by their key's page part.
PAGE_DRAFTS = (
    "(key) => Object.entries(localStorage).filter(([k]) => k.includes(':draft:'))"
    ".map(([k, v]) => [k.split(':').slice(5).join(':'), JSON.parse(v)])"
    ".filter(([k]) => k === key || k.startsWith(key + '/'))"
)


@pytest.fixture
def planner_params(quick_short_motions: Path) -> Path:
    """Short motions, and the adaptive test's quick planner (it plans while the page waits)."""
    return quick_short_motions


def shot(page: Page, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"{name}.png"))


def page_key(page: Page, base: str) -> str:
    return str(api_page(page, base)["key"])


def drafts_of(page: Page, key: str) -> dict[str, Any]:
    return dict(page.evaluate(PAGE_DRAFTS, key))


def participant(runtime: StudyRuntime, pid: str) -> tuple[int, list[Assignment]]:
    with runtime.sessions() as s:
        p = s.scalar(select(Participant).where(Participant.external_id == pid))
        assert p is not None
        rows = s.scalars(
            select(Assignment)
            .where(Assignment.participant_id == p.id)
            .order_by(Assignment.position)
        ).all()
        return p.id, list(rows)


def mark_some(page: Page, content: dict[str, Any]) -> None:
    """Every third query point, or two painted bands (query-point or drawing mode)."""
    box = page.locator("#plane").bounding_box()
    assert box is not None
    if content["mode"] == "query_points":
        for q in content["query_points"][::3]:
            click_plane(page, "#plane", *to_canvas(content, q["x"], q["y"], box))
        return
    x0, x1, y0, y1 = content["grid"]["extent"]
    page.get_by_role("button", name="Large").click()
    for frac in (0.4, 0.6):
        y = y0 + frac * (y1 - y0)
        sx, sy = to_canvas(content, x0 + 0.25 * (x1 - x0), y, box)
        ex, ey = to_canvas(content, x0 + 0.75 * (x1 - x0), y, box)
        page.mouse.move(box["x"] + sx, box["y"] + sy)
        page.mouse.down()
        for k in range(1, 21):
            page.mouse.move(box["x"] + sx + (ex - sx) * k / 20, box["y"] + sy + (ey - sy) * k / 20)
        page.mouse.up()


def test_marks_ratings_and_typed_answers_survive_a_reload_and_are_sent(
    page: Page, live_server: str, runtime: StudyRuntime
) -> None:
    pid = "drafts-reload"
    page.goto(f"{live_server}/?PROLIFIC_PID={pid}")
    do_browser_check(page)
    do_consent(page)

    # Demographics: typed and chosen, then a reload.
    wait_kind(page, "demographics")
    key = page_key(page, live_server)
    page.fill("#age", "34")
    page.get_by_label("Prefer to self-describe").check()
    page.fill("#gender-self", "two-spirit")
    page.get_by_label("A lot (I regularly").check()
    assert list(drafts_of(page, key)) == [key]
    page.reload()
    wait_kind(page, "demographics")
    expect(page.locator("#age")).to_have_value("34")
    expect(page.get_by_label("Prefer to self-describe")).to_be_checked()
    expect(page.locator("#gender-self")).to_be_visible()
    expect(page.locator("#gender-self")).to_have_value("two-spirit")
    expect(page.get_by_label("A lot (I regularly")).to_be_checked()
    page.get_by_role("button", name="Continue").click()
    wait_kind(page, "instructions")
    # Accepted: its draft is gone, and the next page has none yet.
    assert page.evaluate(DRAFTS) == []

    # The comprehension answer, chosen before a reload.
    page.get_by_label("Mark the places on the table").check()
    page.reload()
    wait_kind(page, "instructions")
    expect(page.get_by_label("Mark the places on the table")).to_be_checked()
    page.get_by_role("button", name="Continue").click()

    # The first robot's estimate: marked, reloaded, shown as marked and sent as marked.
    do_calibration(page, 1)
    wait_kind(page, "estimation")
    key = page_key(page, live_server)
    content = api_page(page, live_server)["content"]
    mark_some(page, content)
    counter = page.locator("#counter").inner_text()
    assert not counter.startswith(("0 of", "Nothing")), counter
    marked = drafts_of(page, key)[key]
    page.reload()
    wait_kind(page, "estimation")
    expect(page.locator("#counter")).to_have_text(counter)
    shot(page, "estimation_after_reload")
    page.click("#continue")
    wait_kind(page, "collaboration")
    assert page.evaluate(DRAFTS) == []

    # Ratings: half answered, reloaded, the rest answered.
    do_collaboration(page, live_server, 1)
    wait_kind(page, "ratings")
    key = page_key(page, live_server)
    rows = page.locator("table.likert tbody tr")
    n = rows.count()
    given = {}
    for i in range(n // 2 + 1):
        row = rows.nth(i)
        value = 2 if row.get_attribute("data-item") == "attention" else 1 + (i % 7)
        row.locator(f"input[value='{value}']").check()
        given[str(row.get_attribute("data-item"))] = value
    assert drafts_of(page, key) == {key: given}
    page.reload()
    wait_kind(page, "ratings")
    for item, value in given.items():
        expect(page.locator(f"tr[data-item='{item}'] input[value='{value}']")).to_be_checked()
    for i in range(n // 2 + 1, n):
        row = rows.nth(i)
        value = 2 if row.get_attribute("data-item") == "attention" else 1 + (i % 7)
        row.locator(f"input[value='{value}']").check()
        given[str(row.get_attribute("data-item"))] = value
    page.get_by_role("button", name="Continue").click()
    wait_kind(page, "calibration")
    assert page.evaluate(DRAFTS) == []

    participant_id, assignments = participant(runtime, pid)
    with runtime.sessions() as s:
        d = s.scalar(select(Demographics).where(Demographics.participant_id == participant_id))
        assert d is not None
        assert (d.age, d.gender, d.gender_self_described, d.robotics_experience) == (
            34,
            "self_describe",
            "two-spirit",
            "a_lot",
        )
        first = assignments[0].id
        drawing = s.scalar(
            select(Drawing).where(Drawing.assignment_id == first, Drawing.trial.is_(None))
        )
        assert drawing is not None
        if content["mode"] == "query_points":
            assert drawing.selected_points == marked["points"]
        else:
            assert drawing.mask == marked["mask"]
            assert drawing.strokes == marked["strokes"]
        ratings = s.scalars(select(Rating).where(Rating.assignment_id == first)).all()
        assert {r.item: r.value for r in ratings} == given


STALE_TEXT = "already answered in another tab or window"


def look_at_stale(page: Page, name: str) -> None:
    """The banner says what happened, has the focus on its button, and axe finds nothing."""
    banner = page.locator("#status")
    expect(banner).to_be_visible()
    expect(banner).to_contain_text(STALE_TEXT)
    expect(banner).to_contain_text("was not sent")
    go = page.locator("#status-go")
    expect(go).to_have_text("Go to the current page")
    expect(go).to_be_focused()
    assert page.evaluate("() => document.getElementById('app').inert") is True
    page.screenshot(path=f"/tmp/drafts_{name}.png")
    shot(page, name)
    assert axe_violations(page) == [], name


def test_a_stale_tab_says_the_page_was_answered_elsewhere(
    browser: Browser, live_server: str, runtime: StudyRuntime
) -> None:
    pid = "drafts-tabs"
    link = f"{live_server}/?PROLIFIC_PID={pid}"
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    context.on("weberror", lambda e: errors.append(str(e.error)))
    first = context.new_page()
    first.set_default_timeout(30_000)
    first.goto(link)
    do_browser_check(first)
    do_consent(first)
    wait_kind(first, "demographics")
    first.fill("#age", "41")

    # The same page in a second tab starts from the first tab's draft; answered there ...
    second = context.new_page()
    second.set_default_timeout(30_000)
    second.goto(link)
    wait_kind(second, "demographics")
    expect(second.locator("#age")).to_have_value("41")
    do_demographics(second)
    wait_kind(second, "instructions")

    # ... the first tab is told, and stays where it is until the participant goes on.
    look_at_stale(first, "other_tab_moved_on")
    assert first.evaluate("() => document.body.dataset.page") == "demographics"
    first.keyboard.press("Enter")
    wait_kind(first, "instructions")
    expect(first.locator("#status")).to_be_hidden()
    assert first.evaluate("() => document.getElementById('app').inert") is False

    # A tab that was not told (another browser window of the same session, whose storage
    # events do not reach this one) sends a page already answered: it is told, not moved on.
    token = first.evaluate("() => Object.entries(localStorage).find(([k]) => k.endsWith(':token'))")
    other = browser.new_context(viewport={"width": 1024, "height": 640})
    # Every frame runs it; the viewer's sandboxed frame has no storage.
    item = f"{json.dumps(token[0])}, {json.dumps(token[1])}"
    other.add_init_script(f"try {{ localStorage.setItem({item}); }} catch (e) {{}}")
    other.on("weberror", lambda e: errors.append(str(e.error)))
    stale = other.new_page()
    stale.set_default_timeout(30_000)
    stale.goto(link)
    wait_kind(stale, "instructions")
    stale.get_by_label("Mark the places on the table").check()
    first.get_by_label("Mark the places on the table").check()
    first.get_by_role("button", name="Continue").click()
    wait_kind(first, "calibration")
    stale.get_by_role("button", name="Continue").click()
    look_at_stale(stale, "answer_sent_from_a_stale_tab")
    assert stale.evaluate("() => document.body.dataset.page") == "instructions"
    expect(stale.get_by_label("Mark the places on the table")).to_be_checked()
    stale.keyboard.press("Enter")
    wait_kind(stale, "calibration")
    expect(stale.locator("#status")).to_be_hidden()
    other.close()
    context.close()
    assert errors == []

    participant_id, _ = participant(runtime, pid)
    with runtime.sessions() as s:
        d = s.scalar(select(Demographics).where(Demographics.participant_id == participant_id))
        assert d is not None and d.age == 29  # the second tab's answer, stored once


@pytest.mark.parametrize("mode", ["query_points", "drawing"])
def test_each_adaptive_estimate_starts_from_the_one_before(
    browser: Browser,
    make_runtime: Callable[..., StudyRuntime],
    study_data: StudyData,
    mode: str,
) -> None:
    from app.main import create_app
    from tests.live_server import serving

    data = adaptive_study(study_data, {"robot_a": mode})
    data["design"]["demonstrations"] = 3
    rt = make_runtime(data, name=f"drafts_adaptive_{mode}")
    pid = f"drafts-adaptive-{mode}"
    with serving(create_app(runtime=rt)) as base:
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        errors: list[str] = []
        context.on("weberror", lambda e: errors.append(str(e.error)))
        page = context.new_page()
        page.set_default_timeout(30_000)
        page.goto(f"{base}/?PROLIFIC_PID={pid}")
        do_browser_check(page)
        do_consent(page)
        do_demographics(page)
        do_instructions(page)
        wait_kind(page, "calibration")
        estimate = api_page(page, base)["content"]["adaptive"]["estimate"]
        page.click("#play-next")

        watch_next(page, 0)
        page.click("#play-next")  # "Mark where it can reach"
        page.wait_for_selector("#send-estimate")
        counter = page.locator("#counter")
        blank = "0 of" if mode == "query_points" else "Nothing painted yet."
        expect(counter).to_contain_text(blank)
        mark_estimate(page, estimate, 0)
        first = counter.inner_text()
        page.click("#send-estimate")

        # Motion 2 plays by itself once chosen; the second estimate starts from the first.
        watch_next(page, 1)
        page.click("#play-next")
        page.wait_for_selector("#send-estimate")
        expect(counter).to_have_text(first)
        shot(page, f"adaptive_second_estimate_prefilled_{mode}")
        mark_estimate(page, estimate, 1)
        assert counter.inner_text() != first
        page.click("#send-estimate")
        watch_next(page, 2)
        page.click("#play-next")  # Continue
        wait_kind(page, "estimation")
        assert page.evaluate(DRAFTS) == []
        context.close()
        assert errors == []

    _, assignments = participant(rt, pid)
    with rt.sessions() as s:
        steps = s.scalars(
            select(Drawing)
            .where(Drawing.assignment_id == assignments[0].id, Drawing.trial.is_not(None))
            .order_by(Drawing.trial)
        ).all()
        assert [d.trial for d in steps] == [1, 2]
        assert steps[1].n_selected > steps[0].n_selected
        if mode == "query_points":
            assert set(steps[0].selected_points or []) < set(steps[1].selected_points or [])
        else:
            cells = [
                {(r, c) for r, row in enumerate(d.mask or []) for c, v in enumerate(row) if v > "0"}
                for d in steps
            ]
            assert cells[0] < cells[1]
            # The second estimate's strokes are its own edits, the first's not again.
            assert [len(d.strokes or []) for d in steps] == [1, 1]
