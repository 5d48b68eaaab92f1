"""A phone is turned away at the browser check, politely, and stays turned away on reload."""

from __future__ import annotations

from playwright.sync_api import Browser

from tests.conftest import REPO

SHOTS = REPO / "test-output" / "e2e"
PHONE_UA = (
    "Mozilla/5.0 (Linux; Android 14; Pixel 8) AppleWebKit/537.36 (KHTML, like Gecko)"
    " Chrome/120.0.0.0 Mobile Safari/537.36"
)


def test_a_phone_is_refused_at_the_browser_check(browser: Browser, live_server: str) -> None:
    context = browser.new_context(
        viewport={"width": 412, "height": 915},
        screen={"width": 412, "height": 915},
        is_mobile=True,
        has_touch=True,
        user_agent=PHONE_UA,
    )
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(f"{live_server}/?PROLIFIC_PID=e2e-phone")
        page.wait_for_function("document.body.dataset.page === 'browser_check'")
        phone = page.locator(".checklist li", has_text="looks like a phone")
        assert phone.locator(".bad").inner_text() == "✗"
        page.get_by_role("button", name="Continue").click()
        page.wait_for_function("document.body.dataset.page === 'refused_browser'")
        assert page.locator("h1").inner_text() == "This browser cannot take part"
        assert not page.locator("#app").evaluate("el => el.classList.contains('wide')")
        page.screenshot(path=str(SHOTS / "62_refused_phone.png"), full_page=True)
        page.reload()
        page.wait_for_function("document.body.dataset.page === 'refused_browser'")
    finally:
        context.close()
    assert errors == [], errors
