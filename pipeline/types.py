"""Typed values passed between stages (DESIGN.md data flow).

Shapes: keypoints are (17, 3) float arrays [u, v, score] in full-frame pixels, COCO-17 order,
u in [0, W). Boxes are (u0, v0, u1, v1) px with u0 in [0, W) and u1 >= u0; u1 > W means the box
wraps past the seam.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

# COCO-17 keypoint order of the pose model.
COCO_KEYPOINTS = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle",
)
KP = {name: i for i, name in enumerate(COCO_KEYPOINTS)}
# Limbs for drawing skeletons (pairs of keypoint indices).
COCO_SKELETON = (
    (15, 13), (13, 11), (16, 14), (14, 12), (11, 12), (5, 11), (6, 12), (5, 6),
    (5, 7), (6, 8), (7, 9), (8, 10), (1, 2), (0, 1), (0, 2), (1, 3), (2, 4), (3, 5), (4, 6),
)

Box = tuple[float, float, float, float]
Pixel = tuple[float, float]


@dataclass
class Skeleton:
    """One person from the pose model, mapped back into full-frame pixels."""

    keypoints: np.ndarray  # (17, 3) [u, v, score]
    box: Box  # person box from the model
    score: float  # person confidence
    source: str = "full"  # which crop found it: "full", "tile0".."tile2", "roi", ...


@dataclass
class Detection:
    """A skeleton with what the camera model makes of it (paper eq. 2-4)."""

    skeleton: Skeleton
    neck: Pixel | None  # shoulders' midpoint, None when a shoulder is not seen
    ankle: Pixel | None  # ankles' midpoint (either ankle alone if only one is seen), None if none
    bearing_deg: float  # theta of the neck (or of the box centre)
    x: float | None = None  # ground position (m, robot frame) from the ankle midpoint
    y: float | None = None
    height: float | None = None  # neck height h_N (m), needs neck and ankle

    @property
    def keypoints(self) -> np.ndarray:
        return self.skeleton.keypoints

    @property
    def box(self) -> Box:
        return self.skeleton.box

    def to_json(self) -> dict:
        return {
            "box": [round(float(b), 2) for b in self.box],
            "score": round(float(self.skeleton.score), 4),
            "source": self.skeleton.source,
            "neck": _px(self.neck),
            "ankle": _px(self.ankle),
            "bearing_deg": round(float(self.bearing_deg), 3),
            "x": _m(self.x),
            "y": _m(self.y),
            "height": _m(self.height),
            "keypoints": [[round(u, 2), round(v, 2), round(s, 3)] for u, v, s in np.asarray(self.keypoints, dtype=float).tolist()],
        }


@dataclass
class DetectionResult:
    """Everything a strategy returns for one frame."""

    detections: list[Detection]
    image_size: tuple[int, int]  # (W, H)
    strategy: str
    timing_ms: dict[str, float] = field(default_factory=dict)  # per stage: preprocess, inference, postprocess, merge
    regions: list[Box] = field(default_factory=list)  # the tiles or crops analysed at full resolution (for overlays)
    # ROI: the whole frame was seen only at 640x320, where people shorter than this (neck to ankle,
    # px) vanish; elsewhere only `regions` were looked at. None: everything was looked at.
    full_reach_px: float | None = None


@dataclass
class TrackOutput:
    """One track in a frame result (tracks JSONL schema, DESIGN.md)."""

    id: int
    confirmed: bool
    is_target: bool
    x: float
    y: float
    height: float
    vx: float
    vy: float
    neck: Pixel | None = None
    ankle: Pixel | None = None
    box: Box | None = None
    keypoints: np.ndarray | None = None
    extra: dict = field(default_factory=dict)  # extension fields (covariance, target confidence, ...)

    def to_json(self) -> dict:
        d = {
            "id": int(self.id),
            "confirmed": bool(self.confirmed),
            "is_target": bool(self.is_target),
            "x": round(float(self.x), 4),
            "y": round(float(self.y), 4),
            "height": round(float(self.height), 4),
            "vx": round(float(self.vx), 4),
            "vy": round(float(self.vy), 4),
            "neck": _px(self.neck),
            "ankle": _px(self.ankle),
            "box": None if self.box is None else [round(float(b), 2) for b in self.box],
            "keypoints": None
            if self.keypoints is None
            else [[round(u, 2), round(v, 2), round(s, 3)] for u, v, s in np.asarray(self.keypoints, dtype=float).tolist()],
        }
        d.update(self.extra)
        return d


@dataclass
class FrameResult:
    """One processed frame: one line of tracks JSONL (DESIGN.md contract)."""

    frame: int
    t: float
    image_size: tuple[int, int]
    strategy: str
    target_id: int | None
    tracks: list[TrackOutput]
    timing_ms: dict[str, float] = field(default_factory=dict)
    detections: list[Detection] = field(default_factory=list)  # raw detections (serialised only on request)
    regions: list[Box] = field(default_factory=list)  # the tiles or crops detected at full resolution (not serialised)
    extra: dict = field(default_factory=dict)

    def to_json(self, with_detections: bool = False) -> dict:
        d = {
            "frame": int(self.frame),
            "t": round(float(self.t), 4),
            "image_size": [int(self.image_size[0]), int(self.image_size[1])],
            "strategy": self.strategy,
            "target_id": None if self.target_id is None else int(self.target_id),
            "tracks": [t.to_json() for t in self.tracks],
            "timing_ms": {k: round(float(v), 3) for k, v in self.timing_ms.items()},
        }
        if with_detections:
            d["detections"] = [det.to_json() for det in self.detections]
        d.update(self.extra)
        return d


class Processor(Protocol):
    """The per-frame work on one video: pipeline.runner.TrackingPipeline and the MPLT baseline
    have this shape (frames in order; the processor keeps its state between them)."""

    def process(self, frame: np.ndarray, index: int, t: float) -> FrameResult: ...


ProcessFrame = Callable[[np.ndarray, int, float], FrameResult]  # a Processor's `process`, bound


def _px(p: Pixel | None):
    return None if p is None else [round(float(p[0]), 2), round(float(p[1]), 2)]


def _m(x: float | None):
    return None if x is None or not np.isfinite(x) else round(float(x), 4)
