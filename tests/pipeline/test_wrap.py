"""The seam: column W is column 0 for distances, crops, boxes and means."""
import numpy as np
import pytest

from panotrack.pipeline.wrap import box_intersection_area, circular_mean_u, crop_wrap, du_wrap, pixel_distance

W = 1920


def test_pixel_distance_eq6_across_the_seam():
    assert pixel_distance((10, 100), (1910, 100), W) == pytest.approx(20.0)
    assert pixel_distance((10, 100), (1910, 130), W) == pytest.approx(np.hypot(20, 30))
    assert pixel_distance((500, 0), (600, 0), W) == pytest.approx(100.0)


def test_signed_difference():
    assert du_wrap(10, 1910, W) == pytest.approx(20.0)
    assert du_wrap(1910, 10, W) == pytest.approx(-20.0)


def test_crop_across_the_seam_holds_both_sides():
    img = np.tile(np.arange(W, dtype=np.int32), (960, 1))
    crop = crop_wrap(img, W - 50, 100, 120, 64)
    assert crop.shape == (64, 120)
    assert list(crop[0, :3]) == [W - 50, W - 49, W - 48]
    assert crop[0, 50] == 0 and crop[0, 119] == 69
    neg = crop_wrap(img, -50, 900, 120, 64)  # rows clamp into the image, columns wrap
    assert neg.shape == (64, 120) and neg[0, 0] == W - 50


def test_box_intersection_across_the_seam():
    a = (1900, 0, 1940, 10)  # wraps: columns 1900..1920 and 0..20
    b = (0, 0, 20, 10)
    assert box_intersection_area(a, b, W) == pytest.approx(200.0)
    assert box_intersection_area((100, 0, 200, 10), (300, 0, 400, 10), W) == 0.0


def test_circular_mean():
    assert circular_mean_u([1910, 10], W) == pytest.approx(0.0, abs=1e-6) or circular_mean_u([1910, 10], W) == pytest.approx(W, abs=1e-6)
    assert circular_mean_u([100, 300], W) == pytest.approx(200.0)
