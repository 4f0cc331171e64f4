"""`panotrack serve` end to end: the real command, the real pose model, a real headless Chromium.

The source is a short rendered scene (the scene engineer's default demo, cut to 1.5 s at 10 fps
and 1280x640) with its ground-truth file. The page must load, the 3D scene (read from viser's
own scene tree in the iframe) must hold the robot, the tracks, their skeletons and the ground
truth, and frames must advance; the exported standalone HTML must play from disk; SIGINT must
stop the server cleanly with no thread left.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from server_support import start_serve, stop_serve

ROOT = Path(__file__).resolve().parents[3]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


def short_scene(out: Path) -> tuple[Path, Path]:
    import dataclasses

    from panotrack.pipeline.scenes.suite import DEFAULT_SCENE, get_scene
    from panotrack.pipeline.scenes.video import render_scene

    scene = dataclasses.replace(get_scene(DEFAULT_SCENE), duration_s=1.5, fps=10.0, width=1280, height=640, name="short_demo")
    r = render_scene(scene, out)
    return r.video, r.annotations


def js_errors(page) -> list[str]:
    """The page's JavaScript errors, as they happen."""
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    return errors


def scene_nodes(page) -> list[str]:
    frame = next(f for f in page.frames if "/viser/" in f.url)
    return frame.evaluate("() => window.__viserSceneTree ? Object.keys(window.__viserSceneTree.getState()) : []")


@pytest.mark.model
@pytest.mark.browser
def test_serve_shows_robot_tracks_skeletons_and_advancing_frames(tmp_path):
    from playwright.sync_api import sync_playwright

    assert Path(CHROMIUM).exists(), "Debian chromium is missing: run scripts/setup.sh (apt-get install chromium)"
    video, truth = short_scene(tmp_path)
    proc, started = start_serve([str(video), "--data-dir", str(tmp_path), "--annotations", str(truth.parent),
                                 "--strategy", "tiles"], cwd=tmp_path)
    try:
        url = started["url"]
        assert url.startswith("http://127.0.0.1:") and started["source"] == "short_demo.mp4"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 800})
                errors = js_errors(page)
                page.goto(url)
                # the server waited on the first frame; the page started it: it plays to the end
                page.wait_for_function("window.__panotrack && window.__panotrack.framesSeen >= 1"
                                       " && window.__panotrack.info && window.__panotrack.info.played"
                                       " && window.__panotrack.info.state === 'ended'", timeout=60_000)
                n1, f1 = page.evaluate("[window.__panotrack.framesSeen, window.__panotrack.lastFrame.frame]")
                page.click("#btn-play")  # again from the start (from the cache)
                page.wait_for_function(f"window.__panotrack.framesSeen >= {n1 + 2}"
                                       f" && window.__panotrack.lastFrame.frame != {f1}", timeout=60_000)
                page.wait_for_function("window.__panotrack.imagesShown >= 1", timeout=60_000)
                deadline = time.monotonic() + 60
                nodes: list[str] = []
                while time.monotonic() < deadline:
                    nodes = scene_nodes(page)
                    if any(n.endswith("/skeleton") for n in nodes):
                        break
                    time.sleep(0.3)
                assert "/robot/camera" in nodes and "/ground/rings" in nodes
                assert any(n.startswith("/tracks/") and n.endswith("/body") for n in nodes), nodes
                assert any(n.startswith("/tracks/") and n.endswith("/skeleton") for n in nodes), nodes
                assert any(n.startswith("/ground_truth/") and n.endswith("/marker") for n in nodes), nodes
                last = page.evaluate("window.__panotrack.lastFrame")
                assert last["tracks"] and any(t["keypoints"] for t in last["tracks"])
                assert page.locator("#state").inner_text() in ("playing", "ended")
                assert errors == []
                sid = page.evaluate("window.__panotrack.session")
                page.close()  # the browser disconnects mid-stream: the server carries on
                # the demo export: a standalone HTML file that plays the 3D view from disk
                html = browser.new_context().request.get(url.rstrip("/") + f"/api/sessions/{sid}/recording.html")
                assert html.ok
                (tmp_path / "demo.html").write_bytes(html.body())
                player = browser.new_page()
                player.goto((tmp_path / "demo.html").as_uri())
                player.wait_for_function("() => window.__viserSceneTree && Object.keys(window.__viserSceneTree.getState())"
                                         ".some(n => n.startsWith('/tracks/') && n.endsWith('/skeleton'))", timeout=60_000)
                assert "/robot/camera" in player.evaluate("() => Object.keys(window.__viserSceneTree.getState())")
            finally:
                browser.close()
        time.sleep(0.5)
    finally:
        code, err = stop_serve(proc)
    assert code == 0, err
    assert "Traceback" not in err and "threads still running" not in err, err


