"""The robot's yaw from the panorama itself, when there is no odometry.

A turn of the camera about its vertical axis by dpsi is a circular shift of the equirectangular
image by s = dpsi * W / 360 columns (a turn to the left, dpsi > 0, moves the content to the
right). The shift between consecutive frames is the peak of the masked, normalised circular
cross-correlation of a horizon band (walls: far away, so the robot's own translation barely
moves them), downscaled to w columns, with the tracked people's columns masked out:

    A = m1 (f1 - mean f1), B = m2 (f2 - mean f2)          (per row, f = horizontal gradient)
    ncc(s) = sum_rows sum_u A(u) B(u + s) / sqrt(sum A(u)^2 m2(u + s) * sum m1(u) B(u + s)^2)

computed with FFTs along u, refined to sub-column precision by a parabola through the peak, and
accumulated from keyframe to keyframe: psi_k = psi_key + dpsi(key, k). Only the yaw is estimated (the position stays 0): ground
tracks stop spinning with the robot, but a driving robot still sees them slide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..config import EgomotionConfig
from ..types import Box
from .ground_frame import Pose2D


@dataclass
class YawStep:
    """One frame's estimate: shift (columns of the full frame), score (ncc peak), accepted."""

    dyaw_rad: float
    shift_px: float
    score: float
    accepted: bool


def band_signal(image: np.ndarray, config: EgomotionConfig) -> np.ndarray:
    """The downscaled horizon band as float32 (h, w): horizontal gradient of the grey levels."""
    H = image.shape[0]
    r0, r1 = int(config.band[0] * H), max(int(config.band[0] * H) + 1, int(config.band[1] * H))
    band = image[r0:r1]
    if band.ndim == 3:
        band = cv2.cvtColor(band, cv2.COLOR_BGR2GRAY)
    small = cv2.resize(band, (config.band_width_px, config.band_height_px), interpolation=cv2.INTER_AREA).astype(np.float32)
    return np.roll(small, -1, axis=1) - np.roll(small, 1, axis=1)  # circular: column W is column 0


def column_mask(boxes: list[Box], image_width: int, image_height: int, config: EgomotionConfig) -> np.ndarray:
    """(w,) 1.0 where the band is background, 0.0 under a person's box (wrap-aware)."""
    w = config.band_width_px
    m = np.ones(w, dtype=np.float32)
    r0, r1 = config.band[0] * image_height, config.band[1] * image_height
    scale = w / float(image_width)
    for u0, v0, u1, v1 in boxes:
        if v1 < r0 or v0 > r1:
            continue
        a = math.floor(u0 * scale) - 1
        n = math.ceil(u1 * scale) + 1 - a + 1  # columns a .. b, mod w: one or two slices
        if n >= w:
            m[:] = 0.0
            continue
        a %= w
        m[a:a + n] = 0.0
        if a + n > w:
            m[:a + n - w] = 0.0
    return m


@dataclass
class BandSpectra:
    """One band's side of `masked_circular_ncc`, kept with the keyframe so that a frame's
    comparison transforms only the new band: X = m (f - mean f) per row (the module docstring's
    A or B), the rows' rfft of X, the rfft of X^2 summed over the rows, and the rfft of m."""

    FX: np.ndarray  # (h, w // 2 + 1)
    FX2: np.ndarray  # (w // 2 + 1,)
    Fm: np.ndarray  # (w // 2 + 1,)
    width: int


def band_spectra(f: np.ndarray, m: np.ndarray) -> BandSpectra:
    """f (h, w) band, m (w,) column mask (or (h, w) with equal rows) -> its BandSpectra."""
    w = f.shape[1]
    m = np.asarray(m, dtype=np.float64)
    m = m[0] if m.ndim > 1 else m if m.shape == (w,) else np.broadcast_to(m, (w,)).copy()
    n = max(float(m.sum()), 1.0)
    X = m * (f - (f * m).sum(axis=1, keepdims=True) / n)
    F = np.fft.rfft
    return BandSpectra(F(X, axis=1), F(X * X, axis=1).sum(axis=0), F(m), w)


