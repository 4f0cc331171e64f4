"""Annotation throughput: what it takes to annotate a video's target in the panel to the paper's
protocol (neck and both ankles every `every` frames, then interpolation), by three workflows,
driven through Playwright with every key press, click and drag counted (`panotrack bench-annotate`).

    manual     go to each keyframe (V), click neck, left ankle, right ankle; then I
    prefill    go to each keyframe (V), P, (G to the target's proposal), Enter; drag what is off; then I
               -- the tools the panel had before issue 15
    assisted   P, (G), Shift+Enter: the tracker's target track accepted every `every` frames at once
               (again where the tracker lost it); review by playing the video (space, at 2x), then
               Home and ] from keyframe to keyframe to those that are off, and drag; then I

The annotator is an oracle: it knows the exact pixels (the rendered scene's ground truth) and
drags a joint only when the accepted one is more than `fix_px` (at 1920 px wide; FIX_PX by
default) away from them.
Seconds are given twice: the scripted run's wall time (the machine, not a person), and a
keystroke-level-model estimate of a person's time (Card, Moran & Newell: K 0.28 s per key, P 1.1 s
to point + B 0.2 s per click, a drag two of those, M 1.35 s to decide at each keyframe visited or
fixed, plus the review playback's own duration). That is an estimate, not a user study.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from panotrack.pipeline.io.annotations import AnnotationSet

WORKFLOWS = ("manual", "prefill", "assisted")
KLM_S = {"key": 0.28, "click": 1.1 + 0.2, "drag": 2 * (1.1 + 0.2), "decide": 1.35}
FIX_PX = 6.0  # a joint this far off (at 1920 px wide) is dragged to where it belongs
REVIEW_SPEED = 2.0


@dataclass
class Tally:
    workflow: str
    keys: int = 0
    clicks: int = 0
    drags: int = 0
    decisions: int = 0
    review_s: float = 0.0  # the review playback's duration in video time / speed (a person watches it)
    wall_s: float = 0.0
    keyframes: int = 0
    annotated_frames: int = 0
    joint_error_px: float | None = None  # mean distance of the saved keyframes' joints to the truth
    extra: dict = field(default_factory=dict)

    @property
    def klm_s(self) -> float:
        return (self.keys * KLM_S["key"] + self.clicks * KLM_S["click"] + self.drags * KLM_S["drag"]
                + self.decisions * KLM_S["decide"] + self.review_s)

    def to_json(self) -> dict:
        d = asdict(self)
        d["klm_s"] = round(self.klm_s, 1)
        d["wall_s"] = round(self.wall_s, 1)
        d["actions"] = self.keys + self.clicks + self.drags
        return d


class PanelUser:
    """Drives the panel (web_static/annotate.html) like a person, counting every action."""

    def __init__(self, page, tally: Tally, width: int):
        self.page, self.tally, self.width = page, tally, width

    def key(self, k: str) -> None:
        self.page.keyboard.press(k)
        self.tally.keys += 1

    def state(self, expr: str):
        return self.page.evaluate(f"window.panel.state.{expr}")

    def wait(self, cond: str, timeout: float = 20000) -> None:
        self.page.wait_for_function(cond, timeout=timeout)

    def screen(self, u: float, v: float) -> tuple[float, float]:
        """Viewport pixel of image point (u, v), on the copy of the tiling that is on the canvas."""
        box = self.page.locator("#canvas").bounding_box()
        for k in (0, -1, 1):
            p = self.page.evaluate(f"window.panel.toScreen({u}, {v}, {k})")
            if 0 <= p["x"] < box["width"]:
                return box["x"] + p["x"], box["y"] + p["y"]
        raise AssertionError(f"image point ({u}, {v}) is not on the canvas")

    def click(self, u: float, v: float) -> None:
        self.page.mouse.click(*self.screen(u, v))
        self.tally.clicks += 1

    def drag(self, src, dst) -> None:
        x0, y0 = self.screen(*src)
        x1, y1 = self.screen(*dst)
        self.page.mouse.move(x0, y0)
        self.page.mouse.down()
        self.page.mouse.move(x1, y1, steps=4)
        self.page.mouse.up()
        self.tally.drags += 1

    def go(self, frame: int, step: int) -> None:
        """To `frame` with V / C presses (frames here are multiples of the step)."""
        cur = self.state("frame")
        n = (frame - cur) // step
        for _ in range(abs(n)):
            self.key("v" if n > 0 else "c")
        self.wait(f"window.panel.state.frame === {frame} && window.panel.state.imgFrame === {frame}")

    def show_proposals(self, truth_neck) -> bool:
        """P, then G until the proposal nearest the target's true neck is highlighted."""
        self.key("p")
        self.wait("window.panel.state.proposals !== null")
        props = self.state("proposals")
        if not props:
            return False
        d = [_px_dist(p["keypoints"][:2], truth_neck, self.width) for p in props]
        best = int(np.argmin(d))
        while self.state("propIndex") != best:
            self.key("g")
        return True

    def fix(self, frame: int, track: int, truth: np.ndarray, tol: float) -> int:
        """Drag every joint of `track` in `frame` that is more than tol px off; returns how many."""
        ann = self.page.evaluate(f"window.panel.state.doc.annotations.find(a => a.image_id === {frame} && a.track_id === {track})")
        n = 0
        for j in range(3):
            got = ann["keypoints"][3 * j: 3 * j + 2]
            if _px_dist(got, truth[j, :2], self.width) > tol:
                self.drag(got, truth[j, :2])
                n += 1
        return n

    def place(self, truth: np.ndarray) -> None:
        for j in range(3):
            self.click(*truth[j, :2])


