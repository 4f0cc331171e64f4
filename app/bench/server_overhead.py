"""Server overhead benchmark: the pipeline alone vs. the same frames through `serve` with a browser.

    baseline   decode + TrackingPipeline.process in a plain loop           (no server)
    control    the same baseline while the browser does the viewer's drawing with no server:
               a recording of the first baseline's results and its panoramas (viewer.py)
    server     the same video as a server session (as fast as it can run), one headless Chromium
               on the page: 3D view through the proxied viser WebSocket, /ws/tracks, panorama JPEGs

Per-frame time = wall time of the whole run / frames; the server run's ends are the play request
and the session's own "ended" event (watched in-process: the harness sends no requests meanwhile).
Overhead = server / baseline - 1, in wall time and in this process's CPU time (the browser runs
in its own processes, so the CPU figure is what the server itself adds). A short warm-up run
comes first; then N server runs interleaved with N + 1 baselines and N + 1 controls, each server
run compared with the mean of the baselines either side of it and with the mean of the controls
either side of it (`paired_overheads`), the medians reported; the CPU other processes took
meanwhile is reported beside them.

In the browser: the 3D updates it drew (new `/status/frame` texts applied to the viser client's
scene tree, seen by a store subscription; the client applies its queued messages once per frame
it draws), its animation frames per second, /ws/tracks messages and panorama images shown.

Cores (cores.py): on a machine with two or more cores this process runs on the first one
with one inference thread, and Chromium on the others, as a robot and a viewer's laptop would;
baselines and the server run share that pinning and thread count, so their ratio is fair.
`shared_cores=True` puts everything on every core (the worst case: browser and tracker compete).
"""
from __future__ import annotations

import contextlib
import os
import re
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from panotrack.pipeline.errors import PanotrackError

from . import cores as bench_cores
from .cores import CorePlan
from .viewer import VIEWER_FRAME_BOX, VIEWPORT, RecordingViewer, launch_chromium, pin_rendering_threads
from .viewer import wait_for as _wait

WARMUP_FRAMES = 10
BENCH_FPS = 10.0  # the test video's frame rate (and the recording's)

COUNT_3D_UPDATES = """() => {
  const frame = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/'));
  const w = frame.contentWindow;
  // subscribe() covers the nodes that exist now: wait for the frame label
  if (!w.__viserSceneTree || !w.__viserSceneTree.getState()['/status/frame']) return false;
  w.__benchTexts = new Set();
  w.__benchFrames = [];
  // every change the client applies to its scene tree: it drains its message queue once per
  // frame it draws, so each new frame text seen here is a tracker frame the 3D view drew
  w.__viserSceneTree.subscribe(() => {
    const n = w.__viserSceneTree.getState()['/status/frame'];
    if (n) w.__benchTexts.add(n.message.props.text);
  });
  // when the 3D view's page got an animation frame: how often its main thread was free to draw
  const tick = () => { w.__benchFrames.push(Date.now()); w.requestAnimationFrame(tick); };
  w.requestAnimationFrame(tick);
  return true;
}"""

# animation frames the 3D view's page got in the last second: high when it has nothing left to do
RECENT_ANIMATION_FRAMES = """() => {
  const w = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/')).contentWindow;
  const now = Date.now();
  return w.__benchFrames.filter(t => t > now - 1000).length;
}"""
SETTLED_FPS = 30  # a page drawing nothing gets ~60; one still compiling shaders, building maps: ~1

BROWSER_COUNTS = """([t0, t1]) => {
  const w = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/')).contentWindow;
  return {texts: w.__benchTexts.size, animationFrames: w.__benchFrames.filter(t => t >= t0 && t <= t1).length,
          images: window.__panotrack.imagesShown, stream: window.__panotrack.framesSeen};
}"""


def make_video(out: Path, frames: int, size: tuple[int, int]) -> Path:
    """The default demo scene (pipeline.scenes), cut to `frames` frames at BENCH_FPS."""
    import dataclasses

    from panotrack.pipeline.scenes.suite import DEFAULT_SCENE, get_scene
    from panotrack.pipeline.scenes.video import render_scene

    scene = dataclasses.replace(get_scene(DEFAULT_SCENE), duration_s=frames / BENCH_FPS, fps=BENCH_FPS,
                                width=size[0], height=size[1], name="bench")
    return render_scene(scene, out).video


