"""Which people hide behind nearer ones, from distances and bearings alone.

Each person covers the bearing interval theta +- atan(w / rho) (half-width w). The occluded
fraction of person i is the share of its interval covered by the union of the intervals of the
people nearer than i (rho_j < rho_i - DEPTH_MARGIN): the rule of the observation simulator and of
the ground truth's `visible` flag. Bearings wrap (a person behind the robot is one interval).
"""
from __future__ import annotations

import math

import numpy as np

DEPTH_MARGIN = 0.3  # m: two people side by side at about the same range do not hide each other


def occluded_fractions(dist, bearing_rad, half_width_m: float) -> np.ndarray:
    """-> (n,) fraction in [0, 1] of each person's bearing extent hidden by nearer people."""
    dist = np.asarray(dist, dtype=float)
    bearing = np.asarray(bearing_rad, dtype=float)
    n = len(dist)
    half = np.arctan2(half_width_m, np.maximum(dist, 1e-6))
    out = np.zeros(n)
    for i in range(n):
        covers = []
        for j in range(n):
            if j == i or not dist[j] < dist[i] - DEPTH_MARGIN:
                continue
            # j's interval relative to i's centre, wrapped into (-pi, pi]
            c = math.remainder(bearing[j] - bearing[i], 2 * math.pi)
            lo, hi = max(c - half[j], -half[i]), min(c + half[j], half[i])
            if hi > lo:
                covers.append((lo, hi))
        out[i] = _union_length(covers) / (2 * half[i])
    return out


def _union_length(intervals: list[tuple[float, float]]) -> float:
    total, end = 0.0, -math.inf
    for lo, hi in sorted(intervals):
        if hi <= end:
            continue
        total += hi - max(lo, end)
        end = hi
    return total
