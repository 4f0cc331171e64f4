"""The horizontal wrap of a 360 deg panorama: column W is column 0.

Pure helpers used everywhere a column is compared, cut or averaged: signed and absolute column
differences, the paper's wrap-around pixel distance (eq. 6), crops that cross the seam, and
boxes whose right edge runs past W (u1 > W means "wraps").
"""
from __future__ import annotations

import numpy as np


def wrap_u(u, width: float):
    """Column -> [0, W)."""
    return np.mod(np.asarray(u, dtype=float), width)


def du_wrap(u1, u2, width: float):
    """Signed shortest column difference u1 - u2, in [-W/2, W/2)."""
    d = np.asarray(u1, dtype=float) - np.asarray(u2, dtype=float)
    return np.mod(d + width / 2.0, width) - width / 2.0


def du_wrap_scalar(u1: float, u2: float, width: float) -> float:
    """`du_wrap` of two numbers, as a Python float (the same arithmetic without arrays)."""
    return (float(u1) - float(u2) + width / 2.0) % width - width / 2.0


def pixel_distance(p1, p2, width: float | None):
    """Paper eq. 6: sqrt(min(|du|, W - |du|)^2 + dv^2) for points (..., 2) arrays or pairs;
    width None: an image that does not wrap (less than 360 deg wide), |du| as it is."""
    p1 = np.asarray(p1, dtype=float)
    p2 = np.asarray(p2, dtype=float)
    du = np.abs(p1[..., 0] - p2[..., 0])
    if width is not None:
        du = du % width
        du = np.minimum(du, width - du)
    return np.hypot(du, p1[..., 1] - p2[..., 1])


def crop_wrap(image: np.ndarray, u0: int, v0: int, w: int, h: int) -> np.ndarray:
    """Cut w x h pixels at (u0, v0): columns wrap around the seam, rows are clamped into the image.

    u0 may be negative or past W; the result is always exactly h x w (rows are shifted to fit,
    never padded), so a crop near the seam holds the pixels from both sides.
    """
    H, W = image.shape[:2]
    h = min(h, H)
    v0 = int(min(max(v0, 0), H - h))
    u0 = int(u0) % W
    if u0 + w <= W:
        return image[v0 : v0 + h, u0 : u0 + w]
    rows = image[v0 : v0 + h]
    if w <= W:
        # two slices joined: a memcpy, ~30x faster than fancy indexing on a 1920-wide frame
        return np.concatenate((rows[:, u0:], rows[:, : u0 + w - W]), axis=1)
    cols = np.arange(u0, u0 + w) % W
    return rows[:, cols]


def normalize_box(box, width: float):
    """(u0, v0, u1, v1) -> same box with u0 in [0, W) and u1 >= u0 (u1 may exceed W)."""
    u0, v0, u1, v1 = (float(b) for b in box)
    span = u1 - u0
    u0 = u0 % width  # (Python's float % is np.mod's floored modulo, on a scalar)
    return (u0, v0, u0 + span, v1)


def box_intersection_area(a, b, width: float) -> float:
    """Area of a ∩ b for boxes on the cylinder (either may wrap)."""
    a = normalize_box(a, width)
    b = normalize_box(b, width)
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    if ih <= 0:
        return 0.0
    iw = 0.0
    # b shifted by -W, 0, +W covers every way two wrapped intervals can overlap once.
    for shift in (-width, 0.0, width):
        lo = max(a[0], b[0] + shift)
        hi = min(a[2], b[2] + shift)
        iw += max(0.0, hi - lo)
    return iw * ih


def circular_mean_u(us, width: float, weights=None) -> float:
    """Mean column on the circle (for a box or keypoints that straddle the seam), in [0, W)."""
    us = np.asarray(us, dtype=float)
    ang = us / width * 2.0 * np.pi
    if weights is None:  # (1 * x is x: no weights to multiply)
        s, c = np.sin(ang).sum(), np.cos(ang).sum()
    else:
        w = np.asarray(weights, dtype=float)
        s, c = (w * np.sin(ang)).sum(), (w * np.cos(ang)).sum()
    u = float(np.mod(np.arctan2(s, c) / (2.0 * np.pi) * width, width))
    return 0.0 if u >= width else u  # np.mod of a tiny negative number rounds up to exactly W
