"""The annotation panel in a real browser (Playwright on Debian's chromium).

Against a uvicorn server on 127.0.0.1: click neck and ankles at known screen points and find
the right pixels in the saved file (also after zoom, pan and across the seam), drag and undo,
reload and see them again, accept a tracker prefill, interpolate, score and read the numbers,
and a save from a stale tab (409) that loses nothing.

The expected pixel of a click is computed here from the panel's documented view transform,
u = (ox + sx / scale) mod W, v = oy + sy / scale, and the documented gestures (wheel: zoom by
2^(-deltaY/300) about the cursor; drag: the image follows the pointer), not read back from it.
"""
from __future__ import annotations

import json
import shutil
import time

import pytest

from panotrack.pipeline.io.annotations import load_annotations
from panotrack.pipeline.scoring.evaluate import evaluate_files

from panel_fixtures import FRAMES, H, W, make_video, settings_for, target_pixels, track_line, write_tracks
from server_support import FakeFactory, serve_in_thread

pytestmark = pytest.mark.browser



@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(base URL, settings, app): the panel's server, sessions run by a stand-in processor."""
    from panotrack.app.server.main import create_app

    tmp = tmp_path_factory.mktemp("panel")
    settings = settings_for(tmp)
    src = make_video(settings.data_dirs[0] / "clip.mp4")
    for name in ("prefill.mp4", "conflict.mp4", "assist.mp4", "seam.mp4"):
        shutil.copy(src, settings.data_dirs[0] / name)
    for name in ("prefill", "assist"):
        write_tracks(settings.annotations_dir / f"{name}.tracks.jsonl", range(FRAMES), lost={15})
    app = create_app(settings, processor_factory=FakeFactory())
    with serve_in_thread(app) as base:
        yield base, settings, app


@pytest.fixture(scope="module")
def server(served):
    return served[:2]


def open_panel(page, base, video, frame=0):
    page.goto(f"{base}/annotate.html?video={video}&frame={frame}")
    page.wait_for_function("window.panel && window.panel.ready && window.panel.state.imgFrame === %d" % frame, timeout=60_000)
    box = page.locator("#canvas").bounding_box()
    view = page.evaluate("({...window.panel.state.view})")
    return box, View(view["scale"], view["ox"], view["oy"])


class View:
    """The panel's view transform, predicted independently of the page."""

    def __init__(self, scale, ox, oy):
        self.scale, self.ox, self.oy = scale, ox, oy

    def image(self, sx, sy):
        return ((self.ox + sx / self.scale) % W, self.oy + sy / self.scale)

    def screen(self, u, v):
        return ((u - self.ox) * self.scale, (v - self.oy) * self.scale)

    def zoomed(self, sx, sy, delta_y):
        f = 2 ** (-delta_y / 300)
        s = self.scale * f
        return View(s, self.ox + sx / self.scale - sx / s, self.oy + sy / self.scale - sy / s)

    def panned(self, dx, dy):
        return View(self.scale, self.ox - dx / self.scale, self.oy - dy / self.scale)


def click(page, box, sx, sy):
    page.mouse.click(box["x"] + sx, box["y"] + sy)


def drag(page, box, sx, sy, dx, dy, steps=8):
    page.mouse.move(box["x"] + sx, box["y"] + sy)
    page.mouse.down()
    page.mouse.move(box["x"] + sx + dx, box["y"] + sy + dy, steps=steps)
    page.mouse.up()


def saved(settings, stem):
    return load_annotations(settings.annotations_dir / f"{stem}.json")


def joints_of(doc, frame, track):
    [a] = [a for a in doc.annotations if a.image_id == frame and a.track_id == track]
    return a.keypoints


def check_view(page, expected: View):
    got = page.evaluate("({...window.panel.state.view})")
    assert got["scale"] == pytest.approx(expected.scale, rel=1e-6)
    assert (got["ox"] - expected.ox) % W == pytest.approx(0, abs=1e-6) or (got["ox"] - expected.ox) % W == pytest.approx(W, abs=1e-6)
    assert got["oy"] == pytest.approx(expected.oy, abs=1e-6)


