"""The token in a real browser (issue 16, item 6): the page opened once with ?token= works on
the HttpOnly cookie the server set, and the token leaves the address bar and every later URL
(images, WebSockets, downloads): nothing to leak through history, logs or a Referer."""
from __future__ import annotations

import pytest

from server_support import FakeFactory, serve_in_thread, write_video

pytestmark = pytest.mark.browser


def test_the_page_runs_on_the_cookie_and_no_url_after_the_first_carries_the_token(tmp_path, page):
    from panotrack.app.server.main import create_app
    from panotrack.app.server.settings import Settings

    data = tmp_path / "data"
    data.mkdir()
    write_video(data / "walk.avi", n=12, size=(512, 256))
    settings = Settings(data_dirs=(data,), annotations_dir=tmp_path / "annotations", enable_viser=False,
                        source=str(data / "walk.avi"), token="s3cret")
    urls: list[str] = []
    page.on("request", lambda r: urls.append(r.url))
    with serve_in_thread(create_app(settings, processor_factory=FakeFactory())) as base:
        page.goto(base + "/?token=s3cret")
        page.wait_for_function("window.__panotrack.framesSeen >= 2 && window.__panotrack.imagesShown >= 1", timeout=60_000)
        assert "token" not in page.url
        with_token = [u for u in urls if "token=" in u]
        assert with_token == [base + "/?token=s3cret"], with_token
        # and without the cookie nothing passes (the check is real)
        assert page.context.request.get(base + "/api/info").status == 200
        page.context.clear_cookies()
        assert page.context.request.get(base + "/api/info").status == 401
