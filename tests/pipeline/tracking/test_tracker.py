"""Association (GNN vs greedy, eq. 6 gate) and the tracker's life cycle and bad inputs."""
import dataclasses
import math

import numpy as np
import pytest

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import TrackerConfig
from panotrack.pipeline.tracking.association import (
    Observations,
    assign_gnn,
    assign_greedy,
    gated_costs,
    pixel_distance_matrix,
)
from panotrack.pipeline.tracking.ground_frame import Pose2D
from panotrack.pipeline.tracking.tracker import Tracker
from panotrack.pipeline.tracking.ukf import MeasurementPrediction
from panotrack.pipeline.types import Detection, Skeleton

CAM = EquirectCamera(1920, 960)


def person(x: float, y: float, h: float = 1.45, ankles: bool = True, cam: EquirectCamera = CAM) -> Detection:
    """A detection exactly where the camera model puts a person at robot-frame (x, y)."""
    nu, nv, au, av = (float(c) for c in cam.observe(x, y, h))
    kp = np.zeros((17, 3))
    box = (nu - 20.0, nv - 30.0, nu + 20.0, av + 5.0)
    return Detection(Skeleton(kp, box, 0.9), neck=(nu, nv), ankle=(au, av) if ankles else None,
                     bearing_deg=math.degrees(math.atan2(y, x)))


def prediction(necks_u, v=500.0, var=100.0):
    n = len(necks_u)
    z = np.array([[u, v, u, v + 200.0] for u in necks_u], dtype=float)
    return MeasurementPrediction(z, np.repeat(np.eye(4)[None] * var, n, axis=0), np.zeros((n, 5, 4)))


def test_pixel_distance_is_eq6_across_the_seam():
    pred = prediction([5.0])
    obs = Observations(np.array([[1915.0, 530.0, 1915.0, 730.0]]))
    d = pixel_distance_matrix(pred, obs, 1920.0)
    assert d[0, 0] == pytest.approx(math.hypot(10.0, 30.0))  # not hypot(1910, 30)
    # no neck: the ankles are compared; nothing seen: never close
    obs = Observations(np.array([[np.nan, np.nan, 12.0, 740.0], [np.nan] * 4]))
    d = pixel_distance_matrix(prediction([5.0, 900.0]), obs, 1920.0)
    assert d[0, 0] == pytest.approx(math.hypot(7.0, 40.0))
    assert d[1, 0] == pytest.approx(math.hypot(888.0, 40.0))
    assert np.isinf(d[:, 1]).all()


def test_gnn_beats_greedy_on_a_crafted_case():
    # track A at u=100, track B at u=112; detections d0 at u=110 and d1 at u=85.
    # d^2 (S = 100 I, neck and ankle u both off): A-d0 = 2, A-d1 = 4.5, B-d0 = 0.08, B-d1 = 14.58 (> 9: gated)
    pred = prediction([100.0, 112.0])
    obs = Observations(np.array([[110.0, 500.0, 110.0, 700.0], [85.0, 500.0, 85.0, 700.0]]))
    cost, allowed, _ = gated_costs(pred, obs, 1920.0, gate_px=300.0, gate_mahalanobis2=9.0)
    np.testing.assert_allclose(cost, [[2.0, 4.5], [0.08, 14.58]], atol=1e-9)
    assert not allowed[1, 1]
    # greedy takes B-d0 first (0.08), then A-d1 (4.5): fine here; make B-d0 worse than A-d0:
    pred = prediction([100.0, 122.0])
    cost, allowed, _ = gated_costs(pred, obs, 1920.0, gate_px=300.0, gate_mahalanobis2=9.0)
    np.testing.assert_allclose(cost, [[2.0, 4.5], [2.88, 27.38]], atol=1e-9)
    greedy = assign_greedy(cost, allowed)
    gnn = assign_gnn(cost, allowed, miss_cost=9.0)
    assert greedy == [(0, 0)]  # A grabs d0, B is left with nothing inside its gate
    assert sorted(gnn) == [(0, 1), (1, 0)]  # total 7.38 < 2 + miss 9
    assert sum(cost[i, j] for i, j in gnn) + 0 < cost[0, 0] + 9.0


