"""Drawing a DetectionResult onto its frame (a new image; the frame is not touched).

Regions (tiles, ROI crop) in yellow, skeletons in green, neck and ankle points in red/blue. A box
or region that runs past the seam (u1 > W) is drawn in two parts, one at each edge.
"""
from __future__ import annotations

import cv2
import numpy as np

from ..types import COCO_SKELETON, DetectionResult


def _rect_wrapped(img: np.ndarray, box, colour, thickness: int) -> None:
    W = img.shape[1]
    u0, v0, u1, v1 = (int(round(b)) for b in box)
    for shift in (0, -W):
        if u1 + shift > 0 and u0 + shift < W:
            cv2.rectangle(img, (u0 + shift, v0), (u1 + shift, v1), colour, thickness)


def draw_detections(frame: np.ndarray, result: DetectionResult, kp_threshold: float = 0.3) -> np.ndarray:
    img = frame.copy()
    W = img.shape[1]
    for region in result.regions:
        _rect_wrapped(img, region, (0, 220, 255), 2)
    for d in result.detections:
        kp = d.keypoints
        for a, b in COCO_SKELETON:
            if kp[a, 2] > kp_threshold and kp[b, 2] > kp_threshold and abs(kp[a, 0] - kp[b, 0]) < W / 2:
                cv2.line(img, (int(kp[a, 0]), int(kp[a, 1])), (int(kp[b, 0]), int(kp[b, 1])), (60, 220, 60), 2)
        _rect_wrapped(img, d.box, (60, 220, 60), 1)
        for point, colour in ((d.neck, (0, 0, 255)), (d.ankle, (255, 80, 0))):
            if point is not None:
                cv2.circle(img, (int(point[0]), int(point[1])), 4, colour, -1)
    return img
