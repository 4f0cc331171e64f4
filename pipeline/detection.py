"""Skeleton -> Detection: the joints the tracker uses and what the camera model makes of them.

    neck  = midpoint of the two shoulders (both must be seen; u averaged on the circle)
    ankle = midpoint of the two ankles, or the one ankle seen
    theta = bearing of the neck (of the box centre when there is no neck)
    (x, y) from the ankle (eq. 4), h_N = h + rho tan(phi_neck) (eq. 3); None where undefined.

A joint counts as seen when its score exceeds kp_threshold.
"""
from __future__ import annotations

import math

import numpy as np

from .camera import EquirectCamera
from .types import KP, Detection, Pixel, Skeleton
from .wrap import circular_mean_u

_SHOULDERS = (KP["left_shoulder"], KP["right_shoulder"])
_ANKLES = (KP["left_ankle"], KP["right_ankle"])


def joint_midpoint(keypoints: np.ndarray, joints: tuple[int, int], width: float, wraps: bool, kp_threshold: float, need_both: bool) -> Pixel | None:
    """Midpoint of two joints (circular in u on a wrapping panorama); one joint alone if allowed."""
    seen = [j for j in joints if keypoints[j, 2] > kp_threshold]
    if not seen or (need_both and len(seen) < 2):
        return None
    us = keypoints[seen, 0]
    u = circular_mean_u(us, width) if wraps and len(seen) > 1 else float(np.mean(us))
    return (float(u), float(np.mean(keypoints[seen, 1])))


def box_centre_u(box, width: float) -> float:
    """Centre column of a box whose right edge may run past W."""
    return float(np.mod((box[0] + box[2]) / 2.0, width))


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def describe(skeleton: Skeleton, camera: EquirectCamera, kp_threshold: float = 0.3) -> Detection:
    """The detection of one skeleton in a frame seen by `camera`."""
    kp = skeleton.keypoints
    neck = joint_midpoint(kp, _SHOULDERS, camera.width, camera.wraps, kp_threshold, need_both=True)
    ankle = joint_midpoint(kp, _ANKLES, camera.width, camera.wraps, kp_threshold, need_both=False)
    ref_u = neck[0] if neck is not None else box_centre_u(skeleton.box, camera.width)
    theta, _ = camera.pixel_to_bearing(ref_u, 0.0)
    x = y = height = None
    if ankle is not None:
        gx, gy = camera.ground_position(ankle[0], ankle[1])
        x, y = _finite(gx), _finite(gy)
        if x is not None and y is not None and neck is not None:
            height = _finite(camera.neck_height(math.hypot(x, y), neck[1]))
    return Detection(skeleton=skeleton, neck=neck, ankle=ankle, bearing_deg=float(theta), x=x, y=y, height=height)
