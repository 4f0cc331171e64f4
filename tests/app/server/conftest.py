"""Fixtures of the browser tests here: one headless Debian chromium per module (the tests fail,
not skip, without it) and a fresh page per test whose JavaScript errors fail the test. A module
sets its page size with VIEWPORT. Waits are on events (a page condition), never on a fixed time;
their generous limit is a hang guard, not a speed requirement."""
from __future__ import annotations

from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: apt-get install -y chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, request):
    ctx = browser.new_context(viewport=getattr(request.module, "VIEWPORT", {"width": 1280, "height": 800}))
    # waits end when their condition holds; the long default only matters on a busy machine
    ctx.set_default_timeout(60_000)
    pg = ctx.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg
    ctx.close()
    assert not errors, f"JavaScript errors: {errors}"
