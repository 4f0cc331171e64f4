"""The panorama with overlays, as a JPEG: analysed regions (tiles / ROI crop), skeletons, IDs, gates.

Drawn on a downscaled copy (display width, default 1280 px) so the cost stays a few ms and off
the tracker's thread (it runs in the HTTP handler that asks for the image). Boxes that run past
the seam (u1 > W) are drawn in two parts.
"""
from __future__ import annotations

import cv2
import numpy as np

from panotrack.pipeline.config import DetectorConfig, TrackerConfig, pixel_scale
from panotrack.pipeline.types import COCO_SKELETON, FrameResult

BGR = {"target": (30, 90, 235), "track": (230, 120, 40), "tentative": (170, 150, 150),
       "region": (0, 220, 255), "detection": (200, 200, 200), "gate": (120, 200, 120)}


def analysed_regions(result: FrameResult, config: DetectorConfig = DetectorConfig()) -> list[tuple]:
    """The crops the strategy ran at full resolution: from the result when it says, else derived."""
    regions = result.regions or result.extra.get("regions")  # the pipeline's, or a line of tracks JSONL's
    if regions:
        return [tuple(map(float, r)) for r in regions]
    from panotrack.pipeline.detection.strategies import roi_region, tile_regions

    w, h = result.image_size
    if result.strategy == "tiles":
        return tile_regions(w, h, config)
    if result.strategy == "roi":
        target = next((t for t in result.tracks if t.is_target), None)
        if target is not None and target.box is not None:
            u0, v0, u1, v1 = target.box
            return [roi_region(((u0 + u1) / 2 % w, (v0 + v1) / 2), w, h, config.roi_size)]
    return []


def _box_parts(box, width: float):
    u0, v0, u1, v1 = box
    u0w = u0 % width
    u1w = u0w + (u1 - u0)
    if u1w <= width:
        return [(u0w, v0, u1w, v1)]
    return [(u0w, v0, width, v1), (0.0, v0, u1w - width, v1)]


def downscale(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Shrink for display: halve with a box filter while that still leaves it larger, then linear
    for the rest (< 2x).

    OpenCV's INTER_AREA has a fast path for exact halving only; at 1920 -> 700 px in one step it
    takes 12 ms on one core, against about 1 ms this way, which looks the same on screen."""
    while image.shape[1] >= 2 * width and image.shape[0] >= 2 * height:
        image = cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2), interpolation=cv2.INTER_AREA)
    if image.shape[1] != width or image.shape[0] != height:
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_LINEAR)
    return image


def render_overlay(image: np.ndarray, result: FrameResult | None, width: int = 1280, *, quality: int = 80,
                   overlays: bool = True, tracker: TrackerConfig = TrackerConfig()) -> bytes:
    """BGR frame (+ its result) -> JPEG bytes at `width` px wide."""
    H, W = image.shape[:2]
    width = int(min(max(width, 64), W))
    s = width / W
    img = downscale(image, width, int(round(H * s))) if width != W else image.copy()
    if overlays and result is not None:
        for r in analysed_regions(result):
            for u0, v0, u1, v1 in _box_parts(r, W):
                cv2.rectangle(img, (int(u0 * s), int(v0 * s)), (int(u1 * s) - 1, int(v1 * s) - 1), BGR["region"], 1)
        for d in result.detections:
            for u0, v0, u1, v1 in _box_parts(d.box, W):
                cv2.rectangle(img, (int(u0 * s), int(v0 * s)), (int(u1 * s), int(v1 * s)), BGR["detection"], 1)
        for t in result.tracks:
            kind = "target" if t.is_target else ("track" if t.confirmed else "tentative")
            c = BGR[kind]
            if t.keypoints is not None:
                kp = np.asarray(t.keypoints, float)
                for a, b in COCO_SKELETON:
                    if kp[a, 2] > 0.3 and kp[b, 2] > 0.3 and abs(kp[a, 0] - kp[b, 0]) < W / 2:
                        cv2.line(img, (int(kp[a, 0] * s), int(kp[a, 1] * s)), (int(kp[b, 0] * s), int(kp[b, 1] * s)), c, 2)
            anchor = t.neck or (None if t.box is None else ((t.box[0] + t.box[2]) / 2 % W, t.box[1]))
            if anchor is not None:
                p = (int(anchor[0] * s), int(anchor[1] * s))
                if t.confirmed:  # the association's pixel gate
                    gate = tracker.gate_px * pixel_scale(W)
                    cv2.circle(img, p, max(2, int(gate * s)), BGR["gate"], 1)
                label = f"#{t.id}" + (" T" if t.is_target else "")
                cv2.putText(img, label, (p[0] + 4, max(12, p[1] - 6)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3)
                cv2.putText(img, label, (p[0] + 4, max(12, p[1] - 6)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, c, 1)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - cv2 always encodes a valid uint8 image
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()
