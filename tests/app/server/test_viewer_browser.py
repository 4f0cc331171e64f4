"""The live view's page in a real browser (Playwright on Debian's chromium), fast: no pose model.

A uvicorn server on 127.0.0.1 runs a recorded session over a small synthetic video with a
stand-in processor: two people walking on known ground paths (their pixels from the camera
model), person 1 the target until frame 8, then nobody (the target "lost"), then person 2.
What a newcomer needs from the page without the docs is checked here: the legend (L) and the
shortcut sheet (?), the transport's readout and loop, the seek bar's marks, clicking a person
in the panorama to inspect them (and Tab), the parameter list with real defaults and
descriptions, plain words for the timings and the 3D counters, a session that waits for the
page before it plays, and the API docs with the network off.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.types import FrameResult, TrackOutput

from server_support import person_keypoints, serve_in_thread, write_video

pytestmark = pytest.mark.browser

VIEWPORT = {"width": 1400, "height": 900}
FRAMES, W, H = 24, 512, 256
LOST = range(8, 12)  # frames with no target: the seek bar marks the loss, then the ID change


def walker(pid: int, index: int) -> tuple[float, float]:
    """Person 1 ahead and a little left, walking away; person 2 behind-right, standing."""
    return (2.0 + 0.05 * index, 0.6) if pid == 1 else (-1.5, -2.0)


class TwoPeople:
    """Stands in for TrackingPipeline: two people, each with a box, neck, ankles and skeleton."""

    def __init__(self, strategy: str, params: dict):
        self.strategy, self.params = strategy, dict(params)

    def configure(self, strategy=None, **params):
        self.strategy = strategy or self.strategy
        self.params.update(params)

    def process(self, frame: np.ndarray, index: int, t: float) -> FrameResult:
        h, w = frame.shape[:2]
        cam = EquirectCamera(w, h)
        target = None if index in LOST else (1 if index < LOST.start else 2)
        tracks = []
        for pid in (1, 2):
            x, y = walker(pid, index)
            kp = person_keypoints(cam, x, y)
            u0, u1 = float(kp[:, 0].min()) - 4, float(kp[:, 0].max()) + 4
            tracks.append(TrackOutput(
                id=pid, confirmed=True, is_target=pid == target, x=x, y=y, height=1.45, vx=0.5 if pid == 1 else 0.0, vy=0.0,
                neck=(float(kp[5, 0]), float(kp[5, 1])), ankle=(float(kp[15, 0]), float(kp[15, 1])),
                box=(u0, float(kp[0, 1]) - 6, u1, float(kp[15, 1]) + 3), keypoints=kp,
                extra={"age": index + 1, "misses": 0, "pos_var": 0.02}))
        return FrameResult(frame=index, t=t, image_size=(w, h), strategy=self.strategy, target_id=target, tracks=tracks,
                           timing_ms={"detect_inference": 3.0, "detect_merge": 0.2, "track": 0.4, "total": 4.0})


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from panotrack.app.server.main import create_app
    from panotrack.app.server.settings import Settings

    tmp = tmp_path_factory.mktemp("viewer")
    data = tmp / "data"
    data.mkdir()
    write_video(data / "walk.avi", n=FRAMES, size=(W, H))
    settings = Settings(data_dirs=(data,), annotations_dir=tmp / "annotations", enable_viser=False,
                        source=str(data / "walk.avi"))
    app = create_app(settings, processor_factory=TwoPeople)
    with serve_in_thread(app) as base:
        yield base, app


def session_of(app):
    [s] = app.state.sessions.list()
    return s


def test_the_session_waits_for_the_page_then_plays_from_the_start(server, page):
    base, app = server
    s = session_of(app)
    # nobody has asked yet: the first frame is shown and the session waits on it
    deadline = time.time() + 60
    while s.shown is None and time.time() < deadline:
        time.sleep(0.05)
    assert s.shown is not None and s.shown.index == 0
    time.sleep(0.3)
    assert not s.played and not s.playing and s.stats.processed == 1
    page.goto(base + "/")
    page.wait_for_function("window.__panotrack.info && window.__panotrack.info.played", timeout=60_000)
    page.wait_for_function(f"window.__panotrack.info.state === 'ended'", timeout=60_000)
    assert s.results()[0].frame == 0 and len(s.results()) == FRAMES


def test_legend_help_readout_words_and_parameters(server, page):
    base, app = server
    page.goto(base + "/")
    page.wait_for_function("window.__panotrack.framesSeen >= 1 && window.__panotrack.info", timeout=60_000)
    # the legend is up for a newcomer, L hides it and brings it back, and the choice is remembered
    assert page.locator("#legend").is_visible()
    assert "the target" in page.locator("#legend").inner_text() and "analysed at full resolution" in page.locator("#legend").inner_text()
    page.keyboard.press("l")
    assert not page.locator("#legend").is_visible()
    page.reload()
    page.wait_for_function("window.__panotrack.info", timeout=60_000)
    assert not page.locator("#legend").is_visible()
    page.keyboard.press("L")
    assert page.locator("#legend").is_visible()
    # ? opens the shortcut sheet, Esc closes it
    page.keyboard.press("?")
    assert page.locator("#help").is_visible() and "make the selected person the target" in page.locator("#help").inner_text()
    page.keyboard.press("Escape")
    assert not page.locator("#help").is_visible()
    # frame number and total, time and duration (the video is 24 frames at 10 fps)
    page.wait_for_function("document.getElementById('frame-no').textContent.includes('/ 23')")
    text = page.locator("#frame-no").inner_text()
    assert text.startswith("frame ") and "/ 23 · " in text and text.endswith("/ 0:02.4"), text
    # words, not jargon: timings and the 3D counter
    page.wait_for_function("document.querySelector('#timings tbody').textContent.includes('pose model')")
    timings = page.locator("#timings").inner_text()
    assert "duplicate removal" in timings and "detect_merge" not in timings
    assert page.locator("#timings td[title='detect_merge']").count() == 1  # the code's name stays at hand
    assert "frames drawn" in page.locator("#scene").inner_text() or page.locator("#scene").inner_text().startswith("0")
    # parameters: the real default in the box and a description for each
    assert page.locator("#param").get_attribute("placeholder") == "score_threshold=0.25"
    page.click("#param-help summary")
    rows = page.locator("#param-list tr")
    assert rows.count() > 30
    row = page.locator("#param-list tr", has_text="score_threshold = 0.25")
    assert "person box confidence" in row.inner_text() and "[0, 1]" in row.inner_text()  # and its range


def test_loop_seek_marks_and_transport(server, page):
    base, app = server
    s = session_of(app)
    page.goto(base + "/")
    page.wait_for_function("window.__panotrack.info && window.__panotrack.info.state === 'ended'", timeout=60_000)
    # the seek bar's marks: the loss at frame 8 and the ID change at 12
    page.wait_for_function("window.__panotrack.timeline && window.__panotrack.timeline.processed_count === %d" % FRAMES,
                           timeout=60_000)
    events = page.evaluate("window.__panotrack.timeline.events")
    assert {"frame": 8, "kind": "lost", "from": 1} in events
    assert {"frame": 12, "kind": "id_change", "from": 1, "to": 2} in events
    lit = page.evaluate("""() => { const c = document.getElementById('seek-marks');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let red = 0, orange = 0;
        for (let i = 0; i < d.length; i += 4) { if (d[i] > 220 && d[i+1] < 100) red++; if (d[i] > 240 && d[i+1] > 130 && d[i+1] < 170 && d[i+2] < 70) orange++; }
        return [red, orange]; }""")
    assert lit[0] > 0 and lit[1] > 0, lit
    # loop: R turns it on, and the ended video plays again from the start by itself
    page.keyboard.press("r")
    page.wait_for_function("window.__panotrack.info.loop === true")
    assert page.locator("#btn-loop").get_attribute("aria-pressed") == "true"
    page.click("#btn-play")
    seen = set()
    deadline = time.time() + 60
    while time.time() < deadline and not (FRAMES - 1 in seen and 0 in seen and len(seen) > FRAMES // 2):
        seen.add(s.shown.index)
        time.sleep(0.02)
    assert 0 in seen and FRAMES - 1 in seen, sorted(seen)
    page.keyboard.press("r")
    page.keyboard.press(" ")
    page.wait_for_function("window.__panotrack.info.loop === false && !window.__panotrack.info.playing")
    # stepping with the arrows, and Home
    page.keyboard.press("Home")
    page.wait_for_function("window.__panotrack.info.frame === 0")
    page.keyboard.press("ArrowRight")
    page.wait_for_function("window.__panotrack.info.frame === 1")
    assert page.locator("#frame-no").inner_text().startswith("frame 1 / 23 · 0:00.1")


def test_click_a_person_in_the_panorama_to_inspect_them(server, page):
    base, app = server
    page.goto(base + "/")
    page.wait_for_function("window.__panotrack.info && window.__panotrack.info.cached === %d" % FRAMES, timeout=60_000)
    page.keyboard.press("Home")
    page.wait_for_function("window.__panotrack.imgFrame === 0 && window.__panotrack.lastFrame.frame === 0", timeout=60_000)
    # person 2's neck, from the camera model, in the image's on-screen pixels
    cam = EquirectCamera(W, H)
    x, y = walker(2, 0)
    kp = person_keypoints(cam, x, y)
    u, v = float(kp[5, 0]), float((kp[5, 1] + kp[15, 1]) / 2)
    box = page.locator("#pano").bounding_box()
    page.mouse.click(box["x"] + u / W * box["width"], box["y"] + v / H * box["height"])
    page.wait_for_function("window.__panotrack.selected === 2")
    ins = page.locator("#inspector")
    assert ins.is_visible()
    text = ins.inner_text()
    rng, bearing = math.hypot(x, y), math.degrees(math.atan2(y, x))
    assert "#2" in text and "confirmed" in text
    assert f"{rng:.2f} m" in text and f"{bearing:.1f}°" in text, text
    assert "age" in text and "misses" in text and "position σ" in text
    # the history plots are drawn (person 2 over all 24 frames)
    page.wait_for_function("window.__panotrack.history && window.__panotrack.history.frames.length === %d" % FRAMES)
    ink = page.evaluate("""() => { const c = document.getElementById('plot-range');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; }""")
    assert ink > 50
    # the ring round the selection on the panorama's canvas
    assert page.evaluate("""() => { const c = document.getElementById('pano-marks');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        for (let i = 3; i < d.length; i += 4) if (d[i] > 0) return true; return false; }""")
    # Tab cycles to the next person (wrapping), Esc clears
    page.keyboard.press("Tab")
    page.wait_for_function("window.__panotrack.selected === 1")
    assert "the target" in page.locator("#inspector").inner_text()
    page.keyboard.press("Escape")
    page.wait_for_function("window.__panotrack.selected === null")
    assert not page.locator("#inspector").is_visible()


def test_the_page_says_which_settings_made_the_frame_shown(server, page):
    """A processor without snapshots cannot go back: the change applies to new frames, and the
    page says in a sentence that the frame shown came from the earlier settings."""
    base, app = server
    page.goto(base + "/")
    page.wait_for_function("window.__panotrack.info && window.__panotrack.info.cached === %d" % FRAMES, timeout=60_000)
    sid = page.evaluate("window.__panotrack.session")
    page.evaluate(f"""fetch('/api/sessions/{sid}/control', {{method: 'POST', headers: {{'Content-Type': 'application/json'}},
        body: JSON.stringify({{action: 'seek', value: 5}})}})""")
    page.wait_for_function("window.__panotrack.lastFrame.frame === 5")
    assert not page.locator("#settings-note").is_visible()
    page.select_option("#strategy", "roi")
    page.wait_for_function("!document.getElementById('settings-note').hidden", timeout=60_000)
    note = page.locator("#settings-note").inner_text()
    assert note.startswith("Frame 5 was tracked with tiles, defaults. Your settings (roi, defaults) apply"), note
    # the worker logs the event after the page has its answer: give it a moment. The whole log is
    # read (info() shows its last 10, and a loaded machine can add playing/ended events after it)
    said = f"the change applies from frame {FRAMES} on"
    deadline = time.monotonic() + 60
    while not any(said in m for _, _, m in list(session_of(app).events)) and time.monotonic() < deadline:
        time.sleep(0.05)
    events = list(session_of(app).events)
    assert any(said in m for _, _, m in events), events


def test_the_api_docs_load_with_the_network_off(server, browser):
    base, _ = server
    ctx = browser.new_context()
    outside: list[str] = []

    def gate(route):
        if route.request.url.startswith(base):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    ctx.route("**/*", gate)
    page = ctx.new_page()
    page.goto(base + "/docs")
    page.wait_for_selector(".swagger-ui .opblock", timeout=60_000)
    assert page.locator(".swagger-ui .opblock").count() > 20
    assert "panotrack server" in page.locator(".swagger-ui .title").inner_text()
    ctx.close()
    assert outside == []
