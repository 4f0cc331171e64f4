"""Ego-motion: yaw from a shifted panorama, odometry files with bad rows, the live feed."""
import math

import cv2
import numpy as np
import pytest

from panotrack.pipeline.config import EgomotionConfig
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.tracking.egomotion import VisualYawEstimator, column_mask, estimate_shift
from panotrack.pipeline.tracking.ground_frame import Pose2D, world_to_robot
from panotrack.pipeline.tracking.odometry import CsvOdometry, LiveOdometry


def panorama(seed=0, W=1920, H=960):
    rng = np.random.default_rng(seed)
    return cv2.resize(rng.integers(0, 255, (H // 8, W // 8, 3), dtype=np.uint8), (W, H), interpolation=cv2.INTER_CUBIC)


def test_a_left_turn_is_a_shift_to_the_right_and_a_positive_yaw():
    # the camera model's own sign: a world point ahead-left; the robot turns left by 10 deg
    from panotrack.pipeline.camera import EquirectCamera

    cam = EquirectCamera(1920, 960)
    u0, _ = cam.project(*world_to_robot(Pose2D(0, 0, 0.0), 5.0, 1.0), 1.0)
    u1, _ = cam.project(*world_to_robot(Pose2D(0, 0, math.radians(10)), 5.0, 1.0), 1.0)
    assert float(u1 - u0) == pytest.approx(10 * 1920 / 360, abs=1e-6)  # content moved right
    base = panorama()
    est = VisualYawEstimator()
    est.update(base)
    pose = est.update(np.roll(base, int(round(float(u1 - u0))), axis=1))
    assert math.degrees(pose.yaw) == pytest.approx(10.0, abs=0.2)


def test_accumulated_yaw_over_a_slow_turn_across_the_seam():
    base = panorama(1)
    est = VisualYawEstimator()
    for k in range(100):  # 4 px per frame = 0.75 deg per frame, 74.25 deg in all
        pose = est.update(np.roll(base, -4 * k, axis=1))  # a right turn
    assert math.degrees(pose.yaw) == pytest.approx(-99 * 4 * 360 / 1920, abs=0.5)
    assert est.rejected == 0 and est.keyframes > 1


def test_people_moving_against_the_turn_are_masked_out():
    base = panorama(2)
    cfg = EgomotionConfig()
    person_cols = slice(900, 1100)
    a = base.copy()
    b = np.roll(base, 20, axis=1)
    # a big bright "person" who moves 60 px the other way between the frames
    a[:, person_cols] = 255
    b[:, 840:1040] = 255
    est = VisualYawEstimator(cfg)
    est.update(a, [(900, 0, 1100, 960)])
    pose = est.update(b, [(840, 0, 1040, 960)])
    assert math.degrees(pose.yaw) == pytest.approx(20 * 360 / 1920, abs=0.3)


def test_mask_wraps_across_the_seam():
    m = column_mask([(1900.0, 0.0, 1950.0, 960.0)], 1920, 960, EgomotionConfig())
    assert m[0] == 0.0 and m[-1] == 0.0 and m[256] == 1.0


def test_a_blank_image_gives_no_turn_and_is_counted():
    est = VisualYawEstimator()
    blank = np.full((960, 1920, 3), 128, np.uint8)
    est.update(blank)
    pose = est.update(blank)
    assert pose.yaw == 0.0 and est.rejected == 1


def test_shift_of_a_band_is_subpixel():
    rng = np.random.default_rng(3)
    # a smooth periodic signal shifted by 7.4 columns (Fourier shift theorem, exact on the circle)
    F = np.fft.rfft(rng.normal(size=(8, 256)), axis=1) * np.exp(-(np.arange(129) / 20.0) ** 2)
    f = np.fft.irfft(F, n=256, axis=1)
    g = np.fft.irfft(F * np.exp(-2j * np.pi * np.arange(129) * 7.4 / 256), n=256, axis=1)
    s, score = estimate_shift(f, np.ones(256), g, np.ones(256))
    assert s == pytest.approx(7.4, abs=0.1) and score > 0.95


# -- odometry ------------------------------------------------------------------------------------


def test_odometry_csv_interpolates_and_skips_bad_rows(tmp_path):
    p = tmp_path / "odom.csv"
    p.write_text(
        "t,x,y,yaw,extra\n"
        "0.0,0.0,0.0,0.0,a\n"
        "1.0,1.0,0.0,3.0,b\n"
        "oops,1,2,3,c\n"  # not a number
        "0.5,9,9,9,d\n"  # time goes backwards
        "1.5,nan,0,0,e\n"  # not finite
        "2.0,1.0,2.0,-3.0,f\n"  # yaw wraps past pi: the short way round
        "3.0,1.0\n"  # too short
    )
    odo = CsvOdometry(p)
    assert len(odo) == 3 and odo.skipped_rows == 4
    assert "line 4" in odo.messages[0]
    pose = odo.pose_at(0.5)
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((0.5, 0.0, 1.5))
    pose = odo.pose_at(1.5)  # halfway from +3.0 to -3.0 + 2 pi = 3.283
    assert pose.yaw == pytest.approx((3.0 + (2 * math.pi - 3.0)) / 2)
    assert odo.pose_at(-5).x == 0.0 and odo.pose_at(99).y == 2.0  # held outside the samples


@pytest.mark.parametrize("text,match", [
    ("", "empty"),
    ("time,x,y\n0,0,0\n", "lacks column"),
    ("t,x,y,yaw\nbad,row,is,bad\n", "no valid row"),
])
def test_odometry_csv_errors(tmp_path, text, match):
    p = tmp_path / "o.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        CsvOdometry(p)


def test_odometry_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot be read"):
        CsvOdometry(tmp_path / "nope.csv")


def test_live_odometry_feed():
    live = LiveOdometry(maxlen=3)
    assert live.pose_at(0.0) is None
    for k in range(5):
        assert live.push(k * 0.1, k * 1.0, 0.0, 0.0)
    assert not live.push(0.1, 0, 0, 0) and live.skipped_rows == 1
    assert len(live) == 3
    assert live.pose_at(0.35).x == pytest.approx(3.5)


def test_a_band_computed_ahead_gives_the_same_yaw_to_the_last_bit():
    # what the pipelined frame loop does: band_signal on the reader thread, update(..., band=)
    from panotrack.pipeline.tracking.egomotion import band_signal

    base = panorama(4)
    cfg = EgomotionConfig()
    inline, ahead = VisualYawEstimator(cfg), VisualYawEstimator(cfg)
    for k in range(40):  # 40 frames, 6 px per frame: several keyframes
        img = np.roll(base, 6 * k, axis=1)
        boxes = [(float(100 + 9 * k), 400.0, float(160 + 9 * k), 900.0)]
        a = inline.update(img, boxes)
        b = ahead.update(img, boxes, band=band_signal(img, cfg))
        assert (a.yaw, inline.last) == (b.yaw, ahead.last)
    assert inline.keyframes == ahead.keyframes > 1


def test_the_keyframe_spectra_give_the_ncc_of_the_two_bands():
    # the estimator keeps the keyframe's side (band_spectra) instead of transforming it again
    from panotrack.pipeline.tracking.egomotion import band_spectra, masked_circular_ncc, ncc_of_spectra

    rng = np.random.default_rng(5)
    f1, f2 = rng.normal(size=(2, 16, 128)).astype(np.float32)
    m1, m2 = np.ones(128), np.ones(128)
    m1[10:30], m2[50:70] = 0.0, 0.0
    want = masked_circular_ncc(f1, m1, f2, m2)
    assert np.array_equal(ncc_of_spectra(band_spectra(f1, m1), band_spectra(f2, m2)), want)
    # and what the spectra stand for: the masked normalised correlation, shift by shift
    A = m1 * (f1 - (f1 * m1).sum(axis=1, keepdims=True) / m1.sum())
    B = m2 * (f2 - (f2 * m2).sum(axis=1, keepdims=True) / m2.sum())
    for s in (0, 5, 77):
        Bs, ms = np.roll(B, -s, axis=1), np.roll(m2, -s)
        direct = (A * Bs).sum() / np.sqrt((A * A * ms).sum() * (m1 * Bs * Bs).sum())
        assert want[s] == pytest.approx(direct, rel=1e-9)


def _mask_by_index(boxes, W, H, cfg):
    """column_mask's formula one column index at a time (np.arange modulo w)."""
    w = cfg.band_width_px
    m = np.ones(w, dtype=np.float32)
    for u0, v0, u1, v1 in boxes:
        if v1 < cfg.band[0] * H or v0 > cfg.band[1] * H:
            continue
        a, b = int(np.floor(u0 * w / W)) - 1, int(np.ceil(u1 * w / W)) + 1
        m[np.arange(a, b + 1) % w] = 0.0
    return m


@pytest.mark.parametrize("boxes", [
    [(100.0, 300.0, 180.0, 700.0)],  # inside
    [(1890.0, 300.0, 1990.0, 700.0)],  # across the seam (u1 > W)
    [(-40.0, 300.0, 30.0, 700.0)],  # across the seam (u0 < 0)
    [(0.0, 300.0, 3.0, 700.0), (1919.0, 300.0, 1925.0, 700.0)],  # both edges
    [(10.0, 300.0, 1915.0, 700.0)],  # nearly the whole width
    [(-500.0, 300.0, 2500.0, 700.0)],  # wider than the panorama
    [(100.0, 10.0, 200.0, 200.0), (700.0, 900.0, 800.0, 950.0)],  # above and below the band: no mask
])
def test_column_mask_slices_equal_the_index_formula(boxes):
    cfg = EgomotionConfig()
    assert np.array_equal(column_mask(boxes, 1920, 960, cfg), _mask_by_index(boxes, 1920, 960, cfg))
