"""Detection strategies: which parts of a panorama the pose model sees, at which size.

One interface: `detect(frame_bgr, camera) -> DetectionResult`, then optionally
`set_target(pixel)` (only ROI uses it; the others ignore it). Each frame costs one
`session.run` per distinct input size: FULL one, TILES one (three tiles in one batch), ROI one on
the first frame and two afterwards (640x320 and 576x192 cannot share a batch).

- FULL  (paper's baseline): the whole frame letterboxed to config.full_size (640x320).
- TILES: the band of rows config.tile_band, cut into config.tile_count equal tiles of width
  W/n + overlap at full resolution (overlap = 150 px at W = 1920, in proportion otherwise);
  tile i starts at column i*W/n - overlap/2, so tile 0 crosses the seam and is cut with wrap:
  every pair of neighbours (the last and the first included) shares `overlap` columns, and a
  person no wider than that lies whole in one tile.
- ROI:   FULL plus a roi_size crop at full resolution centred on the target (wrapping across the
  seam). First frame: FULL only, and the first (best) person becomes the target.

Skeletons from tiles and crops are shifted back into the frame and taken modulo W; a copy cut
by a crop's border that another crop sees whole is dropped (merge.drop_cut_copies; set
config.cut_copy_strip_px = 0 for the paper's behaviour), then duplicates are merged with the
paper's score (merge.merge_duplicates). Boxes keep u0 in [0, W) and may end past W.
"""
from __future__ import annotations

import time

import numpy as np

from ..camera import EquirectCamera
from ..config import STRATEGY_NAMES, DetectorConfig, pixel_scale
from ..errors import InputError
from ..types import Box, Detection, DetectionResult, Pixel, Skeleton
from ..wrap import crop_wrap, normalize_box, pixel_distance
from .describe import describe_all
from .looks import LookHint, LookScheduler, crop_size, zoom_factor
from .merge import drop_cut_copies, merge_duplicates
from .pose import LetterboxedBatch, PoseEstimator, check_image

# Tile model input when config.tile_input_size is None: chosen by measured recall and speed,
# see docs/detection.md (`panotrack bench-detect --tile-sizes`). 800x480 is the tiles' native
# scale (790x480 -> 1.0): the only size that finds people 6-8 m away (75 % against 6 % at
# 576x352, `scene-recall`), at 1.4x the model time; affordable since the OpenVINO backend.
DEFAULT_TILE_INPUT = (800, 480)


def shift_skeletons(skeletons: list[Skeleton], du, dv, width: float, height: float, source) -> list[Skeleton]:
    """Skeletons found in a crop whose top-left is (du, dv) in the frame -> frame pixels: u mod W,
    v clamped into [0, H]; each box shifted, its u0 taken into [0, W) (normalize_box). One array
    computation; du, dv and source either one for all or one per skeleton (the crops of one batch)."""
    if not skeletons:
        return []
    n = len(skeletons)
    du = np.full((n, 1), du, dtype=float) if np.isscalar(du) else np.asarray(du, dtype=float).reshape(n, 1)
    dv = np.full((n, 1), dv, dtype=float) if np.isscalar(dv) else np.asarray(dv, dtype=float).reshape(n, 1)
    sources = [source] * n if isinstance(source, str) else list(source)
    kp = np.array([s.keypoints for s in skeletons])  # a copy: the skeletons keep theirs
    kp[..., 0] = np.mod(kp[..., 0] + du, width)
    kp[..., 1] = np.clip(kp[..., 1] + dv, 0.0, height)
    b = np.array([s.box for s in skeletons], dtype=float) + np.concatenate([du, dv, du, dv], axis=1)
    span = b[:, 2] - b[:, 0]  # normalize_box: u0 into [0, W), the width kept
    b[:, 0] = np.mod(b[:, 0], width)
    b[:, 2] = b[:, 0] + span
    return [Skeleton(k, tuple(box), s.score, src) for k, box, s, src in zip(kp, b.tolist(), skeletons, sources)]


def tile_regions(width: int, height: int, config: DetectorConfig) -> list[Box]:
    """TILES boxes (u0, v0, u1, v1) in frame pixels; u0 may be negative (the tile wraps)."""
    n = config.tile_count
    v0 = int(round(height * config.tile_band[0]))
    v1 = int(round(height * config.tile_band[1]))
    overlap = config.tile_overlap_px * pixel_scale(width)
    tw = int(round(width / n + overlap))
    starts = [int(round(i * width / n - overlap / 2)) for i in range(n)]
    return [(float(u), float(v0), float(u + tw), float(v1)) for u in starts]


