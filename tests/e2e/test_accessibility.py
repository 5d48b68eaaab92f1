"""The study with the keyboard alone, checked by axe-core, on a 1024 x 640 and a 1280 x 900 window.

One participant per window size takes the whole test study (both estimation modes, both games)
with `page.keyboard` only: Tab to a control, arrows and Space/Enter to use it. On every page:
axe-core (tests/e2e/a11y, installed by scripts/test.sh) finds no serious or critical
violation; the window does not scroll and every control is inside it; the keyboard focus is on
the page's heading, not the body; and a screenshot of the window goes to
`test-output/e2e/a11y/`. The end pages (declined, refused browser, already taken) and the
browser check's minimum window are checked on their own.
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from playwright.sync_api import Browser, Page

from tests.conftest import REPO

AXE = REPO / "tests" / "e2e" / "a11y" / "node_modules" / "axe-core" / "axe.min.js"
SHOTS = REPO / "test-output" / "e2e" / "a11y"
SIZES = [(1024, 640), (1280, 900)]
PHONE_UA = (
    "Mozilla/5.0 (Linux; Android 14; Pixel 8) AppleWebKit/537.36 (KHTML, like Gecko)"
    " Chrome/120.0.0.0 Mobile Safari/537.36"
)

# What a participant uses or must see on a page: each has to be inside the window.
CONTROLS = (
    "button, input:not([type=hidden]), select, textarea, a[href], canvas, [tabindex],"
    " #score, #game-message, .legend, #counter, #viewer-frame, .code-box"
)


@pytest.fixture(autouse=True)
def axe_installed() -> None:
    """Fail without axe-core (scripts/test.sh installs it)."""
    if not AXE.exists():
        message = "axe-core missing: npm install --prefix tests/e2e/a11y (scripts/test.sh does)"
        pytest.fail(message)


def new_page(browser: Browser, width: int, height: int, **options: Any) -> Page:
    context = browser.new_context(viewport={"width": width, "height": height}, **options)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.set_default_timeout(30_000)
    setattr(page, "errors", errors)  # noqa: B010 - read back by `close`
    return page


def close(page: Page) -> None:
    errors: list[str] = getattr(page, "errors")  # noqa: B009
    page.context.close()
    assert errors == [], errors


def wait_kind(page: Page, kind: str) -> None:
    page.wait_for_function(f"() => document.body.dataset.page === {json.dumps(kind)}")
    page.wait_for_selector("main .card h1")


def axe_violations(page: Page) -> list[dict[str, Any]]:
    """axe-core's serious and critical violations on the page as it is now."""
    if not page.evaluate("() => typeof window.axe === 'object'"):
        # Evaluated over the DevTools protocol, which the page's Content-Security-Policy does
        # not govern (a script tag would be refused as an inline script).
        page.evaluate(AXE.read_text(encoding="utf-8"))
    found: list[dict[str, Any]] = page.evaluate(
        """async () => {
          const r = await axe.run(document, { resultTypes: ["violations"] });
          return r.violations
            .filter((v) => v.impact === "serious" || v.impact === "critical")
            .map((v) => ({ id: v.id, impact: v.impact, help: v.help,
                           nodes: v.nodes.slice(0, 5).map((n) => n.target.join(" ")) }));
        }"""
    )
    return found


def outside_window(page: Page) -> list[str]:
    """Controls of the page not wholly inside the window, and whether the window scrolls."""
    out: list[str] = page.evaluate(
        """(selector) => {
          const W = window.innerWidth, H = window.innerHeight, bad = [];
          const root = document.scrollingElement;
          if (root.scrollHeight > H + 1 || root.scrollWidth > W + 1)
            bad.push(`the window scrolls: ${root.scrollWidth} x ${root.scrollHeight}`);
          for (const el of document.querySelectorAll(selector)) {
            if (el.matches("h1") || el.closest(".sr-only, [hidden]")) continue;
            const r = el.getBoundingClientRect();
            if (r.width === 0 && r.height === 0) continue;
            if (r.left < -0.5 || r.top < -0.5 || r.right > W + 0.5 || r.bottom > H + 0.5) {
              const text = (el.textContent || el.value || el.name || "").trim().slice(0, 30);
              const name = el.id ? `#${el.id}` : `${el.tagName.toLowerCase()} "${text}"`;
              const [x0, y0, x1, y1] = [r.left, r.top, r.right, r.bottom].map(Math.round);
              bad.push(`${name} at ${x0},${y0} to ${x1},${y1}`);
            }
          }
          return bad;
        }""",
        CONTROLS,
    )
    return out