def test_clicks_land_on_the_right_pixels_through_zoom_pan_and_the_seam(server, page):
    base, settings = server
    box, view = open_panel(page, base, "clip.mp4")
    tol = lambda v: 0.5 / v.scale + 0.01  # a click is at integer CSS pixels; the file keeps 2 decimals

    # 1. three clicks: neck, left ankle, right ankle of person 1 (the target by default)
    pts = [(640, 250), (610, 520), (660, 522)]
    for sx, sy in pts:
        click(page, box, sx, sy)
    page.evaluate("window.panel.idle()")
    kp = joints_of(saved(settings, "clip"), 0, 1)
    for j, (sx, sy) in enumerate(pts):
        assert kp[j][:2] == pytest.approx(view.image(sx, sy), abs=tol(view))
        assert kp[j][2] == 2
    assert saved(settings, "clip").target_track_id == 1

    # 2. zoom in twice about a point: that image point stays under the cursor
    anchor = (500, 300)
    page.mouse.move(box["x"] + anchor[0], box["y"] + anchor[1])
    page.mouse.wheel(0, -300)
    page.wait_for_function(f"window.panel.state.view.scale > {view.scale * 1.5}")
    view2 = view.zoomed(*anchor, -300)
    check_view(page, view2)
    assert view2.image(*anchor) == pytest.approx(view.image(*anchor))

    # 3. pan by dragging empty space, then put the seam (u = 0 = W) in the middle of the canvas
    low = box["height"] * 0.8  # empty space low in the canvas
    drag(page, box, 900, low, -150, -40)
    view3 = view2.panned(-150, -40)
    check_view(page, view3)
    need = (view3.ox - (W - box["width"] / 2 / view3.scale)) % W  # how far ox must decrease
    moved = 0.0
    while need * view3.scale - moved > 1:
        step = min(300.0, need * view3.scale - moved)
        drag(page, box, 300, low, step, 0, steps=6)
        moved += step
    view4 = view3.panned(moved, 0)
    check_view(page, view4)
    seam_x = view4.screen(W, 0)[0] % (W * view4.scale)
    assert abs(seam_x - box["width"] / 2) < 2

    # 4. a second person straddling the seam: neck left of it, ankles right and left
    page.keyboard.press("n")
    cx = box["width"] / 2
    pts2 = [(cx - 30, 300), (cx + 25, 560), (cx - 12, 562)]
    for sx, sy in pts2:
        click(page, box, sx, sy)
    page.evaluate("window.panel.idle()")
    kp2 = joints_of(saved(settings, "clip"), 0, 2)
    for j, (sx, sy) in enumerate(pts2):
        assert kp2[j][:2] == pytest.approx(view4.image(sx, sy), abs=tol(view4))
    assert kp2[0][0] > W - 40 and kp2[1][0] < 40 and kp2[2][0] > W - 40  # across the seam, modulo W

    # 5. drag person 2's left ankle by (+10, -8) px, then undo and redo
    ax, ay = view4.screen(kp2[1][0], kp2[1][1])
    ax = ax % (W * view4.scale)
    drag(page, box, ax, ay, 10, -8)
    page.evaluate("window.panel.idle()")
    moved_kp = joints_of(saved(settings, "clip"), 0, 2)[1]
    assert moved_kp[:2] == pytest.approx(view4.image(ax + 10, ay - 8), abs=tol(view4))
    page.keyboard.press("Control+z")
    page.wait_for_function("window.panel.state.pending.length === 0 && !window.panel.state.inflight")
    page.evaluate("window.panel.idle()")
    assert joints_of(saved(settings, "clip"), 0, 2)[1][:2] == pytest.approx(kp2[1][:2], abs=0.01)
    page.keyboard.press("Control+y")
    page.evaluate("window.panel.idle()")
    assert joints_of(saved(settings, "clip"), 0, 2)[1][:2] == pytest.approx(moved_kp[:2], abs=0.01)

    # 6. occluded (O on the selected joint) and out of view (X) on frame 1
    page.keyboard.press("2")
    page.keyboard.press("o")
    page.evaluate("window.panel.idle()")
    assert joints_of(saved(settings, "clip"), 0, 2)[1][2] == 1
    page.keyboard.press("f")
    page.wait_for_function("window.panel.state.imgFrame === 1")
    page.keyboard.press("x")
    page.evaluate("window.panel.idle()")
    [oov] = [a for a in saved(settings, "clip").annotations if a.image_id == 1]
    assert oov.out_of_view and oov.track_id == 2

    # 7. reload: the same annotations come back, and are drawn where they were clicked
    version = saved(settings, "clip").version
    box, view5 = open_panel(page, base, "clip.mp4", frame=0)
    assert page.evaluate("window.panel.state.doc.version") == version
    assert "frame 0" in page.locator("#frames-list").inner_text()
    u, v = kp[0][:2]
    sx, sy = view5.screen(u, v)
    page.wait_for_timeout(100)
    rgb = page.evaluate(
        f"""(() => {{ const c = document.getElementById('canvas'); const d = devicePixelRatio;
        return Array.from(c.getContext('2d').getImageData(Math.round({sx} * d), Math.round({sy} * d), 1, 1).data); }})()"""
    )
    assert rgb[:3] == pytest.approx([0xFF, 0xC8, 0x3D], abs=40), "the target's neck is not drawn at its pixel"


