"""The benchmark's browser: one pinned headless Chromium, and the viewer-only baseline.

`launch_chromium` starts the Debian Chromium the way both halves of `bench-server` use it: on
the plan's browser cores (a taskset wrapper, the Playwright driver moved there too), software
WebGL. `RecordingViewer` is the control for what that browser costs the pipeline by itself:
on a 2-core machine the viewer's "laptop" is the tracker's neighbouring core, and a browser
drawing a 3D scene there slows the tracker through the shared caches and memory even when no
server exists. It plays a `.viser` recording of the same tracker results in a page laid out as
the viewer's (header, the 3D view in the left half, panoramas with overlays pulled at the
viewer's pace in the right half), from static files served by a stdlib HTTP server in a process
of its own on the browser's cores. A baseline run inside `RecordingViewer.playing()` is then
"pipeline + the browser doing the viewer's drawing", and the server run's difference from it is
what the server itself adds.
"""
from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from panotrack.pipeline.errors import PanotrackError

from . import cores as bench_cores
from .cores import CorePlan

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 1400, "height": 800}

# The viewer page (web_static/viewer.css): a header row, then the 3D view and the side panel with
# the panorama sharing the width; the page pulls a panorama at most PANO_HZ a second, one in
# flight (web_static/viewer.js). The control page does the same with recorded panoramas, so the
# browser's core decodes and draws what it does in the server run; both 3D boxes are reported.
CONTROL_PAGE = """<!doctype html><meta charset="utf-8"><title>panotrack bench: viewer alone</title>
<style>body{margin:0;height:100vh;display:flex;flex-direction:column;background:#15171c}
header{height:%(header)dpx;flex:none}main{flex:1;display:flex;min-height:0}
iframe{flex:1 1 50%%;border:0;min-width:0}#side{flex:1 1 50%%;min-width:0}
#pano{width:100%%;display:block;aspect-ratio:2/1}</style>
<header></header><main><iframe id="viser" src="/viser/index.html?playbackPath=/recording.viser"></iframe>
<div id="side"><img id="pano" alt=""></div></main>
<script>
  const N = %(panoramas)d, PANO_HZ = %(hz)d, img = document.getElementById("pano");
  let n = 0, last = 0;
  window.__imagesShown = 0;
  function next() {
    const wait = last + 1000 / PANO_HZ - performance.now();
    if (wait > 0) { setTimeout(next, wait); return; }
    last = performance.now();
    img.src = `/pano/${n %% N}.jpg?n=${n}`;  // a new URL each time: decoded again, as in the viewer
    n += 1;
  }
  img.onload = () => { window.__imagesShown += 1; next(); };
  img.onerror = next;
  next();
</script>"""
PANO_HZ = 4  # web_static/viewer.js PANO_HZ
HEADER_PX = 68  # the viewer's header at 1400 px wide: two rows of controls
RECORDING_MIN_S = 150.0  # longer than any baseline plus the page's set-up: it never runs out mid-run

VIEWER_FRAME_BOX = """() => {
  const f = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/'));
  const r = f.getBoundingClientRect();
  return [Math.round(r.width), Math.round(r.height)];
}"""

# the control page: the same counters as the server run's page, without the viewer's own ones
COUNT_DRAWN = """() => {
  const w = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/')).contentWindow;
  if (!w.__viserSceneTree || !w.__viserSceneTree.getState()['/status/frame']) return false;
  if (!w.__benchTexts) {
    w.__benchTexts = []; w.__benchFrames = [];
    // each change of the frame text: the recording repeats, so texts recur and a set would undercount
    let last = null;
    w.__viserSceneTree.subscribe(() => {
      const n = w.__viserSceneTree.getState()['/status/frame'];
      if (n && n.message.props.text !== last) { last = n.message.props.text; w.__benchTexts.push(Date.now()); }
    });
    const tick = () => { w.__benchFrames.push(Date.now()); w.requestAnimationFrame(tick); };
    w.requestAnimationFrame(tick);
  }
  return true;
}"""
DRAWN_BETWEEN = """([t0, t1]) => {
  const w = [...document.querySelectorAll('iframe')].find(f => f.src.includes('/viser/')).contentWindow;
  return {updates: w.__benchTexts.filter(t => t >= t0 && t <= t1).length, images: window.__imagesShown,
          animationFrames: w.__benchFrames.filter(t => t >= t0 && t <= t1).length,
          recent: w.__benchFrames.filter(t => t > Date.now() - 1000).length};
}"""
DRAWING_FPS = 5  # animation frames a second of a page that draws the recording (~10 on one core)
STEADY_CHECKS = 4  # polled every 0.5 s


def launch_chromium(folder: Path, plan: CorePlan):
    """(playwright, browser): Chromium on the plan's browser cores, the Playwright driver with it."""
    from playwright.sync_api import sync_playwright

    if not Path(CHROMIUM).exists():
        raise PanotrackError("bench: Debian chromium is missing (apt-get install chromium), or pass --no-browser")
    executable = CHROMIUM
    if plan.pinned:
        executable = str(bench_cores.chromium_wrapper(folder, CHROMIUM, plan.browser, bench_cores.find_taskset()))
    pw = sync_playwright().start()
    try:
        if plan.pinned:
            # the Playwright driver is the viewer's side too (it relays the browser's events)
            for pid, _ in bench_cores.descendants(os.getpid()):
                bench_cores.pin_process(pid, plan.browser)
        return pw, pw.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
    except Exception:
        pw.stop()
        raise