def test_gnn_prefers_one_good_pair_and_a_miss_over_two_poor_pairs():
    cost = np.array([[0.1, 8.0], [8.5, 50.0]])
    allowed = cost <= 9.0
    assert assign_gnn(cost, allowed, miss_cost=9.0) == [(0, 0)]


def _run(tracker, frames, dt=1 / 30, t0=0.0):
    out = None
    for k, dets in enumerate(frames):
        out = tracker.step(dets, t0 + k * dt)
    return out


def test_birth_confirmation_and_deletion():
    cfg = TrackerConfig()
    tr = Tracker(CAM, cfg)
    tracks = tr.step([person(3.0, 0.5)], 0.0)
    assert len(tracks) == 1 and not tracks[0].confirmed
    tid = tracks[0].id
    # a person walking left at 1 m/s: confirmed after more than 5 corrections
    for k in range(1, 31):
        tracks = tr.step([person(3.0, 0.5 + k / 30)], k / 30)
        assert len(tracks) == 1 and tracks[0].id == tid
        assert tracks[0].confirmed == (k > cfg.confirm_after)
    assert tracks[0].x[3] > 0.4  # within 1 s it has learnt most of the velocity (1 m/s along +y)
    # then nothing: the track coasts until trace(P) >= 3, then it is deleted
    k = 31
    while tr.tracks and k < 2000:
        tr.step([], k / 30)
        k += 1
    assert tr.stats.deletions == 1 and k < 2000
    assert tr.step([person(3.0, 0.5)], k / 30)[0].id == tid + 1  # IDs are never reused


def test_no_birth_near_an_existing_track_but_a_second_person_is_born():
    tr = Tracker(CAM, TrackerConfig())
    for k in range(8):
        tr.step([person(3.0, 0.0)], k / 30)
    # a duplicate detection 2 cm away: no new track
    tr.step([person(3.0, 0.0), person(3.0, 0.02)], 8 / 30)
    assert len(tr.tracks) == 1
    # a second person 1.5 m to the side: a new track
    tr.step([person(3.0, 0.0), person(3.0, 1.5)], 9 / 30)
    assert len(tr.tracks) == 2


def test_neck_only_keeps_the_track_updating():
    tr = Tracker(CAM, TrackerConfig())
    for k in range(10):
        tr.step([person(2.5, -1.0)], k / 30)
    tid = tr.tracks[0].id
    for k in range(10, 40):
        tracks = tr.step([person(2.5, -1.0, ankles=False)], k / 30)
        assert len(tracks) == 1 and tracks[0].id == tid and tracks[0].misses == 0
    x, y = tracks[0].robot_position(Pose2D())
    assert math.hypot(x - 2.5, y + 1.0) < 0.1


def test_crossing_the_seam_keeps_the_id():
    tr = Tracker(CAM, TrackerConfig())
    ids = set()
    for k in range(90):  # walking 1 m/s across the line behind the robot, at 3 m
        y = -1.5 + k / 30
        tracks = tr.step([person(-3.0, y)], k / 30)
        ids |= {t.id for t in tracks}
    assert ids == {1}
    assert abs(tracks[0].x[3] - 1.0) < 0.2


def test_no_detections_and_empty_frames():
    tr = Tracker(CAM, TrackerConfig())
    assert tr.step([], 0.0) == []
    assert tr.step([], 0.1) == []