def test_prefill_interpolate_and_score(server, page):
    base, settings = server
    box, view = open_panel(page, base, "prefill.mp4", frame=10)
    for frame in (10, 20):
        if frame == 20:
            page.keyboard.press("v")  # one step forward (default step 10)
            page.wait_for_function("window.panel.state.imgFrame === 20")
        page.keyboard.press("p")
        page.wait_for_function("window.panel.state.proposals && window.panel.state.proposals.length === 1")
        page.keyboard.press("Enter")
        page.evaluate("window.panel.idle()")
        (nu, nv), (au, av) = target_pixels(frame)
        kp = joints_of(saved(settings, "prefill"), frame, 1)
        assert kp.ravel().tolist() == pytest.approx([nu, nv, 2, au + 4, av, 2, au - 4, av, 2], abs=0.01)
    doc = saved(settings, "prefill")
    assert all(a.keyframe for a in doc.annotations) and doc.target_track_id == 1

    page.keyboard.press("i")
    page.wait_for_function("window.panel.state.doc.annotations.length === 11")
    page.evaluate("window.panel.idle()")
    doc = saved(settings, "prefill")
    by_frame = {a.image_id: a for a in doc.annotations}
    assert sorted(by_frame) == list(range(10, 21))
    k10, k20, mid = by_frame[10].keypoints, by_frame[20].keypoints, by_frame[15]
    assert not mid.keyframe
    assert mid.keypoints[:, :2].ravel().tolist() == pytest.approx(((k10[:, :2] + k20[:, :2]) / 2).ravel().tolist(), abs=0.01)

    page.keyboard.press("s")
    page.wait_for_function("!document.getElementById('score-panel').hidden")
    ref = evaluate_files(settings.annotations_dir / "prefill.tracks.jsonl", settings.annotations_dir / "prefill.json").to_json()
    assert ref["annotated_frames"] == 11 and ref["tracked_frames"] == 10  # frame 15 is lost in the tracks file
    assert page.locator("#m1").inner_text() == f"{ref['M1']:.3f}"
    assert page.locator("#m2").inner_text() == f"{ref['M2']:.3f}"
    assert page.locator("#m3").inner_text() == f"{ref['M3']:.3f} m"
    assert page.locator("#dist-table tr").count() == 1 + len(ref["error_by_distance"])
    # the tracked/lost bar: one red cell among the green ones, at frame 15
    lost = page.evaluate("window.panel.state.score.sequence.filter(m => m.status !== 'tracked').map(m => m.frame)")
    assert lost == [15]