def _px_dist(a, b, width: float) -> float:
    du = abs(float(a[0]) - float(b[0])) % width
    return math.hypot(min(du, width - du), float(a[1]) - float(b[1]))


def truth_of(truth: AnnotationSet) -> dict[int, np.ndarray]:
    """frame -> (3, 3) true keypoints of the target (neck, left ankle, right ankle)."""
    return {a.image_id: np.asarray(a.keypoints, float) for a in truth.annotations
            if a.track_id == truth.target_track_id and not a.out_of_view}


def run_workflow(page, base: str, video: str, workflow: str, truth: dict[int, np.ndarray], frames: int, every: int,
                 width: int, fps: float, fix_px: float = FIX_PX) -> Tally:
    """One workflow on a fresh annotation file (the caller removes the old one)."""
    tally = Tally(workflow)
    user = PanelUser(page, tally, width)
    tol = fix_px * width / 1920.0
    slots = [f for f in range(0, frames, every) if f in truth]
    page.goto(f"{base}/annotate.html?video={video}&frame={slots[0]}")
    page.wait_for_function(f"window.panel && window.panel.ready && window.panel.state.imgFrame === {slots[0]}", timeout=30000)
    page.evaluate(f"""() => {{ const s = document.getElementById('step-input'); s.value = {every};
        s.dispatchEvent(new Event('change')); document.getElementById('canvas').focus(); }}""")
    t0 = time.perf_counter()
    track = user.state("track")
    if workflow in ("manual", "prefill"):
        for i, f in enumerate(slots):
            if i:
                user.go(f, every)
            tally.decisions += 1
            if workflow == "prefill" and user.show_proposals(truth[f][0, :2]):
                user.key("Enter")
                user.wait(f"window.panel.state.doc.annotations.some(a => a.image_id === {f})")
                user.fix(f, track, truth[f], tol)
            else:
                user.place(truth[f])
    else:
        while True:
            have = set(page.evaluate(f"window.panel.state.doc.annotations.filter(a => a.track_id === {track}).map(a => a.image_id)"))
            todo = [f for f in slots if f not in have]
            if not todo:
                break
            f = todo[0]
            if user.state("frame") != f:
                user.go(f, every)
            tally.decisions += 1
            if user.show_proposals(truth[f][0, :2]):
                user.key("Shift+Enter")
                user.wait(f"window.panel.state.doc.annotations.some(a => a.image_id === {f})")
            else:
                user.place(truth[f])
        page.evaluate("window.panel.idle()")
        # review: play the video at REVIEW_SPEED from the first keyframe, then fix what was off
        page.select_option("#play-speed", f"{REVIEW_SPEED:g}")
        page.locator("#canvas").focus()
        user.key("Home")
        user.wait("window.panel.state.frame === 0")
        user.key(" ")
        user.wait("window.panel.state.playing")
        user.wait("!window.panel.state.playing", timeout=600000)
        tally.review_s = frames / (fps * REVIEW_SPEED)
        user.key("Home")
        user.wait("window.panel.state.frame === 0")
        for f in slots:
            ann = page.evaluate(f"window.panel.state.doc.annotations.find(a => a.image_id === {f} && a.track_id === {track})")
            off = [j for j in range(3) if _px_dist(ann["keypoints"][3 * j: 3 * j + 2], truth[f][j, :2], width) > tol]
            if off:
                while user.state("frame") < f:  # ] : the next keyframe of this person
                    user.key("]")
                    user.wait(f"window.panel.state.imgFrame === window.panel.state.frame")
                tally.decisions += 1
                user.fix(f, track, truth[f], tol)
    page.evaluate("window.panel.idle()")
    user.key("i")
    user.wait(f"window.panel.state.doc.annotations.filter(a => a.track_id === {track}).length > {len(slots)}")
    page.evaluate("window.panel.idle()")
    tally.wall_s = time.perf_counter() - t0
    doc = page.evaluate("window.panel.state.doc.annotations")
    mine = [a for a in doc if a["track_id"] == track]
    keys = [a for a in mine if a["keyframe"]]
    tally.keyframes, tally.annotated_frames = len(keys), len(mine)
    errs = [_px_dist(a["keypoints"][3 * j: 3 * j + 2], truth[a["image_id"]][j, :2], width)
            for a in keys for j in range(3) if a["image_id"] in truth]
    tally.joint_error_px = round(float(np.mean(errs)), 2) if errs else None
    return tally


