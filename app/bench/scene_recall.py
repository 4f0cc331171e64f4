"""Detector recall per distance band on rendered frames with exact ground truth.

Each band (1-2, 2-4, 4-6, 6-8, 8-10, 10-12, 12-15 m) gets `frames` rendered panoramas; each holds PEOPLE_PER_FRAME
people standing at random ranges within the band and random bearings (kept at least
MIN_SEPARATION_DEG apart, so nobody hides anybody; the seam and the tile overlaps are hit by
chance like any other bearing), random statures and looks, indoor and outdoor alternating. The
real pose model runs through the real strategies (pipeline.strategies.make_strategy):

- FULL and TILES on every person;
- ROI with its crop centred on one person per frame (the "target", as the tracker would centre
  it) and sized from that person's neck-to-ankle length (the zoom, pipeline/detection/looks.py),
  no bystander looks: ROI's recall is counted on the targets, next to FULL's and to the paper's
  fixed 576x192 crop's ("roi_fixed") on the same targets.

A person is recalled when a detection's neck lies within max(MIN_TOL_PX, TOL_FRACTION *
(ankle_v - neck_v)) of the true neck (wrapped pixel distance, paper eq. 6), one detection per
person (greedy, nearest first). For recalled people with an ankle, the ground-position error
|(x, y) - (x, y)_true| is kept as well, and the range ratio |(x, y)| / |(x, y)_true|: its median
is the detector's range bias (1.05 = ranges 5 % long: ankles placed too high).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from panotrack.pipeline.config import STRATEGY_NAMES, DetectorConfig
from panotrack.pipeline.scenes.people import Looks
from panotrack.pipeline.scenes.render import PeopleRenderer, PreparedCutOut
from panotrack.pipeline.scenes.script import PersonScript, PersonTruth, RobotPath, Scene, Stand
from panotrack.pipeline.types import Detection
from panotrack.pipeline.wrap import pixel_distance

BANDS = ((1.0, 2.0), (2.0, 4.0), (4.0, 6.0), (6.0, 8.0), (8.0, 10.0), (10.0, 12.0), (12.0, 15.0))
VIEW_BANDS = ((2.0, 4.0), (4.0, 6.0), (6.0, 8.0))  # the per-view study's default bands
# the per-view study: name -> (PersonScript view, posture); every person of a frame drawn so
VIEW_STYLES = {"front": ("front", "standing"), "side": ("side", "standing"), "back": ("back", "standing"),
               "sitting": ("front", "sitting")}
TARGET_KEYS = ("roi", "roi_fixed", "full@target")
PEOPLE_PER_FRAME = 4
MIN_SEPARATION_DEG = 45.0
MIN_TOL_PX = 6.0
TOL_FRACTION = 0.3


def band_scene(band: tuple[float, float], index: int, seed: int, width: int = 1920, height: int = 960,
               view: str = "front") -> Scene:
    """One frame of people standing in the band (a one-frame Scene). `view` (VIEW_STYLES) draws
    every person so; the placements depend only on (band, index, seed), so every view's frame
    `index` has the same people at the same places: the views are compared pairwise."""
    style, posture = VIEW_STYLES[view]
    rng = np.random.default_rng([seed, int(band[0] * 10), index])
    base = rng.uniform(0, 360)
    step = 360.0 / PEOPLE_PER_FRAME
    jitter = (step - MIN_SEPARATION_DEG) / 2
    looks = rng.permutation(5)
    people = []
    for i in range(PEOPLE_PER_FRAME):
        b = math.radians(base + i * step + rng.uniform(-jitter, jitter))
        r = rng.uniform(*band)
        people.append(PersonScript(i + 1, i == 0, float(rng.uniform(1.55, 1.95)), int(looks[i % 5]), Stand(r * math.cos(b), r * math.sin(b)),
                                   view=style, posture=posture))
    env = "indoor" if index % 2 == 0 else "outdoor"
    tag = "" if view == "front" else f"{view}_"
    return Scene(f"recall_{tag}{band[0]:g}_{band[1]:g}_{index}", "recall frame", 1.0, tuple(people), RobotPath(), fps=1.0,
                 width=width, height=height, environment=env, seed=seed * 1000 + index)


def render_band_frame(band: tuple[float, float], index: int, seed: int, prepared: list[PreparedCutOut] | Looks,
                      view: str = "front"):
    """Render frame `index` of a band -> (image BGR, camera, truth of its people). `prepared`:
    the front cut-outs (appearance i -> prepared[i % n]) or every look (Looks.pick)."""
    from panotrack.pipeline.scenes.background import BackgroundRenderer, build_environment

    scene = band_scene(band, index, seed, view=view)
    cam = scene.camera()
    bg, depth = BackgroundRenderer(build_environment(scene), cam).render((0.0, 0.0, 0.0))
    img = bg.copy()
    truth = scene.truth_at(0)
    looks = prepared if isinstance(prepared, Looks) else Looks(front=tuple(prepared))
    PeopleRenderer(cam).draw_all(img, depth, [(looks.pick(p.appearance, p.view, p.facing, p.posture), p) for p in truth])
    return img, cam, truth


def tolerance_px(p: PersonTruth) -> float:
    return max(MIN_TOL_PX, TOL_FRACTION * (p.ankle_px[1] - p.neck_px[1]))


def match(detections: list[Detection], truth: list[PersonTruth], width: int) -> dict[int, Detection]:
    """person id -> its detection (greedy nearest neck first, each detection used once)."""
    pairs = []
    for i, d in enumerate(detections):
        if d.neck is None:
            continue
        for p in truth:
            dist = float(pixel_distance(d.neck, p.neck_px, width))
            if dist <= tolerance_px(p):
                pairs.append((dist, i, p.id))
    out: dict[int, Detection] = {}
    used: set[int] = set()
    for dist, i, pid in sorted(pairs):
        if i in used or pid in out:
            continue
        out[pid] = detections[i]
        used.add(i)
    return out


@dataclass
class BandStats:
    band: tuple[float, float]
    view: str = "front"  # VIEW_STYLES key
    people: int = 0
    targets: int = 0
    hits: dict[str, int] = field(default_factory=dict)  # "full", "tiles": all people; "roi", "full@target": targets
    errors: dict[str, list[float]] = field(default_factory=dict)  # ground position error (m) of recalled people
    range_ratios: dict[str, list[float]] = field(default_factory=dict)  # detected / true range of recalled people

    def recall(self, key: str) -> float:
        n = self.targets if key in TARGET_KEYS else self.people
        return self.hits.get(key, 0) / n if n else float("nan")

    def median_error(self, key: str) -> float:
        e = self.errors.get(key, [])
        return float(np.median(e)) if e else float("nan")

    def median_range_ratio(self, key: str) -> float:
        r = self.range_ratios.get(key, [])
        return float(np.median(r)) if r else float("nan")


@dataclass
class RecallReport:
    bands: list[BandStats]
    detect_ms: dict[str, float]  # mean per frame
    render_ms: float
    frames_per_band: int
    seed: int
    backend: dict = field(default_factory=dict)  # what ran the model (PoseEstimator.describe)
    agreement: dict | None = None  # against onnxruntime fp32 on the same frames (--against-fp32)
    by_view: bool = False  # the per-view study (run_recall(views=...)): rows are (view, band)

    def to_json(self) -> dict:
        keys = ("full", "tiles", "roi", "roi_fixed", "full@target")
        extra = {"backend": self.backend} | ({"agreement_with_onnxruntime_fp32": self.agreement} if self.agreement else {})
        return extra | {
            "frames_per_band": self.frames_per_band,
            "people_per_frame": PEOPLE_PER_FRAME,
            "seed": self.seed,
            "render_ms_per_frame": round(self.render_ms, 1),
            "detect_ms_per_frame": {k: round(v, 1) for k, v in self.detect_ms.items()},
            ("views" if self.by_view else "bands"): [
                ({"view": b.view} if self.by_view else {}) | {
                    "band_m": list(b.band),
                    "people": b.people,
                    "targets": b.targets,
                    "recall": {k: round(b.recall(k), 3) for k in keys},
                    "median_position_error_m": {k: _r(b.median_error(k)) for k in keys},
                    "median_range_ratio": {k: _r(b.median_range_ratio(k)) for k in keys},
                }
                for b in self.bands
            ],
        }

    def table(self) -> str:
        if self.by_view:
            return self.view_table()
        rows = [
            "| distance | people | FULL | TILES | targets | ROI (target) | ROI 576x192 fixed (same targets) | FULL (same targets) "
            "| median pos. error FULL / TILES / ROI | median range ratio FULL / TILES / ROI |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for b in self.bands:
            err = " / ".join(_fmt_m(b.median_error(k)) for k in ("full", "tiles", "roi"))
            ratio = " / ".join(_fmt_ratio(b.median_range_ratio(k)) for k in ("full", "tiles", "roi"))
            rows.append(
                f"| {b.band[0]:g}-{b.band[1]:g} m | {b.people} | {_pct(b.recall('full'))} | {_pct(b.recall('tiles'))} | "
                f"{b.targets} | {_pct(b.recall('roi'))} | {_pct(b.recall('roi_fixed'))} | {_pct(b.recall('full@target'))} | {err} | {ratio} |"
            )
        return "\n".join(rows)

    def view_table(self) -> str:
        rows = ["| view | distance | people | FULL | TILES | ROI (target) | median pos. error FULL / TILES / ROI |",
                "|---|---|---|---|---|---|---|"]
        for b in self.bands:
            err = " / ".join(_fmt_m(b.median_error(k)) for k in ("full", "tiles", "roi"))
            rows.append(f"| {b.view} | {b.band[0]:g}-{b.band[1]:g} m | {b.people} | {_pct(b.recall('full'))} | "
                        f"{_pct(b.recall('tiles'))} | {_pct(b.recall('roi'))} ({b.targets}) | {err} |")
        return "\n".join(rows)


def _r(x: float):
    return None if not math.isfinite(x) else round(x, 3)


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100 * x:.0f}%"


def _fmt_ratio(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3f}"


def _fmt_m(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2f} m"


def _body_centre(p: PersonTruth) -> tuple[float, float]:
    """Where the tracker would centre ROI: between the neck and the ankles, a little up."""
    return (p.neck_px[0], p.neck_px[1] + 0.4 * (p.ankle_px[1] - p.neck_px[1]))


def _extent(p: PersonTruth) -> float:
    """Neck-to-ankle length in pixels (what the tracker predicts and the ROI zoom uses)."""
    return float(p.ankle_px[1] - p.neck_px[1])


def run_recall(
    frames_per_band: int = 8,
    seed: int = 0,
    model_path=None,
    cutouts=None,
    bands=BANDS,
    progress=None,
    detector=None,
    against_reference: bool = False,
    views: tuple[str, ...] | None = None,
) -> RecallReport:
    """Render the band frames and run FULL, TILES and ROI on them (the real model). With
    `against_reference`, onnxruntime fp32 runs the same strategies on the same frames too and the
    report carries the agreement of the detector's boxes and keypoints with it
    (backend_choice.agreement: paired detections, median box corner and keypoint differences).
    With `views` (VIEW_STYLES keys), every band is measured once per view, all people of a frame
    drawn in that view (band_scene), and the report's rows are (view, band)."""
    from panotrack.pipeline.detection.pose import PoseEstimator
    from panotrack.pipeline.detection.strategies import make_strategy
    from panotrack.pipeline.scenes.people import scene_looks


    detector = detector or DetectorConfig()
    estimator = PoseEstimator(model_path, detector)
    roi_cfg = replace(detector, roi_looks=0, roi_budget_ms=0.0)  # the target's crop alone
    strategies = {name: make_strategy(name, estimator, roi_cfg if name == "roi" else detector) for name in STRATEGY_NAMES}
    strategies["roi_fixed"] = make_strategy("roi", estimator, replace(roi_cfg, roi_zoom_ref_px=0.0))
    reference = None
    if against_reference:
        ref_cfg = replace(detector, backend="onnxruntime", precision="fp32")
        ref_est = PoseEstimator(model_path, ref_cfg)
        ref_roi = replace(ref_cfg, roi_looks=0, roi_budget_ms=0.0)
        reference = {name: make_strategy(name, ref_est, ref_roi if name == "roi" else ref_cfg) for name in STRATEGY_NAMES}
    outputs: list = []
    ref_outputs: list = []
    by_view = views is not None
    views = tuple(views) if by_view else ("front",)
    if cutouts is not None:
        looks = cutouts if isinstance(cutouts, Looks) else Looks(front=tuple(cutouts))
    else:
        looks = scene_looks(model_path=model_path, views=any(v in ("side", "back") for v in views))
    prepared = looks.map(PreparedCutOut.of)
    jobs = [(v, tuple(b)) for v in views for b in bands]
    stats = [BandStats(band, view) for view, band in jobs]
    detect_ms = {k: 0.0 for k in strategies}
    render_s, n_frames = 0.0, 0
    for bi, (view, band) in enumerate(jobs):
        for k in range(frames_per_band):
            t0 = time.perf_counter()
            img, cam, truth = render_band_frame(band, k, seed, prepared, view)
            render_s += time.perf_counter() - t0
            n_frames += 1
            st = stats[bi]
            st.people += len(truth)
            target = next(p for p in truth if p.is_target)
            st.targets += 1
            for name, strat in strategies.items():
                strat.reset()
                if name in ("roi", "roi_fixed"):
                    strat.set_target(_body_centre(target), _extent(target))
                t1 = time.perf_counter()
                result = strat.detect(img, cam)
                detect_ms[name] += (time.perf_counter() - t1) * 1000.0
                if reference is not None and name in reference:
                    ref = reference[name]
                    ref.reset()
                    if name == "roi":
                        ref.set_target(_body_centre(target), _extent(target))
                    outputs.append(result.detections)
                    ref_outputs.append(ref.detect(img, cam).detections)
                found = match(result.detections, truth, cam.width)
                keys = [name] + (["full@target"] if name == "full" else [])
                for key in keys:
                    people = [target] if key in TARGET_KEYS else truth
                    for p in people:
                        d = found.get(p.id)
                        if d is None:
                            continue
                        st.hits[key] = st.hits.get(key, 0) + 1
                        if d.x is not None:
                            st.errors.setdefault(key, []).append(math.hypot(d.x - p.x, d.y - p.y))
                            st.range_ratios.setdefault(key, []).append(math.hypot(d.x, d.y) / math.hypot(p.x, p.y))
            if progress is not None:
                progress(n_frames, len(jobs) * frames_per_band)
    report = RecallReport(stats, {k: v / max(1, n_frames) for k, v in detect_ms.items()}, 1000.0 * render_s / max(1, n_frames), frames_per_band, seed,
                          by_view=by_view)
    report.backend = estimator.describe()
    if reference is not None:
        from panotrack.pipeline.detection.backend_choice import agreement

        report.agreement = agreement(ref_outputs, outputs, cam.width).to_json()
    return report