def test_nan_and_out_of_image_keypoints_are_rejected_and_counted():
    tr = Tracker(CAM, TrackerConfig())
    good = person(3.0, 0.0)
    bad = [
        dataclasses.replace(good, neck=(float("nan"), 400.0), ankle=None),
        dataclasses.replace(good, neck=(100.0, -50.0), ankle=(100.0, 5000.0)),
        dataclasses.replace(good, neck=(1e9, 400.0), ankle=(float("inf"), 700.0)),
    ]
    tracks = tr.step(bad, 0.0)
    assert tracks == []
    assert tr.stats.rejected_detections == 3
    assert tr.stats.rejected_keypoints == 5
    # a NaN neck with a good ankle still counts as an ankle-only observation
    tracks = tr.step([dataclasses.replace(good, neck=(float("nan"), 1.0))], 0.1)
    assert len(tracks) == 1 and np.all(np.isfinite(tracks[0].x))


def test_ankle_above_the_horizon_is_not_a_ground_position():
    tr = Tracker(CAM, TrackerConfig())
    det = dataclasses.replace(person(3.0, 0.0), ankle=(960.0, 300.0))
    tr.step([det], 0.0)
    assert tr.tracks == [] and tr.stats.rejected_keypoints == 1


def test_backwards_and_jumping_timestamps():
    tr = Tracker(CAM, TrackerConfig())
    for k in range(8):
        tr.step([person(3.0, 0.0)], k / 30)
    x_before = tr.tracks[0].x.copy()
    tr.step([person(3.0, 0.3)], 0.05)  # backwards: skipped, state untouched
    assert tr.stats.skipped_frames_time_backwards == 1
    np.testing.assert_array_equal(tr.tracks[0].x, x_before)
    tr.step([person(3.0, 0.0)], float("nan"))
    assert tr.stats.skipped_frames_time_backwards == 2
    tr.step([person(3.0, 0.0)], 7 / 30)  # same time again: update without prediction
    assert tr.stats.repeated_timestamps == 1 and len(tr.tracks) == 1
    tid = tr.tracks[0].id
    tr.step([person(-2.0, 1.0)], 100.0)  # a 100 s jump: every track re-initialised, counted
    assert tr.stats.time_jumps_reinit == 1
    assert [t.id for t in tr.tracks] == [tid + 1]
    assert all(np.all(np.isfinite(t.x)) for t in tr.tracks)


def test_ground_frame_does_not_spin_when_the_robot_turns():
    # a person standing still at world (3, 0) while the robot turns 90 deg left in 3 s
    tr = Tracker(CAM, TrackerConfig())
    for k in range(91):
        yaw = math.radians(90.0) * k / 90
        xr, yr = 3.0 * math.cos(-yaw), 3.0 * math.sin(-yaw)
        tracks = tr.step([person(xr, yr)], k / 30, Pose2D(0.0, 0.0, yaw))
    assert len(tracks) == 1
    assert np.hypot(tracks[0].x[0] - 3.0, tracks[0].x[1]) < 0.1
    assert np.hypot(*tracks[0].x[2:4]) < 0.15  # it does not "move" because the robot turned


@pytest.mark.parametrize("backend", ["batched", "filterpy"])
def test_backends_track_the_same(backend):
    tr = Tracker(CAM, TrackerConfig(backend=backend))
    for k in range(30):
        tracks = tr.step([person(-3.0, -0.5 + k / 30), person(2.0, 1.0)], k / 30)
    assert sorted(t.id for t in tracks) == [1, 2]
    by_id = {t.id: t for t in tracks}
    assert abs(by_id[1].x[1] - (-0.5 + 29 / 30)) < 0.1


def test_bad_config_names_are_clear():
    with pytest.raises(ValueError, match="association"):
        Tracker(CAM, TrackerConfig(association="hungarian?"))