def test_a_stale_tab_reloads_and_keeps_the_users_click(server, page):
    import httpx

    base, settings = server
    box, view = open_panel(page, base, "conflict.mp4")
    click(page, box, 600, 250)  # neck of person 1
    page.evaluate("window.panel.idle()")
    assert saved(settings, "conflict").version == 1
    # another tab saves version 2 with a different person
    other = json.loads((settings.annotations_dir / "conflict.json").read_text())
    other["annotations"].append({"image_id": 0, "track_id": 5, "keypoints": [100, 100, 2, 100, 200, 2, 110, 200, 2]})
    r = httpx.put(f"{base}/api/annotations/conflict.mp4", json=other)
    assert r.status_code == 200 and r.json()["version"] == 2
    # this tab's next click is based on version 1: 409, reload, re-apply, save
    click(page, box, 590, 520)
    page.wait_for_function("window.panel.state.baseVersion === 3", timeout=60_000)
    doc = saved(settings, "conflict")
    assert doc.version == 3
    kp1 = joints_of(doc, 0, 1)
    assert kp1[0][:2] == pytest.approx(view.image(600, 250), abs=0.5 / view.scale + 0.01)
    assert kp1[1][:2] == pytest.approx(view.image(590, 520), abs=0.5 / view.scale + 0.01)
    assert joints_of(doc, 0, 5)[0].tolist() == [100, 100, 2]


def kp_list(a):
    return [round(float(x), 2) for x in a.keypoints.ravel()]


def test_accept_a_tracker_track_over_a_range_the_ghost_and_propagate(server, page):
    """The throughput tools (CVAT-like): a whole stretch of the tracker's track accepted with two
    keys, the interpolated ghost kept with Enter, a person copied to the next frames."""
    base, settings = server
    open_panel(page, base, "assist.mp4", frame=0)
    idle = lambda: page.evaluate("window.panel.idle()")
    # P, Shift+Enter: tracker track #7 every 10 frames (the step box) to the end of its track
    page.keyboard.press("p")
    page.wait_for_function("window.panel.state.proposals && window.panel.state.proposals.length === 1")
    page.keyboard.press("Shift+Enter")
    page.wait_for_function("window.panel.state.doc.annotations.length === 3")
    idle()
    doc = saved(settings, "assist")
    assert sorted(a.image_id for a in doc.annotations) == [0, 10, 20] and all(a.keyframe for a in doc.annotations)
    for a in doc.annotations:
        (nu, nv), (au, av) = target_pixels(a.image_id)
        assert kp_list(a) == pytest.approx([nu, nv, 2, au + 4, av, 2, au - 4, av, 2], abs=0.01)
    # one edit: one undo takes all three back, redo brings them again
    page.keyboard.press("Control+z")
    page.wait_for_function("window.panel.state.doc.annotations.length === 0")
    page.keyboard.press("Control+y")
    page.wait_for_function("window.panel.state.doc.annotations.length === 3")
    idle()

    # frame 5: the ghost halfway between keyframes 0 and 10, drawn before any I; Enter keeps it
    page.evaluate("window.panel.goFrame(5)")
    page.wait_for_function("window.panel.state.imgFrame === 5 && window.panel.state.ghost")
    k0, k10 = (next(a for a in doc.annotations if a.image_id == f).keypoints for f in (0, 10))
    ghost = page.evaluate("window.panel.state.ghost.keypoints")
    assert ghost[0::3] == pytest.approx(list((k0[:, 0] + k10[:, 0]) / 2), abs=1e-6)
    assert ghost[1::3] == pytest.approx(list((k0[:, 1] + k10[:, 1]) / 2), abs=1e-6)
    assert any("ghost" in r["text"] for r in page.evaluate("window.panel.state.labelRects"))
    page.keyboard.press("Enter")
    idle()
    at5 = next(a for a in saved(settings, "assist").annotations if a.image_id == 5)
    assert at5.keyframe and kp_list(at5) == pytest.approx([round(x, 2) for x in ghost], abs=0.01)

    # Ctrl+B at frame 20: copies to 21..29 (the step, cut at the last frame)
    page.evaluate("window.panel.goFrame(20)")
    page.wait_for_function("window.panel.state.imgFrame === 20")
    page.keyboard.press("Control+b")
    idle()
    doc = saved(settings, "assist")
    k20 = kp_list(next(a for a in doc.annotations if a.image_id == 20))
    copies = sorted((a for a in doc.annotations if a.image_id > 20), key=lambda a: a.image_id)
    assert [a.image_id for a in copies] == list(range(21, 30))
    assert all(a.keyframe and kp_list(a) == k20 for a in copies)

    # a range ends before the person's next keyframe: from 11, the next is 20, so only 11
    page.evaluate("window.panel.goFrame(11)")
    page.wait_for_function("window.panel.state.imgFrame === 11")
    page.keyboard.press("p")
    page.wait_for_function("window.panel.state.proposals && window.panel.state.proposals.length === 1")
    page.keyboard.press("Shift+Enter")
    page.wait_for_function("window.panel.state.doc.annotations.some(a => a.image_id === 11)")
    idle()
    frames = sorted(a.image_id for a in saved(settings, "assist").annotations)
    assert frames == [0, 5, 10, 11, *range(20, 30)]


