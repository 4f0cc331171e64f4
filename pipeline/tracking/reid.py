"""Appearance of a person from the body crop: cheap colour and texture features (CPU, ~0.1 ms).

Body crop (ref code): centred between the neck and the ankle midpoint, height
L_c = 1.25 (ankle_v - neck_v), width L_c / 4, cut with wrap across the seam. In the crop the neck
is at 0.1 L_c and the ankles at 0.9 L_c; the torso is rows 0.10-0.42 (neck to hips, anthropometric
0.82 -> 0.53 of stature) and the legs 0.42-0.90.

Features, each block an L1-normalised histogram:
  torso and legs: hue x saturation (8 x 4 bins, pixels with some saturation) and value (8 bins);
  whole body: gradient orientation (8 bins, magnitude-weighted, unsigned) -- texture.
Similarity: the mean over blocks of the Bhattacharyya coefficient sum_b sqrt(p_b q_b) (1 = same).
"""
from __future__ import annotations

import cv2
import numpy as np

from ..config import TargetConfig
from ..wrap import circular_mean_u, crop_wrap

CROP_W, CROP_H = 16, 48  # the crop is resized to this before features: constant cost
TORSO = (0.10, 0.42)
LEGS = (0.42, 0.90)
HS_BINS = (8, 4)
V_BINS = 8
GRAD_BINS = 8
_BLOCKS = (HS_BINS[0] * HS_BINS[1], V_BINS, HS_BINS[0] * HS_BINS[1], V_BINS, GRAD_BINS)
FEATURE_DIM = int(sum(_BLOCKS))
_EDGES = np.cumsum((0,) + _BLOCKS)
MIN_SATURATION = 40  # hue means nothing for grey pixels
_TORSO_ROWS = slice(int(TORSO[0] * CROP_H), int(TORSO[1] * CROP_H))
_LEGS_ROWS = slice(int(LEGS[0] * CROP_H), int(LEGS[1] * CROP_H))


def _colour_bins() -> tuple[np.ndarray, np.ndarray]:
    """Lookup tables of the colour histograms' bins, by OpenCV's 8-bit HSV values: (hue,
    saturation) -> hue x saturation bin (HS_BINS; a grey pixel, saturation < MIN_SATURATION, goes
    to the extra bin HS_BINS[0] * HS_BINS[1], dropped), value -> value bin (V_BINS)."""
    h = np.arange(256)[:, None] * HS_BINS[0] // 180
    sat = np.arange(256)[None, :]
    s_bin = np.clip((sat - MIN_SATURATION) * HS_BINS[1] // (256 - MIN_SATURATION), 0, HS_BINS[1] - 1)
    hs = np.where(sat >= MIN_SATURATION, h * HS_BINS[1] + s_bin, HS_BINS[0] * HS_BINS[1])
    return hs.astype(np.intp), (np.arange(256) * V_BINS // 256).astype(np.intp)


_HS_BIN, _V_BIN = _colour_bins()


def body_crop(image: np.ndarray, neck, ankle, config: TargetConfig = TargetConfig(), wraps: bool = True):
    """The body crop (BGR) or None when the person is too small or the pixels are unusable."""
    if neck is None or ankle is None:
        return None
    H, W = image.shape[:2]
    length = float(ankle[1]) - float(neck[1])
    if not np.isfinite(length) or length <= 0:
        return None
    ch = config.crop_height_factor * length
    cw = config.crop_width_factor * ch
    if ch < config.min_crop_px or cw < config.min_crop_px / 4.0:
        return None
    uc = circular_mean_u([neck[0], ankle[0]], W) if wraps else 0.5 * (float(neck[0]) + float(ankle[0]))
    vc = 0.5 * (float(neck[1]) + float(ankle[1]))
    w, h = max(2, int(round(cw))), max(2, int(round(ch)))
    if not wraps and (uc - w / 2 < 0 or uc + w / 2 > W):
        return None
    return crop_wrap(image, int(round(uc - w / 2.0)), int(round(vc - h / 2.0)), w, h)


def _normalised(counts: np.ndarray) -> np.ndarray:
    s = counts.sum()
    return counts / s if s > 0 else np.full(counts.size, 1.0 / counts.size)


def appearance_features(crop: np.ndarray) -> np.ndarray:
    """(FEATURE_DIM,) float: the blocks of the module docstring, each summing to 1."""
    small = cv2.resize(crop, (CROP_W, CROP_H), interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
    hs_idx = _HS_BIN[hsv[..., 0], hsv[..., 1]]  # (the tables: _colour_bins)
    v_idx = _V_BIN[hsv[..., 2]]
    nhs = HS_BINS[0] * HS_BINS[1]
    out = []
    for rows in (_TORSO_ROWS, _LEGS_ROWS):
        hs = np.bincount(hs_idx[rows].ravel(), minlength=nhs + 1)[:nhs].astype(np.float64)  # the grey bin dropped
        out.append(_normalised(hs))
        out.append(_normalised(np.bincount(v_idx[rows].ravel(), minlength=V_BINS).astype(np.float64)))
    grey = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32)
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    mag, ang = cv2.cartToPolar(gx, gy)
    g_idx = np.minimum((np.mod(ang, np.pi) * (GRAD_BINS / np.pi)).astype(np.intp), GRAD_BINS - 1)
    out.append(_normalised(np.bincount(g_idx.ravel(), weights=mag.ravel(), minlength=GRAD_BINS)))
    return np.concatenate(out)


def similarity(f: np.ndarray, g: np.ndarray) -> float:
    """Mean Bhattacharyya coefficient over the feature blocks, in [0, 1]."""
    bc = np.sqrt(np.maximum(f, 0) * np.maximum(g, 0))
    return float(np.mean(np.add.reduceat(bc, _EDGES[:-1])))


class AppearanceModel:
    """Running mean of one person's features; `trained` after `train_samples` samples."""

    def __init__(self, train_samples: int = 10, learning_rate: float = 0.05):
        self.train_samples = train_samples
        self.learning_rate = learning_rate
        self.mean: np.ndarray | None = None
        self.samples = 0

    @property
    def trained(self) -> bool:
        return self.samples >= self.train_samples

    def update(self, f: np.ndarray) -> None:
        self.samples += 1
        if self.mean is None:
            self.mean = f.copy()
            return
        # plain mean while training, then an exponential forgetting so the model follows lighting
        rate = 1.0 / self.samples if not self.trained else self.learning_rate
        self.mean = (1.0 - rate) * self.mean + rate * f

    def score(self, f: np.ndarray) -> float:
        return 0.0 if self.mean is None else similarity(self.mean, f)