def pin_rendering_threads(plan: CorePlan) -> int:
    """Once a page has drawn its first 3D frame: move SwiftShader's worker threads (which start
    with the WebGL context, on cores of their own choosing) back to the browser's cores, and check
    the kernel's view of every process. How many threads were moved; 0 when nothing is pinned."""
    if not plan.pinned:
        return 0
    time.sleep(1.0)  # the WebGL context and its worker threads start with the first render
    moved = bench_cores.repin_browser(plan)
    bench_cores.check_pinning(plan, browser_expected=True)
    return moved


def recording_copies(frames: int, fps: float, min_seconds: float = RECORDING_MIN_S) -> int:
    """How many times the results are played back to back so the recording lasts min_seconds."""
    if frames <= 0 or fps <= 0:
        raise ValueError("need frames and a frame rate")
    return max(1, math.ceil(min_seconds * fps / frames))


class RecordingViewer:
    """Chromium drawing a recording of `results` (and cycling `panoramas`, JPEG bytes) on the
    browser cores. The files come from a stdlib HTTP server in a process of its own on the
    browser's cores too: nothing of the viewer's side runs on the pipeline's core."""

    def __init__(self, folder: Path, plan: CorePlan, results: list, fps: float, panoramas: list[bytes],
                 min_seconds: float = RECORDING_MIN_S):
        from panotrack.app.server.view3d.viser_adapter import client_html
        from panotrack.app.server.view3d.scene_view import export_recording

        if not panoramas:
            raise ValueError("need at least one panorama")
        self.folder = Path(folder) / "viewer-alone"
        for sub in ("viser", "pano"):
            (self.folder / sub).mkdir(parents=True, exist_ok=True)
        self.plan = plan
        (self.folder / "viser" / "index.html").write_text(client_html())
        (self.folder / "recording.viser").write_bytes(
            export_recording(list(results) * recording_copies(len(results), fps, min_seconds), None, fps))
        for i, jpg in enumerate(panoramas):
            (self.folder / "pano" / f"{i}.jpg").write_bytes(jpg)
        (self.folder / "index.html").write_text(
            CONTROL_PAGE % {"header": HEADER_PX, "panoramas": len(panoramas), "hz": PANO_HZ})
        cmd = [sys.executable, "-c", STATIC_SERVER, str(self.folder)]
        if plan.pinned:
            cmd = [bench_cores.find_taskset(), "-c", ",".join(map(str, plan.browser)), *cmd]
        self._proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        line = self._proc.stdout.readline().strip()
        if not line.isdigit():
            self.close()
            raise PanotrackError(f"bench: the static file server did not start ({line!r})")
        self.url = f"http://127.0.0.1:{line}/index.html"

    @contextlib.contextmanager
    def playing(self):
        """While inside: the browser draws the recording. Yields a dict that holds, afterwards,
        `updates` (recorded frames the 3D view drew in the window), `animation_fps`, `images`
        (panoramas shown) and `box`."""
        pw, chromium = launch_chromium(self.folder, self.plan)
        stats: dict = {}
        try:
            page = chromium.new_page(viewport=VIEWPORT)
            # the page inlines seconds of recording: its load event is slow on a busy machine
            page.goto(self.url, timeout=120_000)
            wait_for(lambda: page.evaluate(COUNT_DRAWN), 120, "the recording to load")
            pin_rendering_threads(self.plan)
            # software WebGL stalls for seconds a little after the first frames (environment map,
            # shaders): steady means DRAWING_FPS or more in each of the last STEADY_CHECKS seconds
            steady = []
            wait_for(lambda: _steady(steady, page.evaluate(DRAWN_BETWEEN, [0, 0])["recent"]), 120,
                     "the recording to play steadily", step=0.5)
            stats["box"] = page.evaluate(VIEWER_FRAME_BOX)
            images0 = page.evaluate(DRAWN_BETWEEN, [0, 0])["images"]
            t0 = time.time()
            yield stats
            t1 = time.time()
            drawn = page.evaluate(DRAWN_BETWEEN, [1000 * t0, 1000 * t1])
            stats["updates"] = drawn["updates"]
            stats["images"] = drawn["images"] - images0
            stats["animation_fps"] = round(drawn["animationFrames"] / max(t1 - t0, 1e-6), 1)
        finally:
            chromium.close()
            pw.stop()

    def close(self) -> None:
        self._proc.terminate()
        try:
            self._proc.wait(5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._proc.stdout.close()


STATIC_SERVER = """
import functools, http.server, sys
class Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass
httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=sys.argv[1]))
print(httpd.server_address[1], flush=True)
httpd.serve_forever()
"""


def _steady(history: list, fps: int) -> bool:
    history.append(fps >= DRAWING_FPS)
    return len(history) >= STEADY_CHECKS and all(history[-STEADY_CHECKS:])


def wait_for(pred, timeout: float, what: str, step: float = 0.2):
    """The first true value of pred(), polled every `step` s; a PanotrackError after `timeout` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise PanotrackError(f"bench: timed out waiting for {what}")