def run_baseline(video: Path, strategy: str, model_path: str | None, params: dict, limit: int | None = None,
                 keep_results: bool = False) -> dict:
    from panotrack.app.server.sessions.processing import SessionPipeline
    from panotrack.app.server.sessions.recorded_frames import RecordedFrames

    proc = SessionPipeline(strategy, params, model_path)
    frames = RecordedFrames(video)
    n, per, results = 0, [], []
    t0, c0 = time.perf_counter(), time.process_time()
    while limit is None or n < limit:
        item = frames.read_next()
        if item is None:
            break
        i, t, img = item
        a = time.perf_counter()
        r = proc.process(img, i, t)
        per.append(time.perf_counter() - a)
        if keep_results:
            results.append(r)
        n += 1
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    frames.close()
    out = {"frames": n, "wall_ms_per_frame": 1000 * wall / n, "cpu_ms_per_frame": 1000 * cpu / n,
           "process_ms_median": 1000 * float(np.median(per))}
    if keep_results:
        out["results"] = results
    return out


def run_server(video: Path, strategy: str, model_path: str | None, browser: bool, plan: CorePlan) -> dict:
    import uvicorn

    from ..server.main import create_app, uvicorn_config
    from ..server.deps import sessions_of
    from ..server.settings import Settings

    settings = Settings(data_dirs=(video.parent,), annotations_dir=video.parent / "ann", open_default_session=False,
                        model_path=model_path, default_strategy=strategy)
    app = create_app(settings)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(64)
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn_config(app, "warning"))  # as `serve` runs it
    th = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, name="bench-uvicorn", daemon=True)
    th.start()
    base = f"http://127.0.0.1:{port}"
    out: dict = {"browser": browser}
    pw = chromium = None
    try:
        c = _Http(base)
        _wait(lambda: _ok(c, "/api/info"), 30, "server start")
        sid = c.post("/api/sessions", {"source": video.name, "params": plan.params(), "autoplay": False,
                                       "realtime": False})["id"]
        _wait(lambda: c.get(f"/api/sessions/{sid}")["state"] == "paused", 60, "session ready")
        page = None
        if browser:
            pw, chromium = launch_chromium(video.parent, plan)
            page = chromium.new_page(viewport=VIEWPORT)
            page.goto(base + "/")
            page.wait_for_function("window.__panotrack && window.__panotrack.session", timeout=30_000)
            _wait(lambda: page.evaluate(COUNT_3D_UPDATES), 30, "the 3D view to connect")
            out["chromium_threads_repinned"] = pin_rendering_threads(plan)
            # Software WebGL takes seconds to set the page up (environment map, shaders); a run
            # started before that measured the browser's start-up, not its pace (0 to 39 of 40).
            settle_t0 = time.monotonic()
            _wait(lambda: page.evaluate(RECENT_ANIMATION_FRAMES) >= SETTLED_FPS, 120, "the browser to settle", step=0.5)
            out["browser_settle_s"] = round(time.monotonic() - settle_t0, 1)
            out["viewer_3d_box"] = page.evaluate(VIEWER_FRAME_BOX)
        counts0 = page.evaluate(BROWSER_COUNTS, [0, 0]) if page is not None else None  # may wait seconds for the page
        br0 = browser_cpu() if browser else {}
        # the readings that walk /proc come first: their own CPU is the harness's, not the server's
        others = bench_cores.OthersMonitor()  # while the browser lives: its processes are ours
        ct0 = bench_cores.core_times(Path("/proc/stat").read_text())
        session = sessions_of(app).get(sid)
        c0, th0 = time.process_time(), thread_cpu()
        started = time.time()
        c.post(f"/api/sessions/{sid}/control", {"action": "play"})
        # watched in-process, not over HTTP: the harness's own requests are not the server's work
        _wait(lambda: session.state in ("ended", "error"), 600, "end of video", step=0.25)
        cpu = time.process_time() - c0
        th1 = thread_cpu()
        info = session.info()
        if info["state"] == "error":
            raise PanotrackError(f"bench: the session failed: {info['message']}")
        # the end as the session saw it, not when this loop next looked (up to 0.25 s later)
        wall = ended_at(info["events"]) - started
        busy = bench_cores.core_busy_pct(ct0, bench_cores.core_times(Path("/proc/stat").read_text()))
        out["other_processes_cpu_pct"] = others.pct()
        if browser:
            out["browser_cpu_ms_per_frame"] = {k: round(1000 * (v - br0.get(k, 0.0)) / max(info["processed"], 1), 1)
                                               for k, v in sorted(browser_cpu().items())}
        out["cores"] = bench_cores.check_pinning(plan, browser_expected=browser)
        out["cores"]["chromium_threads_repinned"] = out.pop("chromium_threads_repinned", 0)
        out["cores"]["busy_pct_during_server_run"] = busy  # every process on the machine
        out["session_params"] = info["params"]
        n = info["processed"]
        out["cpu_by_thread_ms_per_frame"] = cpu_breakdown(th0, th1, n)
        out.update(frames=n, wall_ms_per_frame=1000 * wall / n, cpu_ms_per_frame=1000 * cpu / n,
                   process_ms_ema=info["process_ms"], server_ms_ema=info["server_ms"], scene_ms_ema=info["scene_ms"],
                   scene_updates=info["scene_updates"], scene_skipped=info["scene_skipped"])
        if page is not None:
            time.sleep(1.0)  # let the last updates arrive
            counts = page.evaluate(BROWSER_COUNTS, [1000 * started, 1000 * (started + wall)])
            out["frames_in_3d"] = counts["texts"] - counts0["texts"]
            out["images_shown"] = counts["images"] - counts0["images"]
            out["stream_frames"] = counts["stream"] - counts0["stream"]
            out["browser_animation_fps"] = round(counts["animationFrames"] / wall, 1)
    finally:
        if chromium is not None:
            chromium.close()
        if pw is not None:
            pw.stop()
        server.should_exit = True
        th.join(20)
        sock.close()
    return out


