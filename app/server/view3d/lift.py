"""2D keypoints -> 3D skeleton points, for drawing (not for tracking).

A keypoint (u, v) is a ray from the camera centre C = (0, 0, h) with bearing (theta, phi):

    d = (cos phi cos theta, cos phi sin theta, sin phi)

The person is taken as flat in the vertical plane through their ground position P = (x, y)
facing the camera: normal n = (cos theta_P, sin theta_P, 0), theta_P = atan2(y, x). The ray
meets the plane at s with n . (C + s d - P) = 0, i.e.

    s = rho / (cos phi cos(theta - theta_P)),   rho = |P|,   X = C + s d

Keypoints below the score threshold, or whose ray does not reach the plane (s <= 0), are NaN.
"""
from __future__ import annotations

import numpy as np

from panotrack.pipeline.camera import EquirectCamera


def lift_keypoints(keypoints: np.ndarray, camera: EquirectCamera, x: float, y: float, kp_threshold: float = 0.3) -> np.ndarray:
    """(17, 3) [u, v, score] px -> (17, 3) [X, Y, Z] m in the robot frame, NaN where unseen."""
    kp = np.asarray(keypoints, dtype=float)
    theta, phi = camera.pixel_to_bearing(kp[:, 0], kp[:, 1])
    th, ph = np.radians(theta), np.radians(phi)
    rho = float(np.hypot(x, y))
    th_p = float(np.arctan2(y, x))
    denom = np.cos(ph) * np.cos(th - th_p)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-6, rho / denom, np.nan)
    out = np.stack([s * np.cos(ph) * np.cos(th), s * np.cos(ph) * np.sin(th), camera.height_m + s * np.sin(ph)], axis=1)
    out[~(kp[:, 2] >= kp_threshold)] = np.nan
    return out


def limb_segments(points3d: np.ndarray, limbs) -> np.ndarray:
    """(17, 3) points -> (len(limbs), 2, 3) segments; a limb with an unknown end is zero-length
    at a known joint (fixed length, so a drawing's colours never need resending)."""
    pts = np.asarray(points3d, dtype=np.float32)
    a = np.array([l[0] for l in limbs])
    b = np.array([l[1] for l in limbs])
    seg = np.stack([pts[a], pts[b]], axis=1)
    ok = np.isfinite(seg).all(axis=(1, 2))
    known = pts[np.isfinite(pts).all(axis=1)]
    anchor = known[0] if len(known) else np.zeros(3, np.float32)
    seg[~ok] = anchor
    return seg