def check_page(page: Page, name: str, *, heading_focused: bool = True) -> None:
    """What every page must be: screenshot, axe clean, all controls in view, focus on h1."""
    w, h = page.viewport_size["width"], page.viewport_size["height"]  # type: ignore[index]
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"{w}x{h}_{name}.png"))
    assert axe_violations(page) == [], name
    assert outside_window(page) == [], name
    if heading_focused:
        assert page.evaluate("() => document.activeElement.tagName") == "H1", name


def focused_is(page: Page, selector: str) -> bool:
    return bool(page.evaluate("(s) => document.activeElement.matches(s)", selector))


def tab_to(page: Page, selector: str, limit: int = 60) -> None:
    """Press Tab until the focused element matches `selector`."""
    for _ in range(limit):
        if focused_is(page, selector):
            return
        page.keyboard.press("Tab")
    raise AssertionError(f"Tab never reached {selector}")


def press_on(page: Page, selector: str, key: str = "Enter") -> None:
    tab_to(page, selector)
    page.keyboard.press(key)


def key_browser_check(page: Page) -> None:
    wait_kind(page, "browser_check")
    check_page(page, "01_browser_check")
    assert "large enough" in page.locator("#window-check").inner_text()
    press_on(page, "button.primary")


def key_consent(page: Page) -> None:
    wait_kind(page, "consent")
    check_page(page, "02_consent")
    press_on(page, "button.primary")  # "I agree"


def key_demographics(page: Page) -> None:
    wait_kind(page, "demographics")
    check_page(page, "03_demographics")
    press_on(page, "#age", "2")
    page.keyboard.type("9")
    tab_to(page, "input[name=gender]")
    page.keyboard.press("Space")  # the first answer, "Woman"
    tab_to(page, "input[name=robotics_experience]")
    page.keyboard.press("Space")
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowDown")  # "Some"
    assert page.locator("input[name=robotics_experience]:checked").get_attribute("value") == "some"
    press_on(page, "button.primary")


def key_instructions(page: Page) -> None:
    wait_kind(page, "instructions")
    check_page(page, "04_instructions")
    tab_to(page, "input[name=choice]")
    page.keyboard.press("Space")  # the first answer is the right one in the test study
    press_on(page, "button.primary")


def key_calibration(page: Page, position: int) -> None:
    wait_kind(page, "calibration")
    check_page(page, f"1{position}_calibration")
    n = page.locator(".motion").count()
    press_on(page, "#play-next")
    for i in range(n):
        # While it plays, focus rests on the player; when it ends, on the next button.
        page.wait_for_selector(f".motion:nth-child({i + 1}).watched", timeout=60_000)
        page.wait_for_function("() => document.activeElement.id === 'play-next'")
        if i == 0:
            check_page(page, f"1{position}_calibration_watched", heading_focused=False)
        page.keyboard.press("Enter")  # the next motion, or Continue after the last


def key_estimation(page: Page, position: int) -> str:
    wait_kind(page, "estimation")
    check_page(page, f"2{position}_estimation")
    tab_to(page, "canvas#plane")
    if page.locator("#counter").inner_text().endswith("points selected."):
        mode = "query_points"
        for key in ("Space", "ArrowRight", "Space", "ArrowDown", "Space", "ArrowLeft", "Space"):
            page.keyboard.press(key)
        picked = int(page.locator("#counter").inner_text().split(" ")[0])
        assert picked >= 2
    else:
        mode = "drawing"
        page.keyboard.press("Space")
        for row in range(4):
            arrow = "ArrowRight" if row % 2 == 0 else "ArrowLeft"
            for _ in range(6):
                page.keyboard.press(f"Shift+{arrow}")
            page.keyboard.press("ArrowDown")
            page.keyboard.press("Space")
        painted = int(page.locator("#counter").inner_text().split(" ")[0])
        assert painted > 10
        # The eraser, by keyboard too.
        press_on(page, "button[data-tool=erase]", "Space")
        tab_to(page, "canvas#plane")
        page.keyboard.press("Space")
        assert int(page.locator("#counter").inner_text().split(" ")[0]) < painted
    assert page.locator("p.sr-only[aria-live]").inner_text() != ""
    check_page(page, f"2{position}_estimation_{mode}_marked", heading_focused=False)
    press_on(page, "#continue")
    return mode


def key_collaboration(page: Page, position: int) -> None:
    wait_kind(page, "collaboration")
    check_page(page, f"3{position}_collaboration")
    tab_to(page, "canvas#table")
    for rounds in range(1, 40):
        if page.locator("#continue").is_enabled():
            break
        page.keyboard.press("ArrowRight")
        page.keyboard.press("Enter")
        page.wait_for_selector(f"#game-log li:nth-child({rounds})", timeout=20_000)
        page.wait_for_function(
            "() => !document.querySelector('#game-message').textContent.includes('choosing')"
        )
    assert "The table is clear" in page.locator("#game-message").inner_text()
    assert focused_is(page, "#continue")
    check_page(page, f"3{position}_collaboration_done", heading_focused=False)
    page.keyboard.press("Enter")


