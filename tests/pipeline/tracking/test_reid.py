"""Re-id appearance features: the histogram bins of the module docstring, by hand and against the
formula pixel by pixel; similarity of a crop with itself."""
import cv2
import numpy as np
import pytest

from panotrack.pipeline.tracking.reid import CROP_H, CROP_W, FEATURE_DIM, appearance_features, similarity


def _features_by_formula(crop: np.ndarray) -> np.ndarray:
    """The docstring's blocks computed straight from the formulas (the reference)."""
    small = cv2.resize(crop, (CROP_W, CROP_H), interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
    h = hsv[..., 0].astype(np.intp) * 8 // 180
    sat = hsv[..., 1].astype(np.intp)
    hs_idx = h * 4 + np.clip((sat - 40) * 4 // 216, 0, 3)
    v_idx = hsv[..., 2].astype(np.intp) * 8 // 256

    def norm(c):
        c = c.astype(np.float64)
        return c / c.sum() if c.sum() > 0 else np.full(c.size, 1.0 / c.size)

    out = []
    for a, b in ((0.10, 0.42), (0.42, 0.90)):
        rows = slice(int(a * CROP_H), int(b * CROP_H))
        out.append(norm(np.bincount(hs_idx[rows][sat[rows] >= 40], minlength=32)))
        out.append(norm(np.bincount(v_idx[rows].ravel(), minlength=8)))
    grey = cv2.cvtColor(small, cv2.COLOR_BGR2GRAY).astype(np.float32)
    mag, ang = cv2.cartToPolar(cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3))
    g_idx = np.minimum((np.mod(ang, np.pi) * (8 / np.pi)).astype(np.intp), 7)
    out.append(norm(np.bincount(g_idx.ravel(), weights=mag.ravel(), minlength=8)))
    return np.concatenate(out)


def test_a_uniform_red_crop_by_hand():
    crop = np.zeros((96, 24, 3), np.uint8)
    crop[...] = (0, 0, 200)  # BGR red: OpenCV HSV (0, 255, 200)
    f = appearance_features(crop)
    assert f.shape == (FEATURE_DIM,)
    torso_hs, torso_v = f[:32], f[32:40]
    assert torso_hs[0 * 4 + 3] == 1.0 and torso_hs.sum() == 1.0  # hue bin 0, saturation bin 3
    assert torso_v[200 * 8 // 256] == 1.0  # value bin 6
    assert np.all(f[-8:] == 1.0 / 8)  # no gradient at all: the flat histogram


def test_grey_pixels_have_no_hue():
    crop = np.full((96, 24, 3), 128, np.uint8)  # saturation 0: no pixel counts for hue
    f = appearance_features(crop)
    assert np.all(f[:32] == 1.0 / 32) and f[32 + 128 * 8 // 256] == 1.0


def test_features_equal_the_formula_pixel_by_pixel():
    rng = np.random.default_rng(5)
    crops = [rng.integers(0, 256, (h, max(2, h // 4), 3), dtype=np.uint8) for h in (40, 61, 96, 150, 333)]
    crops.append(np.dstack([np.full((80, 20), 90, np.uint8), rng.integers(0, 60, (80, 20), dtype=np.uint8),
                            rng.integers(0, 256, (80, 20), dtype=np.uint8)]))  # mostly low saturation
    for crop in crops:
        assert np.array_equal(appearance_features(crop), _features_by_formula(crop))
        assert similarity(appearance_features(crop), appearance_features(crop)) == pytest.approx(1.0)
