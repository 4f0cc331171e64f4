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

from ..camera import EquirectCamera
from ..types import KP, Detection, Skeleton

_SHOULDERS = (KP["left_shoulder"], KP["right_shoulder"])
_ANKLES = (KP["left_ankle"], KP["right_ankle"])


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _pair_midpoint(kp: np.ndarray, a: int, b: int, width: float, wraps: bool, thr: float, need_both: bool):
    """Midpoint of joints a and b over [n, 17, 3] keypoints -> (u, v, defined) arrays; with
    need_both=False one seen joint alone is the point."""
    sa, sb = kp[:, a, 2] > thr, kp[:, b, 2] > thr
    ua, ub = kp[:, a, 0], kp[:, b, 0]
    # two points: the circular mean is the midpoint along the shorter arc
    du = (np.mod(ub - ua + width / 2.0, width) - width / 2.0) if wraps else (ub - ua)
    both_u = ua + du / 2.0
    if wraps:
        both_u = np.mod(both_u, width)
    both_v = (kp[:, a, 1] + kp[:, b, 1]) / 2.0
    both = sa & sb
    if need_both:
        return both_u, both_v, both
    u = np.where(both, both_u, np.where(sa, ua, ub))
    v = np.where(both, both_v, np.where(sa, kp[:, a, 1], kp[:, b, 1]))
    return u, v, sa | sb


def describe_all(skeletons: list[Skeleton], camera: EquirectCamera, kp_threshold: float = 0.3) -> list[Detection]:
    """`describe` for a whole frame's skeletons at once (one camera-model call per quantity)."""
    if not skeletons:
        return []
    W, wraps = camera.width, camera.wraps
    kp = np.array([s.keypoints for s in skeletons], dtype=float)
    nu, nv, has_neck = _pair_midpoint(kp, *_SHOULDERS, W, wraps, kp_threshold, need_both=True)
    au, av, has_ankle = _pair_midpoint(kp, *_ANKLES, W, wraps, kp_threshold, need_both=False)
    boxes = np.array([s.box for s in skeletons], dtype=float)
    box_u = np.mod((boxes[:, 0] + boxes[:, 2]) / 2.0, W)
    theta = camera.azimuth(np.where(has_neck, nu, box_u))
    gx, gy = camera.ground_position(au, av)
    gx, gy = np.where(has_ankle, gx, np.nan), np.where(has_ankle, gy, np.nan)
    h = np.where(has_neck, camera.neck_height(np.hypot(gx, gy), nv), np.nan)
    out = []
    # one conversion to Python floats per array, not one per element
    rows = zip(skeletons, nu.tolist(), nv.tolist(), has_neck.tolist(), au.tolist(), av.tolist(), has_ankle.tolist(),
               np.atleast_1d(theta).tolist(), gx.tolist(), gy.tolist(), h.tolist())
    for s, nu_i, nv_i, neck_i, au_i, av_i, ankle_i, theta_i, gx_i, gy_i, h_i in rows:
        x, y = _finite(gx_i), _finite(gy_i)
        ok = x is not None and y is not None
        out.append(Detection(
            skeleton=s,
            neck=(nu_i, nv_i) if neck_i else None,
            ankle=(au_i, av_i) if ankle_i else None,
            bearing_deg=theta_i,
            x=x if ok else None,
            y=y if ok else None,
            height=_finite(h_i) if ok else None,
        ))
    return out


def describe(skeleton: Skeleton, camera: EquirectCamera, kp_threshold: float = 0.3) -> Detection:
    """The detection of one skeleton in a frame seen by `camera`."""
    return describe_all([skeleton], camera, kp_threshold)[0]