def roi_region(centre: Pixel, width: int, height: int, size: tuple[int, int]) -> Box:
    """The ROI crop around `centre`: columns wrap, rows are shifted to stay inside the frame."""
    w, h = min(size[0], width), min(size[1], height)
    u0 = int(round(centre[0] - w / 2))
    v0 = int(min(max(round(centre[1] - h / 2), 0), height - h))
    return (float(u0), float(v0), float(u0 + w), float(v0 + h))


class Strategy:
    """Base: run crops through the estimator, map back, merge, describe."""

    name = "base"

    def __init__(self, estimator: PoseEstimator, config: DetectorConfig = DetectorConfig()):
        self.estimator = estimator
        self.config = config

    def model_inputs(self) -> list[tuple[int, tuple[int, int]]]:
        """The batches this strategy hands the model, [(N, (w, h)), ...] (for PoseEstimator.prepare)."""
        return [(1, tuple(self.config.full_size))]

    def set_target(self, pixel: Pixel | None) -> None:
        """Where the target is now (frame pixels); only ROI uses it."""

    def reset(self) -> None:
        """Forget per-video state (a new video, a seek)."""

    def prepare_frame(self, frame: np.ndarray) -> dict[str, LetterboxedBatch]:
        """The model inputs that depend on the frame alone, letterboxed into arrays of their own:
        the pipelined frame loop builds them on its reader thread and hands them to `detect`
        (`prepared`), which gives the same result as without them. Pure: reads only the frame
        and the config. Here the downscaled frame (FULL, and ROI, whose crops follow the target,
        known only after this frame's tracking); TILES has its tiles."""
        return {"full": self.estimator.letterbox([frame], self.config.full_size)}

    def detect(self, frame: np.ndarray, camera: EquirectCamera,
               prepared: dict[str, LetterboxedBatch] | None = None) -> DetectionResult:
        raise NotImplementedError

    # -- shared steps --------------------------------------------------------------------------
    def _check(self, frame: np.ndarray, camera: EquirectCamera) -> None:
        check_image(frame, "frame")
        if (frame.shape[1], frame.shape[0]) != (camera.width, camera.height):
            raise InputError(
                f"frame is {frame.shape[1]}x{frame.shape[0]} px but the camera model is for {camera.width}x{camera.height}"
            )

    def _run_crops(
        self, frame: np.ndarray, regions: list[Box], input_size: tuple[int, int], sources: list[str], timing: dict,
        prepared: LetterboxedBatch | None = None,
    ) -> list[Skeleton]:
        """Cut the regions (wrapping), one batched inference, skeletons back in frame pixels.
        `prepared`: these regions already cut and letterboxed (`_letterbox_crops`)."""
        if _fits(prepared, input_size, [(int(r[2] - r[0]), int(r[3] - r[1])) for r in regions]):
            per_crop = self.estimator.infer_letterboxed(prepared, timing=timing, source=sources)
        else:
            t0 = time.perf_counter()
            crops = _cut(frame, regions)
            timing["preprocess"] = timing.get("preprocess", 0.0) + (time.perf_counter() - t0) * 1000.0
            per_crop = self.estimator.infer(crops, input_size, timing=timing, source=sources)
        t1 = time.perf_counter()
        found, du, dv, src = [], [], [], []
        for r, skels, name in zip(regions, per_crop, sources):
            # crop_wrap shifts rows to stay inside the frame; recompute the top row it used
            v0 = min(max(int(r[1]), 0), frame.shape[0] - (int(r[3]) - int(r[1])))
            found += skels
            du += [r[0]] * len(skels)
            dv += [v0] * len(skels)
            src += [name] * len(skels)
        out = shift_skeletons(found, du, dv, frame.shape[1], frame.shape[0], src)
        timing["postprocess"] = timing.get("postprocess", 0.0) + (time.perf_counter() - t1) * 1000.0
        return out

    def _drop_cut_copies(
        self, skeletons: list[Skeleton], regions: dict[str, Box], width: int, height: int, timing: dict,
        torso: dict[int, Box] | None = None,
    ) -> list[Skeleton]:
        """Before the paper's merge: drop copies cut by a crop border that another crop sees whole.
        `torso`: the frame's torso boxes (merge.torso_boxes' cache, shared with `_finish`)."""
        if self.config.cut_copy_strip_px <= 0:
            return skeletons
        t0 = time.perf_counter()
        strip = self.config.cut_copy_strip_px * pixel_scale(width)
        out = drop_cut_copies(skeletons, regions, width, strip, self.config.keypoint_threshold,
                              height=height, touch_px=self.config.cut_copy_touch_px * pixel_scale(width),
                              torso=torso)
        timing["merge_cut"] = timing.get("merge_cut", 0.0) + (time.perf_counter() - t0) * 1000.0
        return out

    def _run_full(self, frame: np.ndarray, timing: dict, prepared: LetterboxedBatch | None = None) -> list[Skeleton]:
        """The whole frame, downscaled to config.full_size (`prepared`: already letterboxed)."""
        size = tuple(self.config.full_size)
        if _fits(prepared, size, [(frame.shape[1], frame.shape[0])]):
            found = self.estimator.infer_letterboxed(prepared, timing=timing, source="full")[0]
        else:
            found = self.estimator.infer([frame], size, timing=timing, source="full")[0]
        H, W = frame.shape[:2]
        return shift_skeletons(found, 0.0, 0.0, W, H, "full")

    def _finish(
        self, skeletons: list[Skeleton], camera: EquirectCamera, timing: dict, regions: list[Box], t_start: float,
        torso: dict[int, Box] | None = None,
    ) -> DetectionResult:
        t0 = time.perf_counter()
        merged = merge_duplicates(skeletons, camera.width, self.config.merge_threshold, self.config.keypoint_threshold,
                                  torso=torso)
        detections = describe_all(merged, camera, self.config.keypoint_threshold)
        t1 = time.perf_counter()
        timing["merge"] = (t1 - t0) * 1000.0 + timing.pop("merge_cut", 0.0)
        timing["total"] = (t1 - t_start) * 1000.0
        W = camera.width
        return DetectionResult(
            detections=detections,
            image_size=(camera.width, camera.height),
            strategy=self.name,
            timing_ms={k: timing.get(k, 0.0) for k in ("preprocess", "inference", "postprocess", "merge", "total")},
            regions=[normalize_box(r, W) for r in regions],
        )


