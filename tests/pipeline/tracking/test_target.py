"""The target and its re-identification from body-crop appearance."""
import math

import cv2
import numpy as np
import pytest

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import TargetConfig, TrackerConfig
from panotrack.pipeline.tracking.reid import appearance_features, body_crop, similarity
from panotrack.pipeline.tracking.target import TargetManager
from panotrack.pipeline.tracking.tracker import Tracker
from panotrack.pipeline.types import Detection, Skeleton

CAM = EquirectCamera(1920, 960)
# (torso BGR, legs BGR, stripes): three people who look different
LOOKS = {
    "A": ((40, 40, 200), (140, 60, 20), True),  # red striped shirt, blue trousers
    "B": ((60, 180, 60), (40, 200, 230), False),  # green shirt, yellow trousers
    "C": ((200, 200, 200), (30, 30, 30), False),  # white shirt, black trousers
}


def background(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(60, 120, (60, 120, 3), dtype=np.uint8)
    return cv2.resize(small, (CAM.width, CAM.height), interpolation=cv2.INTER_LINEAR)


def paint(image: np.ndarray, x: float, y: float, look: str, h: float = 1.45) -> Detection:
    """Draw a person at robot-frame (x, y) and return its exact detection."""
    nu, nv, au, av = (float(c) for c in CAM.observe(x, y, h))
    torso, legs, stripes = LOOKS[look]
    half = max(3, int(0.14 * (av - nv)))
    hip = int(nv + 0.38 * (av - nv))
    cols = np.arange(int(nu) - half, int(nu) + half) % CAM.width
    image[int(nv):hip, cols] = torso
    if stripes:
        for r in range(int(nv), hip, 6):
            image[r:r + 2, cols] = (250, 250, 250)
    image[hip:int(av), cols] = legs
    kp = np.zeros((17, 3))
    return Detection(Skeleton(kp, (nu - half, nv - 10, nu + half, av), 0.9), neck=(nu, nv), ankle=(au, av),
                     bearing_deg=math.degrees(math.atan2(y, x)))


def test_body_crop_follows_the_reference_geometry_and_wraps():
    img = np.zeros((960, 1920, 3), np.uint8)
    img[:, :10] = 255  # right of the seam
    crop = body_crop(img, (2.0, 400.0), (1918.0, 560.0), TargetConfig())
    # height 1.25 * 160 = 200, width 50, centred on the seam: half of it white, half black
    assert crop.shape[:2] == (200, 50)
    assert 0.1 < crop[..., 0].mean() / 255 < 0.4
    assert body_crop(img, (100.0, 500.0), (100.0, 400.0)) is None  # ankles above the neck
    assert body_crop(img, None, (100.0, 600.0)) is None


def test_features_tell_people_apart():
    bg = background()
    feats = {}
    for k, look in enumerate("ABC"):
        img = bg.copy()
        d = paint(img, 3.0, 0.3 * k, look)
        feats[look] = appearance_features(body_crop(img, d.neck, d.ankle))
    img = background(1)
    d = paint(img, 2.5, -1.0, "A")
    again = appearance_features(body_crop(img, d.neck, d.ankle))
    assert similarity(feats["A"], again) > 0.85
    assert similarity(feats["A"], feats["B"]) < 0.6
    assert similarity(feats["A"], feats["C"]) < 0.6
    assert similarity(feats["A"], feats["A"]) == pytest.approx(1.0)


def _frame(t, people, tracker, manager, seed=0):
    img = background(seed)
    dets = [paint(img, x, y, look) for (x, y, look) in people]
    tracks = tracker.step(dets, t)
    return manager.update(tracks, img), tracks


def test_first_person_is_the_target_and_reid_refuses_a_stranger_then_reacquires():
    tracker = Tracker(CAM, TrackerConfig())
    manager = TargetManager(CAM, TargetConfig())
    t, dt = 0.0, 1 / 30
    # A ahead, C behind: A is detected first (C appears a few frames later)
    for k in range(40):
        people = [(3.0, -0.5 + k * 0.01, "A")] + ([(-2.5, 1.0, "C")] if k >= 3 else [])
        status, _ = _frame(t, people, tracker, manager)
        t += dt
    assert status.state == "tracking" and status.confidence > 0.8
    target_id = status.target_id
    assert manager.model.trained
    # A hides for 2 s (its track is deleted); C stays in view
    for k in range(60):
        status, tracks = _frame(t, [(-2.5, 1.0, "C")], tracker, manager)
        t += dt
    assert status.state == "lost" and status.confidence == 0.0
    assert target_id not in {tr.id for tr in tracks}
    # a stranger B shows up where A was: never the target
    for k in range(30):
        status, _ = _frame(t, [(-2.5, 1.0, "C"), (3.0, 0.0, "B")], tracker, manager)
        t += dt
        assert status.target_id is None, "a stranger must not inherit the target"
    assert manager.reid_refusals > 0
    # A comes back on the other side: the target again, under a new track id
    for k in range(20):
        status, _ = _frame(t, [(-2.5, 1.0, "C"), (3.0, 0.0, "B"), (1.0, 2.5, "A")], tracker, manager)
        t += dt
    assert status.state == "tracking"
    assert status.target_id is not None and status.target_id != target_id
    assert manager.changes == 1
    a_track = min(tracker.tracks, key=lambda tr: math.hypot(tr.x[0] - 1.0, tr.x[1] - 2.5))
    assert a_track.id == status.target_id


def test_someone_seen_with_the_target_never_inherits_it_even_if_similar():
    tracker = Tracker(CAM, TrackerConfig())
    manager = TargetManager(CAM, TargetConfig())
    t = 0.0
    # A and a look-alike A2 (same clothes) walk together for 40 frames
    for k in range(40):
        status, _ = _frame(t, [(3.0, 0.0, "A"), (-2.0, -2.0, "A")], tracker, manager)
        t += 1 / 30
    first = status.target_id
    for k in range(60):  # the real A disappears; the look-alike stays
        status, _ = _frame(t, [(-2.0, -2.0, "A")], tracker, manager)
        t += 1 / 30
    assert status.target_id in (None, first) and status.state == "lost"


def test_closest_ahead_rule():
    tracker = Tracker(CAM, TrackerConfig())
    manager = TargetManager(CAM, TargetConfig(rule="closest_ahead"))
    t = 0.0
    for k in range(10):
        # B behind (closer), C ahead at 2.5 m within 45 deg, A ahead at 2.9 m
        status, tracks = _frame(t, [(-1.5, 0.0, "B"), (2.9, 0.5, "A"), (2.5, -1.0, "C")], tracker, manager)
        t += 1 / 30
    c = min(tracks, key=lambda tr: math.hypot(tr.x[0] - 2.5, tr.x[1] + 1.0))
    assert status.target_id == c.id


def test_unknown_rule_is_a_clear_error():
    with pytest.raises(ValueError, match="target rule"):
        TargetManager(CAM, TargetConfig(rule="tallest"))


def test_first_choice_is_provisional_until_a_person_more_ahead_confirms():
    """A near bystander is confirmed first; the person straight ahead is first seen 0.2 s later
    (far people are detected less often). Within the start window the target moves to the person
    ahead, and that is not counted as a change of target."""
    tracker, manager = Tracker(CAM, TrackerConfig()), TargetManager(CAM, TargetConfig())
    ids_at = []
    for k in range(40):
        t = k / 30
        img = background(0)
        people = [(1.6, -2.2, "B")] + ([(6.5, -0.5, "A")] if k >= 6 else [])
        dets = [paint(img, x, y, look) for (x, y, look) in people]
        tracks = tracker.step(dets, t)
        status = manager.update(tracks, img, t=t)
        ids_at.append(status.target_id)
    first_id = next(i for i in ids_at if i is not None)
    final = ids_at[-1]
    assert final != first_id, "the person more nearly ahead should take the provisional target"
    ahead = [tr for tr in tracks if tr.id == final][0]
    assert ahead.x[0] > 5.0  # the far person ahead, not the bystander
    assert status.changes == 0


def test_first_choice_settles_after_the_start_window():
    """After FIRST_SETTLE_S the choice is final: a person appearing ahead later does not take it."""
    tracker, manager = Tracker(CAM, TrackerConfig()), TargetManager(CAM, TargetConfig())
    for k in range(90):
        t = k / 30
        img = background(0)
        people = [(1.6, -2.2, "B")] + ([(5.0, 0.0, "A")] if k >= 45 else [])
        tracks = tracker.step([paint(img, x, y, look) for (x, y, look) in people], t)
        status = manager.update(tracks, img, t=t)
    bystander = min(tracks, key=lambda tr: tr.born_t)
    assert status.target_id == bystander.id


def _track(tid, x, y, det, corrections=10):
    from panotrack.pipeline.tracking.tracker import TrackState

    return TrackState(tid, np.array([x, y, 0.0, 0.0, 1.45]), np.eye(5) * 0.01, born_t=0.0,
                      corrections=corrections, confirmed=True, detection=det)


def test_the_target_tracked_twice_on_one_spot_is_not_someone_else():
    """A split detection gives the target a second track 0.1 m from the first (measured: a person
    taller than the ROI crop). That twin looks like the target; had it been learnt as "another
    person who looks like the target", no track could ever inherit the target again."""
    manager = TargetManager(CAM, TargetConfig(rule="closest_ahead"))
    for k in range(40):
        img = background()
        tracks = [_track(1, 2.0, 0.0, paint(img, 2.0, 0.0, "A"))]
        if 10 <= k < 30:
            tracks.append(_track(2, 2.1, 0.05, paint(img, 2.1, 0.05, "A"), corrections=k - 9))
        status = manager.update(tracks, img)
    assert status.target_id == 1 and 2 not in manager.others
    # track 1 ends (lost far away); A comes back as track 7 while C stands by
    for k in range(20):
        img = background()
        status = manager.update([_track(7, 1.0, 2.5, paint(img, 1.0, 2.5, "A")), _track(8, -2.0, 1.0, paint(img, -2.0, 1.0, "C"))], img)
    assert status.target_id == 7 and status.state == "tracking"


def test_someone_half_a_metre_beside_the_target_is_someone_else():
    manager = TargetManager(CAM, TargetConfig(rule="closest_ahead"))
    for k in range(12):
        img = background()
        status = manager.update([_track(1, 2.0, 0.0, paint(img, 2.0, 0.0, "A")), _track(2, 2.0, 0.5, paint(img, 2.0, 0.5, "B"))], img)
    assert status.target_id == 1 and 2 in manager.others