def ncc_of_spectra(a: BandSpectra, b: BandSpectra) -> np.ndarray:
    """ncc(s) of `masked_circular_ncc` from the two sides' spectra (a: f1, m1; b: f2, m2)."""
    w = a.width
    # sum over rows of sum_u a(u) b(u + s) = irfft(sum_rows conj(F a) F b)
    num = np.fft.irfft((np.conj(a.FX) * b.FX).sum(axis=0), n=w)
    e1 = np.fft.irfft(np.conj(a.FX2) * b.Fm, n=w)  # m2 is the same in every row
    e2 = np.fft.irfft(np.conj(a.Fm) * b.FX2, n=w)
    with np.errstate(invalid="ignore", divide="ignore"):
        ncc = num / np.sqrt(np.maximum(e1 * e2, 1e-12))
    return np.nan_to_num(ncc, copy=False, nan=0.0)  # (ncc is this function's own array)


def masked_circular_ncc(f1: np.ndarray, m1: np.ndarray, f2: np.ndarray, m2: np.ndarray) -> np.ndarray:
    """ncc(s) for every circular shift s of f2 against f1 (see the module docstring); (w,).

    The masks are per column (the same in every row), and a correlation summed over the rows is
    the inverse FFT of the row sum of the cross spectra, so each of the three correlations is
    one inverse FFT of one row, and the two that involve a mask need the rows' FFT of one side
    only: 2 FFTs of each band (`band_spectra`, which the estimator keeps for its keyframe: 2 FFTs
    per frame), 3 inverse FFTs of one row instead of 3 of every row (the same sums, in another
    order)."""
    return ncc_of_spectra(band_spectra(f1, m1), band_spectra(f2, m2))


def _peak(ncc: np.ndarray) -> tuple[float, float]:
    w = ncc.shape[0]
    k = int(np.argmax(ncc))
    a, b, c = ncc[(k - 1) % w], ncc[k], ncc[(k + 1) % w]
    den = a - 2.0 * b + c
    frac = 0.5 * (a - c) / den if den < 0 else 0.0
    s = k + float(np.clip(frac, -0.5, 0.5))
    if s >= w / 2.0:
        s -= w
    return s, float(b)


def estimate_shift(f1, m1, f2, m2) -> tuple[float, float]:
    """(shift in band columns in [-w/2, w/2), peak score): f2(u + shift) ~ f1(u)."""
    return _peak(masked_circular_ncc(f1, m1, f2, m2))


class VisualYawEstimator:
    """Yaw from band shifts against a keyframe. `update(image, boxes)` -> the robot pose.

    Each frame is compared with the keyframe, not the previous frame, so sub-column errors do not
    add up frame after frame; the keyframe is renewed once the turn since it exceeds
    keyframe_deg or the match gets weak.
    """

    def __init__(self, config: EgomotionConfig = EgomotionConfig()):
        self.config = config
        self.yaw = 0.0
        self.steps = 0
        self.rejected = 0
        self.keyframes = 0
        self.last: YawStep | None = None
        self._key: tuple[BandSpectra, float] | None = None  # the keyframe's band spectra, yaw at the keyframe

    def update(self, image: np.ndarray, boxes: list[Box] = (), band: np.ndarray | None = None) -> Pose2D:
        """`band`: band_signal(image, config) computed ahead (the pipelined loop's reader thread)."""
        cfg = self.config
        H, W = image.shape[:2]
        f = band_signal(image, cfg) if band is None else band
        m = column_mask(list(boxes), W, H, cfg)
        spectra = band_spectra(f, m)
        if self._key is None:
            self._key = (spectra, self.yaw)
            self.keyframes += 1
            return Pose2D(0.0, 0.0, self.yaw)
        key, kyaw = self._key
        s, score = _peak(ncc_of_spectra(key, spectra))
        dyaw = float(np.radians(s * 360.0 / cfg.band_width_px))
        ok = score >= cfg.min_score and abs(np.degrees(kyaw + dyaw - self.yaw)) <= cfg.max_step_deg
        self.steps += 1
        if ok:
            self.yaw = kyaw + dyaw
        else:
            self.rejected += 1
        self.last = YawStep(dyaw, s * W / cfg.band_width_px, score, bool(ok))
        if not ok or abs(np.degrees(dyaw)) > cfg.keyframe_deg or score < cfg.keyframe_min_score:
            self._key = (spectra, self.yaw)
            self.keyframes += 1
        return Pose2D(0.0, 0.0, self.yaw)

    def stats(self) -> dict:
        return {"yaw_rad": round(self.yaw, 5), "steps": self.steps, "rejected_steps": self.rejected,
                "keyframes": self.keyframes}