def measure(browser, base: str, video: str, truth: AnnotationSet, frames: int, every: int, width: int, fps: float,
            reset, workflows=WORKFLOWS, fix_px: float = FIX_PX) -> list[Tally]:
    """Every workflow in turn on a fresh annotation file; `reset()` removes the previous one."""
    gt = truth_of(truth)
    out = []
    for wf in workflows:
        reset()
        ctx = browser.new_context(viewport={"width": 1400, "height": 860})
        page = ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        try:
            tally = run_workflow(page, base, video, wf, gt, frames, every, width, fps, fix_px)
        finally:
            ctx.close()
        if errors:
            raise RuntimeError(f"{wf}: JavaScript errors in the panel: {errors}")
        out.append(tally)
    return out


def bench_annotate(video, truth_path, tracks_path, every: int, out_dir, frames: int | None = None,
                   fix_px: float = FIX_PX) -> dict:
    """The three workflows on `video` (its target's truth in `truth_path`, the tracker's output in
    `tracks_path`) in the panel of a server of our own, in headless Chromium."""
    import shutil
    from pathlib import Path

    from playwright.sync_api import sync_playwright

    from ..server.main import create_app
    from ..server.settings import Settings
    from .local_server import serve_in_thread
    from .viewer import CHROMIUM, CHROMIUM_ARGS
    from panotrack.pipeline.io.annotations import load_annotations
    from panotrack.pipeline.io.sources import open_source

    video, out_dir = Path(video), Path(out_dir)
    ann_dir = out_dir / "annotations"
    ann_dir.mkdir(parents=True, exist_ok=True)
    shutil.copy(tracks_path, ann_dir / f"{video.stem}.tracks.jsonl")
    truth = load_annotations(truth_path)
    with open_source(video) as src:
        n, fps = src.frame_count, float(src.fps or 30.0)
    frames = min(n, frames) if frames else n
    width = next(iter(truth.images.values())).width
    settings = Settings(data_dirs=(video.parent,), annotations_dir=ann_dir, open_default_session=False, enable_viser=False)
    doc = ann_dir / f"{video.stem}.json"

    def reset() -> None:
        doc.unlink(missing_ok=True)

    with serve_in_thread(create_app(settings)) as base, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            tallies = measure(browser, base, video.name, truth, frames, every, width, fps, reset, fix_px=fix_px)
        finally:
            browser.close()
    reset()
    return {"video": video.name, "frames": frames, "every": every, "fps": fps, "width": width,
            "klm_s_per": KLM_S, "fix_px_at_1920": fix_px, "review_speed": REVIEW_SPEED,
            "workflows": [t.to_json() for t in tallies]}