def test_review_playback_legend_and_the_zoom_readout(server, page):
    base, settings = server
    box, view = open_panel(page, base, "clip.mp4", frame=20)
    # space plays to the last frame (at 4x: 0.25 s of video per 10 frames) and stops there
    page.select_option("#play-speed", "4")
    page.locator("#canvas").focus()
    page.keyboard.press(" ")
    page.wait_for_function("window.panel.state.playing")
    page.wait_for_function("!window.panel.state.playing && window.panel.state.frame === %d" % (FRAMES - 1), timeout=60_000)
    assert page.locator("#frame-input").input_value() == str(FRAMES - 1)
    # a click on the canvas stops a review at once
    page.keyboard.press("Home")
    page.wait_for_function("window.panel.state.imgFrame === 0")
    page.keyboard.press(" ")
    page.wait_for_function("window.panel.state.playing")
    page.mouse.down(); page.mouse.up()
    page.wait_for_function("!window.panel.state.playing")
    # the legend: in the side panel, L toggles it, and the choice is remembered
    shown = page.locator("#legend").is_visible()
    page.keyboard.press("l")
    assert page.locator("#legend").is_visible() != shown
    page.reload()
    page.wait_for_function("window.panel && window.panel.ready")
    assert page.locator("#legend").is_visible() != shown
    if not page.locator("#legend").is_visible():
        page.keyboard.press("L")
    assert "the tracker's proposals" in page.locator("#legend").inner_text()
    # the zoom readout shows the zoom the wheel just set, before the pointer moves again
    page.mouse.move(box["x"] + 400, box["y"] + 300)
    page.mouse.wheel(0, -300)
    page.wait_for_function("window.panel.state.view.scale > %f" % (view.scale * 1.5))
    scale = page.evaluate("window.panel.state.view.scale")
    page.wait_for_function(f"document.getElementById('cursor-pos').textContent.includes('zoom {scale:.2f}×')")
    page.keyboard.press("0")
    page.wait_for_function(f"document.getElementById('cursor-pos').textContent.includes('zoom {view.scale:.2f}×')")