def key_ratings(page: Page, position: int) -> None:
    wait_kind(page, "ratings")
    check_page(page, f"4{position}_ratings")
    rows = page.locator("table.likert tbody tr")
    for i in range(rows.count()):
        item = rows.nth(i).get_attribute("data-item")
        tab_to(page, f"input[name={item}]")
        page.keyboard.press("Space")  # 1
        for _ in range((2 if item == "attention" else 1 + i % 7) - 1):
            page.keyboard.press("ArrowRight")
    press_on(page, "button.primary")


def key_debrief(page: Page) -> None:
    wait_kind(page, "debrief")
    check_page(page, "50_debrief")
    tab_to(page, "#comments")
    page.keyboard.type("Done with the keyboard.")
    press_on(page, "button.primary")


def key_entry(browser: Browser, base: str, pid: str, width: int = 1024, height: int = 640) -> Page:
    """A new participant `pid` at `width` x `height`, by keyboard through the browser check,
    consent and demographics."""
    page = new_page(browser, width, height)
    page.goto(f"{base}/?PROLIFIC_PID={pid}")
    key_browser_check(page)
    key_consent(page)
    key_demographics(page)
    return page


@pytest.mark.parametrize(("width", "height"), SIZES, ids=[f"{w}x{h}" for w, h in SIZES])
def test_the_whole_study_by_keyboard_accessible_and_on_screen(
    browser: Browser, live_server: str, width: int, height: int
) -> None:
    page = key_entry(browser, live_server, f"e2e-keys-{width}", width, height)
    key_instructions(page)
    modes = []
    for position in (1, 2):
        key_calibration(page, position)
        modes.append(key_estimation(page, position))
        key_collaboration(page, position)
        key_ratings(page, position)
    assert sorted(modes) == ["drawing", "query_points"]
    key_debrief(page)
    wait_kind(page, "complete")
    check_page(page, "51_complete")
    assert page.locator("#completion-code").inner_text() == "TESTCODE1"
    progress = page.locator("[role=progressbar]")
    assert progress.get_attribute("aria-valuenow") == progress.get_attribute("aria-valuemax")
    close(page)


def test_end_pages_are_accessible_and_on_screen(browser: Browser, live_server: str) -> None:
    page = new_page(browser, 1024, 640)
    page.goto(f"{live_server}/?PROLIFIC_PID=e2e-keys-decline")
    wait_kind(page, "browser_check")
    press_on(page, "button.primary")
    wait_kind(page, "consent")
    press_on(page, "button:not(.primary)")  # "I do not agree"
    wait_kind(page, "declined")
    check_page(page, "61_declined")
    close(page)

    again = new_page(browser, 1024, 640)
    again.goto(f"{live_server}/?PROLIFIC_PID=e2e-keys-decline")
    again.wait_for_selector("h1:has-text('Thank you for your interest')")
    check_page(again, "60_already_taken")
    close(again)

    phone = new_page(browser, 1024, 640, is_mobile=True, has_touch=True, user_agent=PHONE_UA)
    phone.goto(f"{live_server}/?PROLIFIC_PID=e2e-keys-phone")
    wait_kind(phone, "browser_check")
    press_on(phone, "button.primary")
    wait_kind(phone, "refused_browser")
    check_page(phone, "62_refused_browser")
    close(phone)


def test_a_small_window_is_asked_to_grow_before_the_study_starts(
    browser: Browser, live_server: str
) -> None:
    page = new_page(browser, 900, 560)
    page.goto(f"{live_server}/?PROLIFIC_PID=e2e-small-window")
    wait_kind(page, "browser_check")
    assert "too small: 900 × 560" in page.locator("#window-check").inner_text()
    assert "1024 × 640" in page.locator("#window-check").inner_text()
    assert "maximise the browser window" in page.locator("#window-help").inner_text()
    assert page.locator("button.primary").is_disabled()
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / "900x560_01_browser_check_small_window.png"))
    assert axe_violations(page) == []
    page.set_viewport_size({"width": 1024, "height": 640})
    page.wait_for_function("() => !document.querySelector('button.primary').disabled")
    assert "large enough (1024 × 640)" in page.locator("#window-check").inner_text()
    assert page.locator("#window-help").is_hidden()
    press_on(page, "button.primary")
    wait_kind(page, "consent")
    close(page)