def ended_at(events: list[dict]) -> float:
    """Unix time of the session's last "ended" event (GET /api/sessions/{id} `events`)."""
    ends = [e["t"] for e in events if e["state"] == "ended"]
    if not ends:
        raise PanotrackError("bench: the session reports no end of video")
    return ends[-1]


def thread_cpu() -> dict[int, tuple[str, float]]:
    """native thread id -> (name, CPU seconds) for this process, from /proc (Linux)."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            comm, fields = bench_cores.read_stat(f"/proc/self/task/{tid}/stat")
        except OSError:
            continue
        out[int(tid)] = (names.get(int(tid), comm), bench_cores.cpu_ticks(fields) / tick)
    return out


def browser_cpu() -> dict[str, float]:
    """CPU seconds of the Chromium processes below this one, by Chromium process type."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {}
    for pid, comm in bench_cores.descendants(os.getpid()):
        if not bench_cores.is_chromium(comm):
            continue
        try:
            _, fields = bench_cores.read_stat(f"/proc/{pid}/stat")
            args = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        # Chromium rewrites its children's argv into one space-separated string
        kind = m.group(1) if (m := re.search(r"--type=([\w-]+)", args)) else "browser"
        out[kind] = out.get(kind, 0.0) + bench_cores.cpu_ticks(fields) / tick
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
        elif name.startswith(("AnyIO worker", "asyncio_", "uvloop_")):  # asyncio's / uvloop's executor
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


def run(frames: int = 40, size: tuple[int, int] = (1920, 960), strategy: str = "tiles", model_path: str | None = None,
        browser: bool = True, shared_cores: bool = False, repeats: int = 3, log=print) -> dict:
    plan = bench_cores.plan_cores(os.sched_getaffinity(0), shared_cores)
    if plan.pinned and browser:
        bench_cores.find_taskset()  # before minutes of work, not after
    # before the first inference session or thread pool: everything below inherits it
    with bench_cores.pinned_self(plan.pipeline) if plan.pinned else contextlib.nullcontext():
        return _run(frames, size, strategy, model_path, browser, plan, log, repeats)