def test_frames_the_detector_did_not_look_at_a_track_are_not_misses():
    """ROI looks at a far bystander only now and then: a tentative track seen every 4th frame
    survives (and is confirmed) when the frames between say "not looked at"; told that the
    detector looked everywhere, the same frames are misses and a stricter tentative limit kills it."""
    cfg = dataclasses.replace(TrackerConfig(), tentative_max_misses=3)
    nowhere = lambda z: np.zeros(len(z), dtype=bool)  # noqa: E731

    def walk(looked):
        tr = Tracker(CAM, cfg)
        for k in range(40):
            seen = k % 4 == 0
            tr.step([person(7.0, -1.0 + k / 60)] if seen else [], k / 30, looked=None if seen else looked)
        return tr

    lazy = walk(nowhere)
    (track,) = lazy.tracks
    assert track.confirmed and track.misses == 0 and track.id == 1
    assert lazy.stats.unlooked_track_frames == 30
    assert abs(track.x[1] - (-1.0 + 36 / 60)) < 0.2  # predicted on between the looks
    strict = walk(None)
    assert strict.stats.births > 1  # missed 3 frames in a row while tentative: dropped, born again
    assert strict.stats.unlooked_track_frames == 0


def test_looked_is_asked_about_the_predicted_measurements():
    tr = Tracker(CAM, TrackerConfig())
    tr.step([person(3.0, 0.0)], 0.0)
    asked = []
    tr.step([], 1 / 30, looked=lambda z: asked.append(z.copy()) or np.ones(len(z), dtype=bool))
    (z,) = asked
    assert z.shape == (1, 4) and np.allclose(z[0], CAM.observe(3.0, 0.0, 1.45), atol=2.0)
    assert tr.tracks[0].misses == 1


def test_delete_limit_grows_with_the_square_of_range_beyond_the_reference_range():
    """delete_trace x max(1, rho / ref)^2: 3 m^2 up to 4 m, 3 x (12 / 4)^2 = 27 m^2 at 12 m;
    ref = 0 is the reference code's fixed 3 m^2."""
    from panotrack.pipeline.tracking.tracker import delete_limit

    cfg = TrackerConfig()
    assert (cfg.delete_trace, cfg.delete_ref_range_m) == (3.0, 4.0)
    assert delete_limit(cfg, 1.0) == 3.0 and delete_limit(cfg, 4.0) == 3.0
    assert delete_limit(cfg, 6.0) == pytest.approx(6.75)
    assert delete_limit(cfg, 12.0) == pytest.approx(27.0)
    assert delete_limit(dataclasses.replace(cfg, delete_ref_range_m=0.0), 12.0) == 3.0
    assert delete_limit(cfg, float("nan")) == 3.0


def test_a_person_12_m_away_seen_every_fourth_frame_keeps_one_track():
    """Far away the ankle's 10 px noise (R) is metres of range, so trace(P) passes 3 m^2 between
    looks: with the fixed limit the track dies and is born again; scaled with range it lives."""
    looked_every = 4

    def run(cfg):
        tr = Tracker(CAM, cfg)
        ids = set()
        for k in range(120):
            seen = k % looked_every == 0
            tracks = tr.step([person(12.0, 0.02 * k)] if seen else [], k / 30, looked=lambda z: np.full(len(z), seen))
            ids |= {t.id for t in tracks}
        return ids, tr

    ids, tr = run(TrackerConfig())
    assert len(ids) == 1 and tr.tracks and tr.tracks[0].confirmed
    ref = dataclasses.replace(TrackerConfig(), delete_ref_range_m=0.0, measurement_ref_extent_px=0.0)
    ids_ref, tr_ref = run(ref)
    assert len(ids_ref) > 1  # the reference code's fixed limit and fixed R: born again and again


def test_observations_group_by_the_parts_they_have():
    from panotrack.pipeline.tracking.association import Observations

    nan = np.nan
    obs = Observations(np.array([[10, 20, 12, 80], [nan, nan, 300, 90], [50, 60, nan, nan], [1, 2, 3, 4]], dtype=float))
    assert obs.has_neck.tolist() == [True, False, True, True] and obs.has_ankle.tolist() == [True, True, False, True]
    assert obs.patterns == {(0, 1, 2, 3): [0, 3], (2, 3): [1], (0, 1): [2]}
    assert Observations(np.zeros((0, 4))).patterns == {}
