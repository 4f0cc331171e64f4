"""Where ROI looks besides its target: bystanders' predicted positions and a scan of the horizon.

ROI (paper, section 3.3) analyses the frame at 640x320 and one full-resolution crop on the
target; everyone else beyond ~2.5 m is too small there. Each frame ROI may add `looks` more
crops of the same model input (one batch with the target's crop), chosen here:

- a **track look**: a crop centred on a tracked bystander's predicted body centre, sized from
  its predicted neck-to-ankle length like the target's (`zoom_factor`);
- a **scan look**: one of the `roi_scan_count` native-resolution strips round the horizon (rows
  centred at `roi_scan_centre` x H, people from ~2.5 m) or of the `roi_far_scan_count` narrower
  strips magnified `roi_far_scan_zoom` times (people beyond ~8 m): where people appear who are
  not tracked yet.

Choice: every candidate has a staleness s (frames since anything analysed its position) and a
period p (`roi_track_period` for confirmed tracks, `roi_tentative_period` for tentative ones,
so that a newly found person is confirmed quickly, `roi_scan_period` / `roi_far_scan_period` for
strips); the candidate with the largest
s / p is taken, everything its crop covers counts as looked at, and so on for `looks` crops.
Tracks that FULL sees (predicted neck-to-ankle length >= `full_reach_px`) or that lie inside the
target's crop are looked at already. Pure bookkeeping: no pixels, no model.

`looked_at` says, for the tracker, which predicted positions a frame's detection analysed, so
a person the detector did not look at is not counted as missed there (the UKF predicts them
between looks).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import DetectorConfig, pixel_scale
from ..types import Box, Pixel


@dataclass(frozen=True)
class LookHint:
    """A tracked bystander as the tracker predicts it for the next frame."""

    id: int
    centre: Pixel  # body centre (between neck and ankles), frame pixels
    extent_px: float  # predicted neck-to-ankle length in pixels (ankle_v - neck_v)
    confirmed: bool = True  # a tentative track is looked at more often (roi_tentative_period)


def zoom_factor(extent_px: float | None, width: int, config: DetectorConfig) -> float:
    """Magnification of a crop around a person whose neck-to-ankle length is `extent_px`:

        z = clip(roi_zoom_ref_px * s / extent_px, roi_zoom_min, roi_zoom_max),  s = W / 1920

    so the crop is roi_size / z (the paper's 576x192 for a person roi_zoom_ref_px long, smaller
    and magnified to the model input beyond, larger and shrunk nearer) -- but z = 1 for anyone at
    least roi_zoom_from_px * s long: the crop is magnified only where the native one starts to
    lose people (docs/detection.md). 1 when the zoom is off (roi_zoom_ref_px = 0) or the extent
    is unknown."""
    if config.roi_zoom_ref_px <= 0 or extent_px is None or not math.isfinite(extent_px) or extent_px <= 0:
        return 1.0
    if config.roi_zoom_from_px > 0 and extent_px >= config.roi_zoom_from_px * pixel_scale(width):
        return 1.0
    z = config.roi_zoom_ref_px * pixel_scale(width) / float(extent_px)
    return float(min(max(z, config.roi_zoom_min), config.roi_zoom_max))


def crop_size(config: DetectorConfig, zoom: float, width: int, height: int) -> tuple[int, int]:
    """roi_size / zoom (aspect kept), at most the frame (height) and W (width), at least 32 px."""
    w0, h0 = config.roi_size
    h = int(round(min(max(h0 / zoom, 32), height)))
    w = int(round(min(max(h * w0 / h0, 32), width)))
    return w, h


def scan_regions(width: int, height: int, config: DetectorConfig) -> list[Box]:
    """The scan strips: roi_size crops at native resolution, centres spaced W / n round the
    horizon from column 0 (n = config.roi_scan_count; with 4 strips of 576 at W = 1920
    neighbours share 96 columns), rows centred at roi_scan_centre x H (clamped into the frame)."""
    w, h = min(config.roi_size[0], width), min(config.roi_size[1], height)
    return _ring(config.roi_scan_count, w, h, config.roi_scan_centre, width, height)


def far_scan_regions(width: int, height: int, config: DetectorConfig) -> list[Box]:
    """The far scan strips: roi_size / roi_far_scan_zoom crops (magnified to the model input),
    centres spaced W / n from column 0 (n = config.roi_far_scan_count; 8 strips of 288 at
    W = 1920, zoom 2, share 48 columns), rows centred at roi_far_scan_centre x H: the band where
    people beyond ~8 m stand, whom the native strips find less and less often."""
    n = config.roi_far_scan_count
    if n <= 0:
        return []
    w, h = crop_size(config, config.roi_far_scan_zoom, width, height)
    return _ring(n, w, h, config.roi_far_scan_centre, width, height)


def _ring(n: int, w: int, h: int, centre: float, width: int, height: int) -> list[Box]:
    """n w x h boxes round the horizon, centres at columns i * W / n (the first straddles the
    seam), rows centred at centre x H and clamped into the frame."""
    v0 = int(min(max(round(centre * height - h / 2), 0), height - h))
    return [(float(u0), float(v0), float(u0 + w), float(v0 + h))
            for u0 in (int(round(i * width / n - w / 2)) for i in range(n))]


def inside(box: Box, u: float, v: float, width: int) -> bool:
    """Is pixel (u, v) in `box` (whose columns may wrap the seam)?"""
    u0, v0, u1, v1 = box
    if not (v0 <= v <= v1):
        return False
    return (float(u) - u0) % width <= (u1 - u0)


def looked_at(z: np.ndarray, regions: list[Box], width: int, full_reach_px: float | None) -> np.ndarray:
    """Per predicted measurement row [neck_u, neck_v, ankle_u, ankle_v]: did this frame's
    detection look there? Yes when FULL could see that person (ankle_v - neck_v >=
    full_reach_px) or when both its neck and its ankle lie inside one analysed region.
    full_reach_px None: the detector analysed everything (FULL, TILES)."""
    z = np.asarray(z, dtype=float).reshape(-1, 4)
    if full_reach_px is None:
        return np.ones(len(z), dtype=bool)
    out = (z[:, 3] - z[:, 1]) >= full_reach_px
    for i, row in enumerate(z):
        if out[i] or not np.isfinite(row).all():
            continue
        out[i] = any(inside(r, row[0], row[1], width) and inside(r, row[2], row[3], width) for r in regions)
    return out


@dataclass(frozen=True)
class Look:
    """One extra crop: where (box, frame pixels, u0 may be negative) and why."""

    box: Box
    source: str  # "look<id>" for a track look, "scan<i>" for a scan strip


class LookScheduler:
    """Chooses ROI's extra crops frame by frame (the policy in the module docstring)."""

    def __init__(self, config: DetectorConfig):
        self.config = config
        self.frame = 0
        self.track_seen: dict[int, int] = {}  # track id -> last frame something looked at it
        self.scan_seen: dict[int, int] = {}  # strip index (near strips, then far) -> last frame analysed

    def reset(self) -> None:
        self.frame = 0
        self.track_seen.clear()
        self.scan_seen.clear()

    def choose(self, hints: list[LookHint], target_box: Box | None, looks: int, width: int, height: int) -> list[Look]:
        """`looks` crops for this frame (fewer when nothing needs one)."""
        cfg = self.config
        self.frame += 1
        f = self.frame
        reach = cfg.roi_full_reach_px * pixel_scale(width)
        live = {h.id: h for h in hints}
        for tid in [k for k in self.track_seen if k not in live]:
            del self.track_seen[tid]
        for h in hints:
            self.track_seen.setdefault(h.id, f - 1)  # new tracks: due now
            if h.extent_px >= reach or (target_box is not None and inside(target_box, *h.centre, width)):
                self.track_seen[h.id] = f
        near = scan_regions(width, height, cfg) if cfg.roi_scan_count > 0 else []
        strips = near + far_scan_regions(width, height, cfg)
        periods = [cfg.roi_scan_period] * len(near) + [cfg.roi_far_scan_period] * (len(strips) - len(near))
        for i in range(len(strips)):
            self.scan_seen.setdefault(i, f - 1 - i)  # first frames: strips in order
        chosen: list[Look] = []
        for _ in range(max(0, int(looks))):
            best, best_p = None, 0.0
            for h in hints:
                period = cfg.roi_track_period if h.confirmed else cfg.roi_tentative_period
                p = (f - self.track_seen[h.id]) / max(period, 1)
                if p > best_p:
                    best, best_p = ("track", h), p
            for i in range(len(strips)):
                p = (f - self.scan_seen[i]) / max(periods[i], 1)
                if p > best_p:
                    best, best_p = ("scan", i), p
            if best is None:
                break
            kind, what = best
            if kind == "track":
                z = zoom_factor(what.extent_px, width, cfg)
                w, h = crop_size(cfg, z, width, height)
                u0 = int(round(what.centre[0] - w / 2))
                v0 = int(min(max(round(what.centre[1] - h / 2), 0), height - h))
                look = Look((float(u0), float(v0), float(u0 + w), float(v0 + h)), f"look{what.id}")
            else:
                look = Look(strips[what], f"scan{what}")
                self.scan_seen[what] = f
            chosen.append(look)
            for hh in hints:
                if inside(look.box, *hh.centre, width):
                    self.track_seen[hh.id] = f
        return chosen