def viewer_panoramas(video: Path, results: list, count: int = 10) -> list[bytes]:
    """JPEGs of the first frames with their overlays, at the width the viewer's side panel asks for."""
    from panotrack.app.server.sessions.panorama_jpeg import render_overlay
    from panotrack.app.server.sessions.recorded_frames import RecordedFrames

    frames, out = RecordedFrames(video), []
    try:
        while len(out) < min(count, len(results)) and (item := frames.read_next()) is not None:
            out.append(render_overlay(item[2], results[item[0]], VIEWPORT["width"] // 2))
    finally:
        frames.close()
    return out


def paired_overheads(baselines: list[float], servers: list[float]) -> list[float]:
    """Interleaved runs b0 s1 b1 s2 b2 ...: overhead of server run i against the mean of the
    baselines either side of it, in %. Why: on a shared (virtual) machine the pipeline's own
    speed drifts by up to ~20 % over a minute; a server run is only comparable with its neighbours."""
    if len(baselines) != len(servers) + 1:
        raise ValueError("need one baseline before and after every server run")
    return [100.0 * (s / ((baselines[i] + baselines[i + 1]) / 2.0) - 1.0) for i, s in enumerate(servers)]


def median_index(values: list[float]) -> int:
    """Index of the median value (the lower one of the middle two for an even count)."""
    order = sorted(range(len(values)), key=lambda k: values[k])
    return order[(len(values) - 1) // 2]


def _run(frames, size, strategy, model_path, browser, plan: CorePlan, log, repeats: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="panotrack-bench-") as tmp:
        video = make_video(Path(tmp), frames, size)
        log(f"bench: {frames} frames at {size[0]}x{size[1]}, strategy {strategy}, {repeats} server runs between "
            f"baselines; {plan.describe()}")
        # the first session in a process runs slower (allocations, caches): not part of any figure
        run_baseline(video, strategy, model_path, plan.params(), limit=WARMUP_FRAMES)
        others, baselines, alone, servers = [], [], [], []
        viewer: RecordingViewer | None = None

        def baselines_now():
            nonlocal viewer
            mon = bench_cores.OthersMonitor()
            b = run_baseline(video, strategy, model_path, plan.params(), keep_results=browser and viewer is None)
            others.append(mon.pct())
            baselines.append(b)
            log(f"  baseline: {b['wall_ms_per_frame']:.1f} ms/frame")
            if not browser:
                return
            if viewer is None:  # the recording and the panoramas: the first baseline's own results
                results = b.pop("results")
                viewer = RecordingViewer(Path(tmp), plan, results, BENCH_FPS, viewer_panoramas(video, results))
            with viewer.playing() as drawn:
                mon = bench_cores.OthersMonitor()
                v = run_baseline(video, strategy, model_path, plan.params())
                others.append(mon.pct())
            v["drawn"] = drawn
            alone.append(v)
            log(f"  baseline, browser drawing a recording of it: {v['wall_ms_per_frame']:.1f} ms/frame")

        try:
            baselines_now()
            for _ in range(repeats):
                srv = run_server(video, strategy, model_path, browser, plan)
                others.append(srv["other_processes_cpu_pct"])
                servers.append(srv)
                log(f"  server{' + 1 browser' if browser else ''}: {srv['wall_ms_per_frame']:.1f} ms/frame")
                baselines_now()
        finally:
            if viewer is not None:
                viewer.close()
        if max(others) > 5:
            log(f"  warning: other processes used up to {max(others)} % of the machine meanwhile: not a quiet run")
    walls = paired_overheads([b["wall_ms_per_frame"] for b in baselines], [s["wall_ms_per_frame"] for s in servers])
    cpus = paired_overheads([b["cpu_ms_per_frame"] for b in baselines], [s["cpu_ms_per_frame"] for s in servers])
    k = median_index(walls)  # the run reported in detail
    srv, b1, b2 = servers[k], baselines[k], baselines[k + 1]
    base = (b1["wall_ms_per_frame"] + b2["wall_ms_per_frame"]) / 2
    base_cpu = (b1["cpu_ms_per_frame"] + b2["cpu_ms_per_frame"]) / 2
    result = {
        "frames": frames, "size": list(size), "strategy": strategy, "cores": srv["cores"],
        "session_params": srv["session_params"], "repeats": repeats,
        "other_processes_cpu_pct": others,  # of the whole machine, per run in order (baseline, server, baseline, ...)
        "overhead_pct_runs": [round(v, 1) for v in walls],
        "cpu_overhead_pct_runs": [round(v, 1) for v in cpus],
        "baselines_ms_per_frame": [round(b["wall_ms_per_frame"], 2) for b in baselines],
        "servers_ms_per_frame": [round(s["wall_ms_per_frame"], 2) for s in servers],
        "median_run": k + 1,
        "baseline_ms_per_frame": round(base, 2),
        "baseline_before_after_ms": [round(b1["wall_ms_per_frame"], 2), round(b2["wall_ms_per_frame"], 2)],
        "baseline_spread_ms": round(abs(b1["wall_ms_per_frame"] - b2["wall_ms_per_frame"]), 2),
        "server_ms_per_frame": round(srv["wall_ms_per_frame"], 2),
        "overhead_pct": round(walls[k], 1),
        "baseline_cpu_ms_per_frame": round(base_cpu, 2),
        "server_cpu_ms_per_frame": round(srv["cpu_ms_per_frame"], 2),
        "cpu_overhead_pct": round(cpus[median_index(cpus)], 1),
        "tracker_thread_publish_ms": srv["server_ms_ema"],
        "scene_update_ms": srv["scene_ms_ema"],
        "pipeline_ms_in_server": srv["process_ms_ema"],
        "scene_updates": srv["scene_updates"], "scene_skipped": srv["scene_skipped"],
        "cpu_by_thread_ms_per_frame": srv["cpu_by_thread_ms_per_frame"],
    }
    if browser:
        v_walls = paired_overheads([a["wall_ms_per_frame"] for a in alone], [s["wall_ms_per_frame"] for s in servers])
        v_cpus = paired_overheads([a["cpu_ms_per_frame"] for a in alone], [s["cpu_ms_per_frame"] for s in servers])
        browser_cost = [100.0 * (a["wall_ms_per_frame"] / b["wall_ms_per_frame"] - 1.0) for a, b in zip(alone, baselines)]
        result.update(
            viewer_alone_ms_per_frame=[round(a["wall_ms_per_frame"], 2) for a in alone],
            viewer_alone_cost_pct_runs=[round(v, 1) for v in browser_cost],
            viewer_alone_cost_pct=round(browser_cost[median_index(browser_cost)], 1),
            viewer_alone_3d=[{"updates": a["drawn"].get("updates"), "frames": a["frames"],
                              "animation_fps": a["drawn"].get("animation_fps"), "images": a["drawn"].get("images")}
                             for a in alone],
            viewer_alone_3d_box=alone[0]["drawn"].get("box"), viewer_3d_box=srv.get("viewer_3d_box"),
            overhead_vs_viewer_pct_runs=[round(v, 1) for v in v_walls],
            cpu_overhead_vs_viewer_pct_runs=[round(v, 1) for v in v_cpus],
            overhead_vs_viewer_pct=round(v_walls[median_index(v_walls)], 1),
            cpu_overhead_vs_viewer_pct=round(v_cpus[median_index(v_cpus)], 1),
        )
        result.update(frames_in_3d=srv["frames_in_3d"], frames_processed=srv["frames"],
                      stream_frames=srv["stream_frames"], panorama_images=srv["images_shown"],
                      browser_animation_fps=srv["browser_animation_fps"], browser_settle_s=srv["browser_settle_s"],
                      browser_cpu_ms_per_frame=srv["browser_cpu_ms_per_frame"])
    return result
