"""The MPLT baseline's tracker: a linear Kalman filter per person on the ground plane, associated
by a motion + appearance cost with the Hungarian algorithm (Yang et al.'s two costs).

State s = [x, y, vx, vy] (m, m/s), constant velocity:

    F = [[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]],  z = H s = [x, y]
    Q = process_var · (discrete white-noise acceleration, per axis),  R = measurement_var · I

Cost of track i and detection j, over pairs with ground distance d_ij <= gate:

    c_ij = (1 − w) · d_ij / gate + w · B(h_i, h_j)

B = Bhattacharyya distance of hue-saturation histograms (0 same, 1 disjoint); the assignment
minimising Σ c is found with scipy's linear_sum_assignment. Unmatched detections start tentative
tracks, confirmed after `confirm_hits` matches; a track is dropped after `max_misses` frames
unmatched (a tentative one after its first miss).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment

from ..config import MPLTConfig

INFEASIBLE = 1e6


@dataclass
class GroundDetection:
    """A person seen in one view: ground position, appearance, and where (for the output)."""

    x: float
    y: float
    hist: np.ndarray  # normalised hue-sat histogram (float32)
    extra: dict = field(default_factory=dict)  # panorama box / keypoints for the frame result


def appearance_histogram(image_bgr: np.ndarray, box, bins: tuple[int, int]) -> np.ndarray:
    """Hue-saturation histogram of the box (clipped to the image), L1-normalised."""
    H, W = image_bgr.shape[:2]
    u0, v0, u1, v1 = (int(round(b)) for b in box)
    u0, u1 = max(0, min(W - 1, u0)), max(1, min(W, u1))
    v0, v1 = max(0, min(H - 1, v0)), max(1, min(H, v1))
    patch = image_bgr[v0:max(v1, v0 + 1), u0:max(u1, u0 + 1)]
    hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV)
    hist = cv2.calcHist([hsv], [0, 1], None, list(bins), [0, 180, 0, 256]).astype(np.float32)
    s = float(hist.sum())
    return hist / s if s > 0 else hist


def bhattacharyya(h1: np.ndarray, h2: np.ndarray) -> float:
    return float(cv2.compareHist(h1, h2, cv2.HISTCMP_BHATTACHARYYA))


@dataclass
class KalmanTrack:
    id: int
    kf: KalmanFilter
    hist: np.ndarray
    hits: int = 1
    misses: int = 0
    confirmed: bool = False
    last: GroundDetection | None = None  # the detection matched this frame (None if missed)

    @property
    def xy(self) -> tuple[float, float]:
        return float(self.kf.x[0, 0]), float(self.kf.x[1, 0])

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.kf.x[2, 0]), float(self.kf.x[3, 0])


class KalmanTracker:
    def __init__(self, config: MPLTConfig = MPLTConfig()):
        self.config = config
        self.tracks: list[KalmanTrack] = []
        self._next_id = 1

    def _new_filter(self, det: GroundDetection) -> KalmanFilter:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([[det.x], [det.y], [0.0], [0.0]])
        kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        kf.R = np.eye(2) * self.config.measurement_var_m2
        kf.P = np.diag([self.config.measurement_var_m2] * 2 + [1.0, 1.0])
        return kf

    def _predict(self, dt: float) -> None:
        F = np.array([[1.0, 0, dt, 0], [0, 1.0, 0, dt], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
        Q = Q_discrete_white_noise(dim=2, dt=dt, var=self.config.process_var, block_size=2, order_by_dim=False)
        for t in self.tracks:
            t.kf.F = F
            t.kf.Q = Q
            t.kf.predict()
            t.last = None

    def cost_matrix(self, detections: list[GroundDetection]) -> tuple[np.ndarray, np.ndarray]:
        """(cost, ground distance) matrices, tracks x detections; infeasible pairs cost INFEASIBLE."""
        c = self.config
        n, m = len(self.tracks), len(detections)
        dist = np.zeros((n, m))
        cost = np.full((n, m), INFEASIBLE)
        for i, t in enumerate(self.tracks):
            tx, ty = t.xy
            for j, d in enumerate(detections):
                dist[i, j] = np.hypot(tx - d.x, ty - d.y)
                if dist[i, j] <= c.gate_m:
                    cost[i, j] = (1 - c.appearance_weight) * dist[i, j] / c.gate_m + c.appearance_weight * bhattacharyya(t.hist, d.hist)
        return cost, dist

    def update(self, detections: list[GroundDetection], dt: float) -> list[KalmanTrack]:
        """One frame: predict, associate, correct, birth and death. Returns the live tracks."""
        c = self.config
        self._predict(max(dt, 1e-3))
        matched_t: set[int] = set()
        matched_d: set[int] = set()
        if self.tracks and detections:
            cost, _ = self.cost_matrix(detections)
            rows, cols = linear_sum_assignment(cost)
            for i, j in zip(rows, cols):
                if cost[i, j] >= INFEASIBLE:
                    continue
                t, d = self.tracks[i], detections[j]
                t.kf.update(np.array([[d.x], [d.y]]))
                t.hist = 0.8 * t.hist + 0.2 * d.hist  # slow appearance update
                t.hits += 1
                t.misses = 0
                t.confirmed = t.confirmed or t.hits >= c.confirm_hits
                t.last = d
                matched_t.add(i)
                matched_d.add(j)
        survivors = []
        for i, t in enumerate(self.tracks):
            if i not in matched_t:
                t.misses += 1
                if not t.confirmed or t.misses > c.max_misses:
                    continue
            survivors.append(t)
        self.tracks = survivors
        for j, d in enumerate(detections):
            if j not in matched_d:
                t = KalmanTrack(self._next_id, self._new_filter(d), d.hist.copy(), confirmed=c.confirm_hits <= 1, last=d)
                self._next_id += 1
                self.tracks.append(t)
        return self.tracks