class FullStrategy(Strategy):
    name = "full"

    def detect(self, frame: np.ndarray, camera: EquirectCamera,
               prepared: dict[str, LetterboxedBatch] | None = None) -> DetectionResult:
        t_start = time.perf_counter()
        self._check(frame, camera)
        timing: dict[str, float] = {}
        skeletons = self._run_full(frame, timing, (prepared or {}).get("full"))
        return self._finish(skeletons, camera, timing, [], t_start)


class TilesStrategy(Strategy):
    name = "tiles"

    @property
    def input_size(self) -> tuple[int, int]:
        return tuple(self.config.tile_input_size or DEFAULT_TILE_INPUT)

    def model_inputs(self) -> list[tuple[int, tuple[int, int]]]:
        return [(int(self.config.tile_count), self.input_size)]

    def prepare_frame(self, frame: np.ndarray) -> dict[str, LetterboxedBatch]:
        regions = tile_regions(frame.shape[1], frame.shape[0], self.config)
        return {"tiles": self.estimator.letterbox(_cut(frame, regions), self.input_size)}

    def detect(self, frame: np.ndarray, camera: EquirectCamera,
               prepared: dict[str, LetterboxedBatch] | None = None) -> DetectionResult:
        t_start = time.perf_counter()
        self._check(frame, camera)
        timing: dict[str, float] = {}
        regions = tile_regions(camera.width, camera.height, self.config)
        sources = [f"tile{i}" for i in range(len(regions))]
        skeletons = self._run_crops(frame, regions, self.input_size, sources, timing, (prepared or {}).get("tiles"))
        torso: dict[int, Box] = {}
        skeletons = self._drop_cut_copies(skeletons, dict(zip(sources, regions)), camera.width, camera.height, timing, torso)
        return self._finish(skeletons, camera, timing, regions, t_start, torso)


