"""The overview shows what is ready and what is still being prepared, as /healthz has it, and
names a random seed that could not be planned (left out) as a notice."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from playwright.sync_api import Browser, expect

from app.server.runtime import StudyRuntime
from app.study.prepared import Background, PreparedStudy, SequenceStore
from tests.conftest import UR5_POOL, UR5_UNPLANNABLE, prepared_ur5_runtime
from tests.dashboard.conftest import PASSWORD, client_for, log_in_page, login

# axe_installed: the autouse fixture that fails without axe-core.
from tests.dashboard.test_accessibility import _check
from tests.dashboard.test_e2e import SHOTS
from tests.e2e.test_accessibility import axe_installed  # noqa: F401


def still_preparing(runtime: StudyRuntime, keep_random: int) -> StudyRuntime:
    """`runtime` as its server is while the random pool is still being prepared: each robot
    has only its first `keep_random` random sequences and the background is not done."""
    prepared = runtime.prepared
    robots = {}
    for rid, r in prepared.robots.items():
        store = SequenceStore()
        for (cond, seed), seq in r.sequences.items():
            if cond != "random" or seed < keep_random:
                store.add((cond, seed), seq)
        robots[rid] = dataclasses.replace(r, sequences=store)
    partial = PreparedStudy(
        config=prepared.config,
        robots=robots,
        recordings_dir=prepared.recordings_dir,
        background=Background(),
    )
    return dataclasses.replace(
        runtime, context=dataclasses.replace(runtime.context, prepared=partial)
    )


def test_the_overview_reports_preparation_like_healthz(
    admin_runtime: StudyRuntime, serve_app: Callable[[StudyRuntime], str], browser: Browser
) -> None:
    pool = admin_runtime.context.config.design.random_pool_size
    partial = still_preparing(admin_runtime, keep_random=1)
    ready_url, partial_url = serve_app(admin_runtime), serve_app(partial)
    for url, done in ((ready_url, True), (partial_url, False)):
        with client_for(url) as api:
            login(api)
            prep = api.get("/api/admin/overview").json()["preparation"]
            health = api.get("/healthz").json()["planner"]
        assert prep["done"] is done and prep["error"] is None
        for r in prep["robots"]:
            want = health["preparation"][r["robot_id"]]
            assert (r["ready"], r["expected"], r["random_ready"]) == (
                want["ready"],
                want["expected"],
                want["random_ready"],
            )
            assert r["random_expected"] == pool
            assert r["random_ready"] == (pool if done else 1)

    context = browser.new_context(viewport={"width": 1366, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        for url, name in ((partial_url, "08_overview_preparing"), (ready_url, "09_overview_ready")):
            page.goto(f"{url}/admin/login?next=%2Fadmin")
            page.fill("#password", PASSWORD)
            page.click("#submit")
            expect(page.locator("#preparation")).to_be_visible()
            status = page.locator("#preparation-status")
            rows = page.locator("#preparation tbody tr")
            expect(rows).to_have_count(len(admin_runtime.prepared.robots))
            if url == partial_url:
                expect(status).to_contain_text("Still preparing")
                expect(status).to_contain_text("assigned only ready sequences")
                expect(rows.first.locator("td").nth(1)).to_have_text(f"1 / {pool}")
            else:
                expect(status).to_contain_text("sequences are ready")
                expect(rows.first.locator("td").nth(1)).to_have_text(f"{pool} / {pool}")
            page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)
            context.clear_cookies()
    finally:
        context.close()
    assert errors == [], errors


def test_the_overview_names_a_random_seed_left_out(
    ur5_study: Path,
    planner_cache: Path,
    tmp_path: Path,
    serve_app: Callable[[StudyRuntime], str],
    browser: Browser,
) -> None:
    """Issue 31: the UR5's unplannable seed is a notice, not "Preparing stopped": everything
    that can be planned is ready, and the seed left out is named with the planner's reason."""
    with prepared_ur5_runtime(ur5_study, planner_cache, tmp_path, admin_password=PASSWORD) as rt:
        url = serve_app(rt)
        with client_for(url) as api:
            login(api)
            prep = api.get("/api/admin/overview").json()["preparation"]
        assert prep["done"] is True and prep["error"] is None
        [robot] = prep["robots"]
        n = 2 + UR5_POOL - 1
        assert (robot["ready"], robot["expected"]) == (n, n)
        assert (robot["random_ready"], robot["random_expected"], robot["random_skipped"]) == (
            UR5_POOL - 1,
            UR5_POOL - 1,
            1,
        )
        [skipped] = prep["skipped"]
        assert (skipped["robot_id"], skipped["robot_name"], skipped["seed"]) == (
            "ur5",
            "Robot U",
            UR5_UNPLANNABLE,
        )

        context = browser.new_context(viewport={"width": 1280, "height": 900})
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        try:
            log_in_page(page, url)
            status = page.locator("#preparation-status")
            expect(status).to_contain_text(f"All {n} sequences are ready (the background part took")
            expect(status).to_contain_text(
                "1 random seed of Robot U (ur5) could not be planned and is left out "
                f"(seed {UR5_UNPLANNABLE}: InfeasibleProblemError: ur5: could not meet"
            )
            expect(status).to_have_class("notice warn")
            expect(page.locator("#preparation tbody tr").first.locator("td").nth(1)).to_have_text(
                f"{UR5_POOL - 1} / {UR5_POOL - 1} (1 left out)"
            )
            assert _check(page, "overview_skipped") == []
        finally:
            context.close()
        assert errors == [], errors
