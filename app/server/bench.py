"""Server overhead benchmark: the pipeline alone vs. the same frames through `serve` with a browser.

    baseline   decode + TrackingPipeline.process in a plain loop           (no server)
    server     the same video as a server session (as fast as it can run), one headless Chromium
               on the page: 3D view through the proxied viser WebSocket, /ws/tracks, panorama JPEGs

Per-frame time = wall time of the whole run / frames. Overhead = server / baseline - 1, in wall
time and in this process's CPU time (the browser runs in its own processes, so the CPU figure is
what the server itself adds, whatever else the machine is doing). The 3D
update rate is counted in the browser: distinct `/status/frame` texts the viser client received
(a zustand store subscription), against frames processed. Baselines run before and after the
server run and are averaged, so drift on a shared machine shows up as their spread.
"""
from __future__ import annotations

import os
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
  // sample the client's scene tree every 5 ms: a lower bound on the 3D updates it applied
  w.setInterval(() => {
    const n = w.__viserSceneTree.getState()['/status/frame'];
    if (n) w.__benchTexts.add(n.message.props.text);
  }, 5);
  return true;
}"""


def make_video(out: Path, frames: int, size: tuple[int, int]) -> Path:
    """The default demo scene (scene engineer's renderer), cut to `frames` frames at 10 fps."""
    import dataclasses

    from pipeline.scenes.suite import DEFAULT_SCENE, get_scene
    from pipeline.scenes.video import render_scene

    scene = dataclasses.replace(get_scene(DEFAULT_SCENE), duration_s=frames / 10.0, fps=10.0,
                                width=size[0], height=size[1], name="bench")
    return render_scene(scene, out).video


def run_baseline(video: Path, strategy: str, model_path: str | None) -> dict:
    from .frame_store import RecordedFrames
    from .processing import SessionPipeline

    proc = SessionPipeline(strategy, {}, model_path)
    frames = RecordedFrames(video)
    n, per = 0, []
    t0, c0 = time.perf_counter(), time.process_time()
    while True:
        item = frames.read_next()
        if item is None:
            break
        i, t, img = item
        a = time.perf_counter()
        proc.process(img, i, t)
        per.append(time.perf_counter() - a)
        n += 1
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    frames.close()
    return {"frames": n, "wall_ms_per_frame": 1000 * wall / n, "cpu_ms_per_frame": 1000 * cpu / n,
            "process_ms_median": 1000 * float(np.median(per))}


def run_server(video: Path, strategy: str, model_path: str | None, browser: bool) -> dict:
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
        c = _Http(base)
        _wait(lambda: _ok(c, "/api/info"), 30, "server start")
        sid = c.post("/api/sessions", {"source": video.name, "autoplay": False, "realtime": False})["id"]
        _wait(lambda: c.get(f"/api/sessions/{sid}")["state"] == "paused", 60, "session ready")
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
        t0, c0, th0 = time.perf_counter(), time.process_time(), thread_cpu()
        c.post(f"/api/sessions/{sid}/control", {"action": "play"})
        info = _wait(lambda: (lambda j: j if j["state"] == "ended" else None)(c.get(f"/api/sessions/{sid}")),
                     600, "end of video", step=0.5)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        n = info["processed"]
        out["cpu_by_thread_ms_per_frame"] = cpu_breakdown(th0, thread_cpu(), n)
        out.update(frames=n, wall_ms_per_frame=1000 * wall / n, cpu_ms_per_frame=1000 * cpu / n,
                   process_ms_ema=info["process_ms"], server_ms_ema=info["server_ms"], scene_ms_ema=info["scene_ms"],
                   scene_updates=info["scene_updates"], scene_skipped=info["scene_skipped"])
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


def thread_cpu() -> dict[int, tuple[str, float]]:
    """native thread id -> (name, CPU seconds) for this process, from /proc (Linux)."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            stat = Path(f"/proc/self/task/{tid}/stat").read_text()
        except OSError:
            continue
        comm = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        out[int(tid)] = (names.get(int(tid), comm), (int(fields[11]) + int(fields[12])) / tick)
    return out


def cpu_breakdown(before: dict, after: dict, frames: int) -> dict[str, float]:
    """CPU ms per frame by thread role (threads that came and went during the run count from 0)."""
    roles: dict[str, float] = {}
    for tid, (name, cpu) in after.items():
        d = cpu - before.get(tid, (name, 0.0))[1]
        if d <= 0:
            continue
        if name.startswith("session-") and name.endswith("-3d"):
            role = "3D scene updates (publisher thread)"
        elif name.startswith("session-"):
            role = "session worker: decode + pipeline (Python side)"
        elif name == "bench-uvicorn":
            role = "uvicorn event loop: HTTP, /ws/tracks, viser proxy"
        elif name.startswith("AnyIO worker") or name.startswith("asyncio_"):
            role = "thread pool: panorama JPEGs, sync routes"
        elif name.startswith(("Thread-", "ThreadPoolExecutor")) or "viser" in name.lower():
            role = "viser server thread and others"
        elif name == "MainThread":
            role = "benchmark harness (main thread)"
        else:
            role = "native threads (onnxruntime, OpenCV)"
        roles[role] = roles.get(role, 0.0) + 1000 * d / frames
    return {k: round(v, 1) for k, v in sorted(roles.items(), key=lambda kv: -kv[1])}


class _Http:
    """Just enough JSON over HTTP for the harness (stdlib: no client library needed)."""

    def __init__(self, base: str):
        self.base = base

    def _call(self, path: str, data: dict | None = None):
        import json
        import urllib.request

        req = urllib.request.Request(self.base + path, method="GET" if data is None else "POST",
                                     data=None if data is None else json.dumps(data).encode(),
                                     headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read() or b"null")

    def get(self, path: str):
        return self._call(path)

    def post(self, path: str, data: dict):
        return self._call(path, data)


def _ok(c, path) -> bool:
    try:
        c.get(path)
        return True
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
        video = make_video(Path(tmp), frames, size)
        log(f"bench: {frames} frames at {size[0]}x{size[1]}, strategy {strategy}")
        b1 = run_baseline(video, strategy, model_path)
        log(f"  baseline (before): {b1['wall_ms_per_frame']:.1f} ms/frame")
        srv = run_server(video, strategy, model_path, browser)
        log(f"  server{' + 1 browser' if browser else ''}: {srv['wall_ms_per_frame']:.1f} ms/frame")
        b2 = run_baseline(video, strategy, model_path)
        log(f"  baseline (after): {b2['wall_ms_per_frame']:.1f} ms/frame")
    base = (b1["wall_ms_per_frame"] + b2["wall_ms_per_frame"]) / 2
    base_cpu = (b1["cpu_ms_per_frame"] + b2["cpu_ms_per_frame"]) / 2
    result = {
        "frames": frames, "size": list(size), "strategy": strategy,
        "baseline_ms_per_frame": round(base, 2),
        "baseline_spread_ms": round(abs(b1["wall_ms_per_frame"] - b2["wall_ms_per_frame"]), 2),
        "server_ms_per_frame": round(srv["wall_ms_per_frame"], 2),
        "overhead_pct": round(100 * (srv["wall_ms_per_frame"] / base - 1), 1),
        "baseline_cpu_ms_per_frame": round(base_cpu, 2),
        "server_cpu_ms_per_frame": round(srv["cpu_ms_per_frame"], 2),
        "cpu_overhead_pct": round(100 * (srv["cpu_ms_per_frame"] / base_cpu - 1), 1),
        "tracker_thread_publish_ms": srv["server_ms_ema"],
        "scene_update_ms": srv["scene_ms_ema"],
        "pipeline_ms_in_server": srv["process_ms_ema"],
        "scene_updates": srv["scene_updates"], "scene_skipped": srv["scene_skipped"],
        "cpu_by_thread_ms_per_frame": srv["cpu_by_thread_ms_per_frame"],
    }
    if browser:
        result.update(frames_in_3d=srv["frames_in_3d"], frames_processed=srv["frames"],
                      stream_frames=srv["stream_frames"], panorama_images=srv["images_shown"])
    return result
