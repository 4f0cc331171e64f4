"""The README's screenshots, taken from the running app so they stay current:

    .venv/bin/python scripts/screenshots.py        # writes docs/img/live_view.png, docs/img/panel.png

The live view: the default scene tracked with TILES (the real pose model), paused at frame 60, one
person selected (the inspector with its history plots), the legend open, the 3D view with the
tracks' 2σ ellipses. The panel: the same video, two keyframes of the target (frames 30 and 60) accepted from
the tracker's proposals, shown halfway between them (the ghost) with the legend. The PNGs are
reduced to a 256-colour palette to stay small.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from panotrack.app.bench.local_server import serve_in_thread  # noqa: E402
from panotrack.app.bench.viewer import CHROMIUM, CHROMIUM_ARGS  # noqa: E402
from panotrack.app.server.main import create_app  # noqa: E402
from panotrack.app.server.settings import Settings  # noqa: E402
from panotrack.pipeline.scenes.cache import ensure_scene  # noqa: E402

OUT = ROOT / "docs" / "img"
VIEWPORT = {"width": 1400, "height": 860}
SHOWN_FRAME = 60


def small_png(src: Path, dst: Path) -> None:
    from PIL import Image

    Image.open(src).convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(dst, optimize=True)


def live_view(browser, base: str, tmp: Path) -> None:
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(base + "/")
    page.wait_for_function(f"window.__panotrack.info && window.__panotrack.info.frame >= {SHOWN_FRAME}", timeout=120_000)
    page.keyboard.press(" ")
    page.evaluate(f"""fetch(`/api/sessions/${{window.__panotrack.session}}/control`, {{method: 'POST',
        headers: {{'Content-Type': 'application/json'}}, body: JSON.stringify({{action: 'seek', value: {SHOWN_FRAME}}})}})""")
    page.wait_for_function(f"window.__panotrack.imgFrame === {SHOWN_FRAME} && !window.__panotrack.info.playing", timeout=30_000)
    page.keyboard.press("Tab")  # the first person: the inspector
    page.wait_for_function("window.__panotrack.history && window.__panotrack.history.frames.length > 10", timeout=10_000)
    if not page.locator("#legend").is_visible():
        page.keyboard.press("l")
    time.sleep(8)  # software WebGL draws the 3D view in a few seconds
    page.screenshot(path=str(tmp / "live.png"))
    small_png(tmp / "live.png", OUT / "live_view.png")
    page.close()


def panel(browser, base: str, video: str, tmp: Path) -> None:
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(f"{base}/annotate.html?video={video}&frame=30")
    page.wait_for_function("window.panel && window.panel.ready && window.panel.state.imgFrame === 30", timeout=30_000)
    page.locator("#canvas").focus()
    for frame in (30, SHOWN_FRAME):  # proposals from the live session: the frames it has tracked
        page.evaluate(f"window.panel.goFrame({frame})")
        page.wait_for_function(f"window.panel.state.imgFrame === {frame}")
        page.keyboard.press("p")
        page.wait_for_function("window.panel.state.proposals && window.panel.state.proposals.length")
        page.keyboard.press("Enter")
        page.evaluate("window.panel.idle()")
    page.evaluate("window.panel.goFrame(45)")
    page.wait_for_function("window.panel.state.imgFrame === 45 && window.panel.state.ghost")
    if not page.locator("#legend").is_visible():
        page.keyboard.press("l")
    time.sleep(1)
    page.screenshot(path=str(tmp / "panel.png"))
    small_png(tmp / "panel.png", OUT / "panel.png")
    page.close()


def main() -> int:
    from playwright.sync_api import sync_playwright

    video, _ = ensure_scene("indoor_demo")
    OUT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        settings = Settings(data_dirs=(Path(video).parent,), annotations_dir=tmp / "annotations", source=str(video),
                            default_strategy="tiles")
        with serve_in_thread(create_app(settings)) as base, sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            try:
                live_view(browser, base, tmp)
                panel(browser, base, Path(video).name, tmp)
            finally:
                browser.close()
    for name in ("live_view.png", "panel.png"):
        print(f"wrote {OUT / name} ({(OUT / name).stat().st_size // 1024} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
