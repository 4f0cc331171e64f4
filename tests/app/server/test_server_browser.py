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

    from pipeline.scenes.suite import DEFAULT_SCENE, get_scene
    from pipeline.scenes.video import render_scene

    scene = dataclasses.replace(get_scene(DEFAULT_SCENE), duration_s=1.5, fps=10.0, width=1280, height=640, name="short_demo")
    r = render_scene(scene, out)
    return r.video, r.annotations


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
                errors = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto(url)
                page.wait_for_function("window.__panotrack && window.__panotrack.framesSeen >= 1"
                                       " && window.__panotrack.info", timeout=60_000)
                n1, f1 = page.evaluate("[window.__panotrack.framesSeen, window.__panotrack.lastFrame.frame]")
                if page.evaluate("window.__panotrack.info.state") == "ended":
                    page.click("#btn-play")  # the short scene is over already: play it again (from the cache)
                page.wait_for_function(f"window.__panotrack.framesSeen >= {n1 + 2}"
                                       f" && window.__panotrack.lastFrame.frame != {f1}", timeout=30_000)
                page.wait_for_function("window.__panotrack.imagesShown >= 1", timeout=30_000)
                deadline = time.monotonic() + 30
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
                                         ".some(n => n.startsWith('/tracks/') && n.endsWith('/skeleton'))", timeout=30_000)
                assert "/robot/camera" in player.evaluate("() => Object.keys(window.__viserSceneTree.getState())")
            finally:
                browser.close()
        time.sleep(0.5)
    finally:
        code, err = stop_serve(proc)
    assert code == 0, err
    assert "Traceback" not in err and "threads still running" not in err, err