class LookBudget:
    """How many looks fit a per-frame time budget (ms, the whole pipeline's frame).

    From each frame's measurements: c = EMA of the crop batch's ms per crop, b = EMA of
    (frame ms - looks x c), the cost of everything else; next frame gets
    clip(floor((budget - b) / c), 0, max_looks) looks. Frames/s then stays near 1000 / budget
    while the machine's speed changes (a looks count, not a fixed schedule, absorbs it)."""

    def __init__(self, budget_ms: float, max_looks: int, start: int, alpha: float = 0.1):
        self.budget_ms = float(budget_ms)
        self.max_looks = int(max_looks)
        self.alpha = float(alpha)
        self.looks = int(min(max(start, 0), self.max_looks))
        self.per_crop: float | None = None
        self.base: float | None = None

    def _ema(self, old: float | None, new: float) -> float:
        return new if old is None else old + self.alpha * (new - old)

    def observe(self, frame_ms: float, looks: int, crops_ms: float, crops: int) -> int:
        """One frame done -> the looks for the next."""
        if crops > 0 and math.isfinite(crops_ms) and crops_ms > 0:
            self.per_crop = self._ema(self.per_crop, crops_ms / crops)
        if self.per_crop is None or not math.isfinite(frame_ms):
            return self.looks
        self.base = self._ema(self.base, frame_ms - looks * self.per_crop)
        fit = math.floor((self.budget_ms - self.base) / self.per_crop) if self.per_crop > 0 else self.max_looks
        self.looks = int(min(max(fit, 0), self.max_looks))
        return self.looks
