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

from pipeline.camera import EquirectCamera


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


def skeleton_segments(points3d: np.ndarray, limbs) -> np.ndarray:
    """(17, 3) points -> (N, 2, 3) limb segments whose two ends are both known."""
    segs = [(points3d[a], points3d[b]) for a, b in limbs if np.isfinite(points3d[a]).all() and np.isfinite(points3d[b]).all()]
    return np.asarray(segs, dtype=np.float32).reshape(-1, 2, 3)
