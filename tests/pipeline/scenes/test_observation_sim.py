"""The observation simulator: noisy COCO-17 detections that follow the camera model."""
import numpy as np
import pytest

from panotrack.pipeline.scenes.observation_sim import simulate
from panotrack.pipeline.scenes.script import PersonScript, RobotPath, Scene, Stand, Walk
from panotrack.pipeline.scenes.suite import SUITE

W = 1920


def _wrap(d):
    return (np.asarray(d) + W / 2) % W - W / 2


def test_noise_free_detections_reproduce_the_truth_exactly():
    scene = SUITE["target_circles"]
    frames = simulate(scene, seed=0, noise_px=0.0, p_miss=0.0, p_false=0.0, p_ankles_hidden=0.0)
    assert len(frames) == scene.n_frames
    for fr in frames[::25]:
        (d,), (p,) = fr.detections, fr.truth
        assert abs(_wrap(d.neck[0] - p.neck_px[0])) < 1e-6 and d.neck[1] == pytest.approx(p.neck_px[1])
        assert abs(_wrap(d.ankle[0] - p.ankle_px[0])) < 1e-6 and d.ankle[1] == pytest.approx(p.ankle_px[1])
        assert (d.x, d.y, d.height) == (pytest.approx(p.x), pytest.approx(p.y), pytest.approx(p.neck_height))


def test_pixel_noise_has_the_requested_spread():
    scene = SUITE["target_ahead"]
    frames = simulate(scene, seed=3, noise_px=3.0, p_miss=0.0, p_false=0.0, p_ankles_hidden=0.0)
    # the neck is the mean of two noisy shoulders: sigma / sqrt(2) per axis
    dv = np.array([fr.detections[0].neck[1] - fr.truth[0].neck_px[1] for fr in frames])
    du = np.array([_wrap(fr.detections[0].neck[0] - fr.truth[0].neck_px[0]) for fr in frames])
    assert np.std(dv) == pytest.approx(3.0 / np.sqrt(2), rel=0.1)
    assert np.std(du) == pytest.approx(3.0 / np.sqrt(2), rel=0.1)
    assert abs(np.mean(dv)) < 0.3


def test_seam_crossing_wraps_u_and_the_box_runs_past_w():
    scene = Scene("seam", "", 6.0, (PersonScript(1, True, 1.8, 0, Walk(((-3.0, 2.0), (-3.0, -2.0)), 1.0)),), fps=10)
    frames = simulate(scene, seed=0, noise_px=0.0, p_miss=0.0, p_false=0.0, p_ankles_hidden=0.0)
    necks = np.array([fr.detections[0].neck[0] for fr in frames])
    assert necks.min() >= 0 and necks.max() < W
    assert np.any(np.abs(np.diff(necks)) > W / 2)  # u wraps from just below W to just above 0
    boxes = [fr.detections[0].box for fr in frames]
    on_seam = [b for b in boxes if b[2] > W]
    assert on_seam, "a person on the seam must be one detection with u1 > W"
    assert all(0 <= b[0] < W and b[2] - b[0] < 300 for b in boxes)
    kp = np.array([fr.detections[0].keypoints for fr in frames])
    assert kp[..., 0].min() >= 0 and kp[..., 0].max() < W


def test_miss_false_positive_and_hidden_ankle_rates():
    scene = SUITE["crowd_five"]
    frames = simulate(scene, seed=1, noise_px=1.0, p_miss=0.2, p_false=0.3, p_ankles_hidden=0.25, occlusion=False)
    n_true = sum(len(fr.truth) for fr in frames)
    n_missed = sum(len(fr.missed_ids) for fr in frames)
    n_false = sum(fr.false_positives for fr in frames)
    real = [d for fr in frames for d in fr.detections]
    assert n_missed / n_true == pytest.approx(0.2, abs=0.03)
    assert n_false / len(frames) == pytest.approx(0.3, abs=0.05)
    no_ankle = sum(d.ankle is None for d in real) / len(real)
    assert no_ankle == pytest.approx(0.25 * (1 - n_false / len(real)), abs=0.04)
    assert all(d.x is None and d.height is None for d in real if d.ankle is None)


def test_person_behind_a_nearer_one_is_missed():
    near = PersonScript(1, False, 1.8, 0, Stand(1.5, 0.0))
    far = PersonScript(2, True, 1.7, 1, Stand(4.0, 0.05))
    side = PersonScript(3, False, 1.7, 2, Stand(0.0, 4.0))
    scene = Scene("occ", "", 1.0, (near, far, side), RobotPath(), fps=5)
    frames = simulate(scene, seed=0, p_miss=0.0, p_false=0.0)
    assert all(fr.missed_ids == [2] and len(fr.detections) == 2 for fr in frames)
    assert [p.visible for p in frames[0].truth] == [True, False, True]
    # without the occlusion rule everybody is detected
    assert all(len(fr.detections) == 3 for fr in simulate(scene, seed=0, p_miss=0.0, p_false=0.0, occlusion=False))


def test_deterministic_from_seed():
    scene = SUITE["indoor_demo"]
    a = simulate(scene, seed=5, frames=range(0, 60))
    b = simulate(scene, seed=5, frames=range(0, 60))
    c = simulate(scene, seed=6, frames=range(0, 60))
    key = lambda fs: [tuple(np.round(d.keypoints.ravel(), 6)) for f in fs for d in f.detections]
    assert key(a) == key(b) and key(a) != key(c)