@pytest.mark.model
@pytest.mark.browser
def test_click_a_person_in_the_panorama_and_make_them_the_target(tmp_path):
    """The operator's "follow this one": the real tracker on a rendered scene with the target ahead
    and a second person behind the robot. Going back to frame 10, a click on the second person in
    the panorama selects them, T hands them the target, and the frames tracked next carry their
    id as target_id on /ws/tracks and in the exported tracks JSONL."""
    import dataclasses
    import json

    from playwright.sync_api import sync_playwright

    from panotrack.pipeline.scenes.suite import DEFAULT_SCENE, get_scene
    from panotrack.pipeline.scenes.video import render_scene

    scene = dataclasses.replace(get_scene(DEFAULT_SCENE), duration_s=2.0, fps=10.0, width=1280, height=640, name="handover")
    video = render_scene(scene, tmp_path).video
    proc, started = start_serve([str(video), "--data-dir", str(tmp_path), "--strategy", "tiles"], cwd=tmp_path)
    try:
        url = started["url"]
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 800})
                errors = js_errors(page)
                page.goto(url)
                page.wait_for_function("window.__panotrack.info && window.__panotrack.info.state === 'ended'", timeout=90_000)
                sid = page.evaluate("window.__panotrack.session")
                page.evaluate(f"fetch('/api/sessions/{sid}/control', {{method: 'POST', headers: {{'Content-Type': 'application/json'}},"
                              " body: JSON.stringify({action: 'seek', value: 10})})")
                page.wait_for_function("window.__panotrack.imgFrame === 10 && window.__panotrack.lastFrame.frame === 10", timeout=60_000)
                shown = page.evaluate("window.__panotrack.results.get(10)")
                old = shown["target_id"]
                other = [t for t in shown["tracks"] if t["confirmed"] and not t["is_target"] and t["box"]]
                assert old is not None and other, shown["tracks"]
                pick = other[0]
                # where the box's centre is on screen: the image is drawn with object-fit: contain
                W, H = shown["image_size"]
                box = page.locator("#pano").bounding_box()
                nat = page.evaluate("[document.getElementById('pano').naturalWidth, document.getElementById('pano').naturalHeight]")
                s = min(box["width"] / nat[0], box["height"] / nat[1])
                ox, oy = (box["width"] - nat[0] * s) / 2, (box["height"] - nat[1] * s) / 2
                u = ((pick["box"][0] + pick["box"][2]) / 2) % W
                v = (pick["box"][1] + pick["box"][3]) / 2
                page.mouse.click(box["x"] + ox + u / W * nat[0] * s, box["y"] + oy + v / H * nat[1] * s)
                page.wait_for_function(f"window.__panotrack.selected === {pick['id']}")
                assert page.locator("#inspector").is_visible() and f"#{pick['id']}" in page.locator("#insp-title").inner_text()
                # a second client on /ws/tracks, as a robot controller would listen
                page.evaluate(f"""window.__heard = []; const ws = new WebSocket(`ws://${{location.host}}/ws/tracks?session={sid}`);
                    ws.onmessage = (e) => {{ const m = JSON.parse(e.data); if (m.type === 'frame') window.__heard.push(m); }};
                    window.__ws = ws;""")
                page.wait_for_function("window.__ws.readyState === 1")
                page.keyboard.press("t")
                page.wait_for_function("window.__panotrack.handover !== null", timeout=60_000)
                page.wait_for_function("window.__panotrack.info.cached === 11", timeout=60_000)  # frames after 10 dropped
                page.keyboard.press(" ")
                page.wait_for_function("window.__heard.filter(m => m.frame > 10).length >= 5", timeout=60_000)
                heard = [m for m in page.evaluate("window.__heard") if m["frame"] > 10]
                assert heard[0]["frame"] == 11 and heard[0]["target_handover"] == {"from": old, "to": pick["id"]}
                assert [m["target_id"] for m in heard[:5]] == [pick["id"]] * 5
                page.wait_for_function("window.__panotrack.info.state === 'ended'", timeout=60_000)
                jsonl = browser.new_context().request.get(url.rstrip("/") + f"/api/sessions/{sid}/tracks.jsonl").text()
                got = {x["frame"]: x for x in map(json.loads, jsonl.splitlines())}
                assert sorted(got) == list(range(20))
                assert got[10]["target_id"] == old and got[11]["target_handover"] == {"from": old, "to": pick["id"]}
                assert [got[f]["target_id"] for f in range(11, 16)] == [pick["id"]] * 5
                assert all("target_handover" not in got[f] for f in got if f != 11)
                # the 3D view draws each track's 2σ ground ellipse
                nodes = scene_nodes(page)
                assert any(n.startswith("/tracks/") and n.endswith("/ellipse") for n in nodes), nodes
                assert errors == []
            finally:
                browser.close()
    finally:
        code, err = stop_serve(proc)
    assert code == 0 and "Traceback" not in err, err