def test_proposal_labels_never_overlap_at_the_seam(server, page):
    base, settings = server
    # two tracker people beside each other across the seam: necks at u = W - 6 and u = 8
    line = track_line(0)
    a = line["tracks"][0]
    b = json.loads(json.dumps(a))
    b["id"], b["is_target"] = 8, False
    for t, neck_u in ((a, W - 6), (b, 8)):
        du = neck_u - t["neck"][0]
        t["neck"][0] = neck_u
        t["ankle"][0] = (t["ankle"][0] + du) % W
        for kp in t["keypoints"]:
            if kp[2] > 0:
                kp[0] = (kp[0] + du) % W
    (settings.annotations_dir / "seam.tracks.jsonl").write_text(json.dumps({**line, "tracks": [a, b]}) + "\n")
    open_panel(page, base, "seam.mp4", frame=0)
    page.keyboard.press("p")
    page.wait_for_function("window.panel.state.proposals && window.panel.state.proposals.length === 2")
    page.wait_for_function("window.panel.state.labelRects.length >= 2")
    rects = page.evaluate("window.panel.state.labelRects")
    texts = [r["text"] for r in rects]
    assert any(t.startswith("tracker #7") for t in texts) and any(t.startswith("tracker #8") for t in texts)
    for i, p in enumerate(rects):
        for q in rects[i + 1:]:
            apart = p["x"] + p["w"] <= q["x"] or q["x"] + q["w"] <= p["x"] or p["y"] <= q["y"] - q["h"] or q["y"] <= p["y"] - p["h"]
            assert apart, (p, q)


def test_the_video_being_watched_opens_first_and_3d_view_shows_it(served, page, tmp_path):
    from panotrack.app.server.sessions.source_open import open_source_spec

    base, settings, app = served
    outside = make_video(tmp_path / "elsewhere" / "watched.mp4")  # not in a data folder, like the demo scene
    s = app.state.sessions.create(open_source_spec(str(outside), settings, trusted=True), autoplay=False)
    try:
        page.goto(f"{base}/annotate.html")
        page.wait_for_function("window.panel && window.panel.ready && window.panel.state.imgFrame === 0", timeout=60_000)
        assert page.evaluate("window.panel.state.video") == "watched.mp4"
        assert "watched.mp4" in page.locator("#video-select").inner_text()
        assert page.locator("#link-3d").get_attribute("href") == "/?video=watched.mp4"
        # annotatable like any other: a click is saved under the annotations folder
        box = page.locator("#canvas").bounding_box()
        click(page, box, 400, 300)
        page.evaluate("window.panel.idle()")
        assert saved(settings, "watched").version == 1
    finally:
        app.state.sessions.delete(s.id)


def test_no_video_says_how_to_give_one_in_the_page(browser, tmp_path):
    from panotrack.app.server.main import create_app

    settings = settings_for(tmp_path)
    with serve_in_thread(create_app(settings, processor_factory=FakeFactory())) as base:
        ctx = browser.new_context(viewport={"width": 1280, "height": 800})
        page = ctx.new_page()
        page.goto(f"{base}/annotate.html")
        page.wait_for_function("window.panel && window.panel.ready")
        note = page.locator("#empty")
        assert note.is_visible()
        text = note.inner_text()
        assert "--data-dir" in text and str(settings.data_dirs[0]) in text
        assert "error" not in (page.locator("#save-status").get_attribute("class") or "")
        ctx.close()


def test_a_right_ankle_next_to_the_left_one_is_placed_not_grabbed(server, page):
    """Feet together (or a far person): the third click lands within the left ankle's grab radius
    and must place the right ankle, as the annotator meant; a drag from there still moves it."""
    base, settings = server
    box, view = open_panel(page, base, "clip.mp4", frame=7)
    pts = [(500, 250), (496, 500), (502, 500)]  # 6 screen px between the ankles: inside the 9 px grab radius
    for sx, sy in pts:
        click(page, box, sx, sy)
    page.evaluate("window.panel.idle()")
    kp = joints_of(saved(settings, "clip"), 7, page.evaluate("window.panel.state.track"))
    tol = 0.5 / view.scale + 0.01
    for j, (sx, sy) in enumerate(pts):
        assert kp[j][:2] == pytest.approx(view.image(sx, sy), abs=tol) and kp[j][2] == 2
    assert page.evaluate("window.panel.state.joint") == -1
    # with all three placed, a press-and-drag on the right ankle moves it
    drag(page, box, 502, 500, 0, 12)
    page.evaluate("window.panel.idle()")
    moved = joints_of(saved(settings, "clip"), 7, page.evaluate("window.panel.state.track"))[2]
    assert moved[:2] == pytest.approx(view.image(502, 512), abs=tol)
