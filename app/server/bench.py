"""Server overhead benchmark: the pipeline alone vs. the same frames through `serve` with a browser.

    baseline   decode + TrackingPipeline.process in a plain loop           (no server)
    server     the same video as a server session (as fast as it can run), one headless Chromium
               on the page: 3D view through the proxied viser WebSocket, /ws/tracks, panorama JPEGs

Per-frame time = wall time of the whole run / frames. Overhead = server / baseline - 1. The 3D
update rate is counted in the browser: distinct `/status/frame` texts the viser client received
(a zustand store subscription), against frames processed. Baselines run before and after the
server run and are averaged, so drift on a shared machine shows up as their spread.
"""
from __future__ import annotations

import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from pipeline.errors import PanotrackError

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]

COUNT_3D_UPDATES = """() => {
  const frame = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/'));
  const w = frame.contentWindow;
  if (!w.__viserSceneTree) return false;
  w.__benchTexts = new Set();
  w.__viserSceneTree.subscribe((s) => {
    const n = s['/status/frame'];
    if (n) w.__benchTexts.add(n.message.props.text);
  });
  return true;
}"""


def make_video(path: Path, frames: int, size: tuple[int, int]) -> Path:
    """Real person pixels (the panorama sample), turned 6 px per frame so people move."""
    import cv2

    from pipeline.panorama_sample import default_sample

    pano = default_sample(*size).image
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    for i in range(frames):
        vw.write(np.roll(pano, 6 * i, axis=1))
    vw.release()
    return path


def run_baseline(video: Path, strategy: str, model_path: str | None) -> dict:
    from .frame_store import RecordedFrames
    from .processing import SessionPipeline

    proc = SessionPipeline(strategy, {}, model_path)
    frames = RecordedFrames(video)
    n, per = 0, []
    t0 = time.perf_counter()
    while True:
        item = frames.read_next()
        if item is None:
            break
        i, t, img = item
        a = time.perf_counter()
        proc.process(img, i, t)
        per.append(time.perf_counter() - a)
        n += 1
    wall = time.perf_counter() - t0
    frames.close()
    return {"frames": n, "wall_ms_per_frame": 1000 * wall / n, "process_ms_median": 1000 * float(np.median(per))}


def run_server(video: Path, strategy: str, model_path: str | None, browser: bool) -> dict:
    import httpx
    import uvicorn

    from .main import create_app
    from .settings import Settings

    settings = Settings(data_dirs=(video.parent,), annotations_dir=video.parent / "ann", open_default_session=False,
                        model_path=model_path, default_strategy=strategy)
    app = create_app(settings)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    th = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, name="bench-uvicorn", daemon=True)
    th.start()
    base = f"http://127.0.0.1:{port}"
    out: dict = {"browser": browser}
    pw = chromium = None
    try:
        with httpx.Client(base_url=base, timeout=30) as c:
            _wait(lambda: _ok(c, "/api/info"), 30, "server start")
            sid = c.post("/api/sessions", json={"source": video.name, "autoplay": False, "realtime": False}).json()["id"]
            _wait(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "paused", 60, "session ready")
            page = None
            if browser:
                from playwright.sync_api import sync_playwright

                if not Path(CHROMIUM).exists():
                    raise PanotrackError("bench: Debian chromium is missing (apt-get install chromium), or pass --no-browser")
                pw = sync_playwright().start()
                chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                page = chromium.new_page(viewport={"width": 1400, "height": 800})
                page.goto(base + "/")
                page.wait_for_function("window.__panotrack && window.__panotrack.session", timeout=30_000)
                deadline = time.monotonic() + 30
                while not page.evaluate(COUNT_3D_UPDATES):
                    if time.monotonic() > deadline:
                        raise PanotrackError("bench: the 3D view did not connect")
                    time.sleep(0.2)
            t0 = time.perf_counter()
            c.post(f"/api/sessions/{sid}/control", json={"action": "play"})
            info = _wait(lambda: (lambda j: j if j["state"] == "ended" else None)(c.get(f"/api/sessions/{sid}").json()),
                         600, "end of video", step=0.05)
            wall = time.perf_counter() - t0
            n = info["processed"]
            out.update(frames=n, wall_ms_per_frame=1000 * wall / n, process_ms_ema=info["process_ms"],
                       server_ms_ema=info["server_ms"])
            if page is not None:
                time.sleep(1.0)  # let the last updates arrive
                out["frames_in_3d"] = page.evaluate(
                    "() => [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/')).contentWindow.__benchTexts.size")
                out["images_shown"] = page.evaluate("window.__panotrack.imagesShown")
                out["stream_frames"] = page.evaluate("window.__panotrack.framesSeen")
    finally:
        if chromium is not None:
            chromium.close()
        if pw is not None:
            pw.stop()
        server.should_exit = True
        th.join(20)
        sock.close()
    return out


def _ok(c, path) -> bool:
    try:
        return c.get(path).status_code == 200
    except Exception:
        return False


def _wait(pred, timeout, what, step=0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise PanotrackError(f"bench: timed out waiting for {what}")


def run(frames: int = 40, size: tuple[int, int] = (1920, 960), strategy: str = "tiles", model_path: str | None = None,
        browser: bool = True, log=print) -> dict:
    with tempfile.TemporaryDirectory(prefix="panotrack-bench-") as tmp:
        video = make_video(Path(tmp) / "bench.avi", frames, size)
        log(f"bench: {frames} frames at {size[0]}x{size[1]}, strategy {strategy}")
        b1 = run_baseline(video, strategy, model_path)
        log(f"  baseline (before): {b1['wall_ms_per_frame']:.1f} ms/frame")
        srv = run_server(video, strategy, model_path, browser)
        log(f"  server{' + 1 browser' if browser else ''}: {srv['wall_ms_per_frame']:.1f} ms/frame")
        b2 = run_baseline(video, strategy, model_path)
        log(f"  baseline (after): {b2['wall_ms_per_frame']:.1f} ms/frame")
    base = (b1["wall_ms_per_frame"] + b2["wall_ms_per_frame"]) / 2
    result = {
        "frames": frames, "size": list(size), "strategy": strategy,
        "baseline_ms_per_frame": round(base, 2),
        "baseline_spread_ms": round(abs(b1["wall_ms_per_frame"] - b2["wall_ms_per_frame"]), 2),
        "server_ms_per_frame": round(srv["wall_ms_per_frame"], 2),
        "overhead_pct": round(100 * (srv["wall_ms_per_frame"] / base - 1), 1),
        "server_publish_ms": srv["server_ms_ema"],
        "pipeline_ms_in_server": srv["process_ms_ema"],
    }
    if browser:
        result.update(frames_in_3d=srv["frames_in_3d"], frames_processed=srv["frames"],
                      stream_frames=srv["stream_frames"], panorama_images=srv["images_shown"])
    return result