class RoiStrategy(Strategy):
    """FULL + a full-resolution crop around the target, + `looks` crops on bystanders and scan
    strips (pipeline/detection/looks.py), all crops in one batch at the ROI input size.

    The target's position is where the crop centres next frame. After each frame it moves to the
    detection nearest to it (within config.roi_follow_gate_px); a caller that knows better (the
    tracker's re-identification) overrides it with `set_target` after `detect`. The crop is
    zoomed by the target's neck-to-ankle length (`looks.zoom_factor`): smaller and magnified for
    a far target, the paper's roi_size at config.roi_zoom_ref_px.
    """

    name = "roi"

    def __init__(self, estimator: PoseEstimator, config: DetectorConfig = DetectorConfig()):
        super().__init__(estimator, config)
        self.target: Pixel | None = None
        self.target_extent: float | None = None  # neck-to-ankle length (px) the crop is sized for
        self.hints: list[LookHint] = []
        self.looks = config.roi_looks  # extra crops next frame (a time budget may change it)
        self.scheduler = LookScheduler(config)

    def model_inputs(self) -> list[tuple[int, tuple[int, int]]]:
        """The frame, and batches of 1 to 1 + roi_looks crops (the target's and its looks; with a
        time budget up to roi_looks_max looks)."""
        cfg = self.config
        looks = max(cfg.roi_looks, cfg.roi_looks_max) if cfg.roi_budget_ms > 0 else cfg.roi_looks
        crops = [(k, tuple(cfg.roi_size)) for k in range(1, 2 + max(0, int(looks)))]
        return super().model_inputs() + crops

    def set_target(self, pixel: Pixel | None, extent_px: float | None = None) -> None:
        self.target = None if pixel is None else (float(pixel[0]), float(pixel[1]))
        if pixel is None or extent_px is not None:
            self.target_extent = None if extent_px is None else float(extent_px)

    def set_bystanders(self, hints: list[LookHint]) -> None:
        """The other tracked people, predicted for the next frame (the looks' candidates)."""
        self.hints = list(hints)

    def reset(self) -> None:
        self.target = None
        self.target_extent = None
        self.hints = []
        self.scheduler.reset()

    def target_region(self, width: int, height: int) -> Box | None:
        if self.target is None:
            return None
        zoom = zoom_factor(self.target_extent, width, self.config)
        return roi_region(self.target, width, height, crop_size(self.config, zoom, width, height))

    def detect(self, frame: np.ndarray, camera: EquirectCamera,
               prepared: dict[str, LetterboxedBatch] | None = None) -> DetectionResult:
        t_start = time.perf_counter()
        self._check(frame, camera)
        timing: dict[str, float] = {}
        skeletons = self._run_full(frame, timing, (prepared or {}).get("full"))
        W, H = camera.width, camera.height
        regions: list[Box] = []
        sources: list[str] = []
        target_box = self.target_region(W, H)
        if target_box is not None:
            regions.append(target_box)
            sources.append("roi")
        for look in self.scheduler.choose(self.hints, target_box, self.looks, W, H):
            regions.append(look.box)
            sources.append(look.source)
        timing["looks"] = float(len(regions) - (target_box is not None))
        torso: dict[int, Box] = {}
        if regions:
            t0 = time.perf_counter()
            skeletons = skeletons + self._run_crops(frame, regions, tuple(self.config.roi_size), sources, timing)
            timing["crops"] = (time.perf_counter() - t0) * 1000.0
            skeletons = self._drop_cut_copies(skeletons, dict(zip(sources, regions)), W, H, timing, torso)
        result = self._finish(skeletons, camera, timing, regions, t_start, torso)
        result.full_reach_px = self.config.roi_full_reach_px * pixel_scale(W)
        for key in ("looks", "crops"):
            result.timing_ms[key] = timing.get(key, 0.0)
        self._follow(result.detections, W)
        return result

    def _follow(self, detections: list[Detection], width: int) -> None:
        if not detections:
            return
        centres = np.array([body_centre(d, width) for d in detections])
        if self.target is None:
            j = 0  # detections come best first: the first person
        else:
            dist = pixel_distance(centres, np.asarray(self.target), width)
            j = int(np.argmin(dist))
            if dist[j] > self.config.roi_follow_gate_px:
                return
        self.target = (float(centres[j, 0]), float(centres[j, 1]))
        d = detections[j]
        if d.neck is not None and d.ankle is not None:
            self.target_extent = float(d.ankle[1] - d.neck[1])


def _cut(frame: np.ndarray, regions: list[Box]) -> list[np.ndarray]:
    """The regions' pixels (columns wrap across the seam, rows shifted into the frame)."""
    return [crop_wrap(frame, int(r[0]), int(r[1]), int(r[2] - r[0]), int(r[3] - r[1])) for r in regions]


def _fits(prepared: LetterboxedBatch | None, input_size, sizes: list[tuple[int, int]]) -> bool:
    """Whether a prepared batch is these images (w, h each) at this input size."""
    return (prepared is not None and tuple(prepared.input_size) == tuple(input_size)
            and [(lb.width, lb.height) for lb in prepared.letterboxes] == [tuple(s) for s in sizes])


def body_centre(d: Detection, width: float) -> Pixel:
    """Centre of a person's box (u mod W): what the ROI crop centres on."""
    u0, v0, u1, v1 = d.box
    return (float(np.mod((u0 + u1) / 2.0, width)), float((v0 + v1) / 2.0))


def make_strategy(name: str, estimator: PoseEstimator, config: DetectorConfig = DetectorConfig()) -> Strategy:
    classes = {"full": FullStrategy, "tiles": TilesStrategy, "roi": RoiStrategy}
    try:
        return classes[name](estimator, config)
    except KeyError:
        raise InputError(f"unknown strategy {name!r}; choose one of {', '.join(STRATEGY_NAMES)}") from None
