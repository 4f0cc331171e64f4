"""The paper's M1, M2, M3 (eq. 7-9) and the matching rule, on hand-computed cases."""
import math

import pytest

from panotrack.pipeline.scoring.evaluate import evaluate_files
from panotrack.pipeline.scoring.matching import MISSING_FRAME, NO_TARGET, OUT_OF_GATE, TRACKED, WRONG_PERSON, Gate
from panotrack.pipeline.scoring.paper_metrics import average_scores

from scoring_cases import frame_line, person, track, write_annotations, write_tracks


def _score(tmp_path, people, frames, lines, **kw):
    a = write_annotations(tmp_path / "ann.json", people, frames, target=kw.pop("target", 1))
    t = write_tracks(tmp_path / "tracks.jsonl", lines)
    return evaluate_files(t, a, kw.pop("gt_source", "exact"), **kw)


def test_switch_no_target_and_missing_frame(tmp_path):
    # Target (track 1) at (2, 0) in frames 0..4; frame 5 is an image with nobody annotated.
    people = [person(f, 1, 2.0, 0.0, target=True) for f in range(5)]
    lines = [
        frame_line(0, [track(7, 2.1, 0.0, target=True)]),  # error 0.1
        frame_line(1, [track(7, 2.0, 0.2, target=True)]),  # error 0.2
        frame_line(2, [track(8, 1.7, 0.0, target=True)]),  # new id on the target, error 0.3
        frame_line(3, [track(8, 2.0, 0.0, target=False)]),  # the tracker reports no target
        # frame 4 is not in the tracks file: lost
        frame_line(5, [track(8, 9.0, 9.0, target=True)]),  # not annotated: does not count
    ]
    e = _score(tmp_path, people, range(6), lines)
    s = e.score
    assert s.annotated_frames == 5 and s.tracked_frames == 3
    assert s.m1 == pytest.approx(3 / 5)  # eq. 7: T / F
    assert s.track_ids == [7, 8] and s.m2 == pytest.approx(1 / 2)  # eq. 8: 1 / Frag
    assert s.m3 == pytest.approx((0.1 + 0.2 + 0.3) / 3)  # eq. 9 over the tracked frames
    assert [m.status for m in s.sequence] == [TRACKED, TRACKED, TRACKED, NO_TARGET, MISSING_FRAME]
    assert s.missing_frames == [4]
    assert s.lost_reasons == {NO_TARGET: 1, MISSING_FRAME: 1}
    assert s.detection_range_m == pytest.approx(2.0)


def test_track_on_the_wrong_person_never_counts(tmp_path):
    # Target at (3, 0), another person at (3, 0.4): 7.6 deg apart, both inside the bearing gate.
    people = [person(0, 1, 3.0, 0.0, target=True), person(0, 2, 3.0, 0.4),
              person(1, 1, 3.0, 0.0, target=True), person(1, 2, 3.0, 0.4)]
    lines = [frame_line(0, [track(5, 3.0, 0.35, target=True)]),  # within the target's gate, but on person 2
             frame_line(1, [track(5, 3.0, 0.15, target=True)])]  # nearer the target: counts
    e = _score(tmp_path, people, [0, 1], lines)
    assert Gate().contains((3.0, 0.35), (3.0, 0.0))  # the gate alone would have accepted it
    assert [m.status for m in e.score.sequence] == [WRONG_PERSON, TRACKED]
    assert e.score.m1 == pytest.approx(0.5) and e.score.m3 == pytest.approx(0.15)


def test_target_id_field_is_used_when_no_track_is_flagged(tmp_path):
    people = [person(0, 1, 2.0, 0.0, target=True)]
    line = frame_line(0, [track(3, 2.0, 0.0), track(4, 2.05, 0.0)])
    line["target_id"] = 4
    e = _score(tmp_path, people, [0], [line])
    assert e.score.track_ids == [4] and e.score.m3 == pytest.approx(0.05)


def test_never_tracked_gives_m2_zero_and_no_m3(tmp_path):
    people = [person(0, 1, 2.0, 0.0, target=True), person(1, 1, 2.0, 0.0, target=True)]
    lines = [frame_line(0, []), frame_line(1, [track(1, -2.0, 0.0, target=True)])]
    s = _score(tmp_path, people, [0, 1], lines).score
    assert (s.m1, s.m2, s.m3) == (0.0, 0.0, None)
    assert [m.status for m in s.sequence] == [NO_TARGET, OUT_OF_GATE]


def test_gate_is_relative_to_distance():
    g = Gate(bearing_deg=10, range_abs_m=0.5, range_rel=0.25)
    # 8 m away: 1.5 m of range error is within 0.25 * 8 = 2 m
    assert g.contains((9.5, 0.0), (8.0, 0.0))
    assert not g.contains((10.5, 0.0), (8.0, 0.0))
    # near the robot the 0.5 m floor applies: 0.6 m off at 1.6 m is out, 0.45 m is in
    assert not g.contains((1.0, 0.0), (1.6, 0.0))
    assert g.contains((1.15, 0.0), (1.6, 0.0))
    # bearing: 12 deg off is out at any range, 8 deg in
    c, s = math.cos(math.radians(12)), math.sin(math.radians(12))
    assert not g.contains((5 * c, 5 * s), (5.0, 0.0))
    c, s = math.cos(math.radians(8)), math.sin(math.radians(8))
    assert g.contains((5 * c, 5 * s), (5.0, 0.0))
    # bearing wraps: behind the robot, -179 deg and +179 deg are 2 deg apart
    a, b = math.radians(179), math.radians(-179)
    assert g.contains((4 * math.cos(a), 4 * math.sin(a)), (4 * math.cos(b), 4 * math.sin(b)))


def test_far_target_judged_fairly(tmp_path):
    # 7 m away, the track is 1.2 m long in range: a 1 m radius would call it lost, the gate does not.
    people = [person(0, 1, 7.0, 0.0, target=True)]
    s = _score(tmp_path, people, [0], [frame_line(0, [track(1, 8.2, 0.0, target=True)])]).score
    assert s.m1 == 1.0 and s.m3 == pytest.approx(1.2)


def test_keypoint_ground_truth_is_the_camera_model(tmp_path):
    # Annotated 'position' deliberately 0.5 m off the keypoints: each source gives its own answer.
    p = person(0, 1, 3.0, 0.0, target=True)
    p.position = (3.5, 0.0)
    lines = [frame_line(0, [track(1, 3.0, 0.0, target=True)])]
    kp = _score(tmp_path, [p], [0], lines, gt_source="keypoints").score
    ex = _score(tmp_path, [p], [0], lines, gt_source="exact").score
    assert kp.m3 == pytest.approx(0.0, abs=0.01)  # neck/ankles round-trip through the camera model
    assert ex.m3 == pytest.approx(0.5, abs=1e-6)


def test_exact_falls_back_to_keypoints_without_position(tmp_path):
    p = person(0, 1, 2.0, 0.0, target=True, exact=False)
    e = _score(tmp_path, [p], [0], [frame_line(0, [track(1, 2.0, 0.0, target=True)])], gt_source="exact")
    assert e.gt.exact_fallbacks == 1 and e.score.m1 == 1.0


def test_out_of_view_frames_are_not_annotated_frames(tmp_path):
    people = [person(0, 1, 2.0, 0.0, target=True), person(1, 1, 2.0, 0.0, target=True, out_of_view=True)]
    s = _score(tmp_path, people, [0, 1], [frame_line(0, [track(1, 2.0, 0.0, target=True)]), frame_line(1, [])]).score
    assert s.annotated_frames == 1 and s.m1 == 1.0


def test_error_by_distance_bins(tmp_path):
    people = [person(0, 1, 0.5, 0.0, target=True), person(1, 1, 2.5, 0.0, target=True),
              person(2, 1, 2.7, 0.0, target=True)]
    lines = [frame_line(0, [track(1, 0.6, 0.0, target=True)]), frame_line(1, [track(1, 2.8, 0.0, target=True)]),
             frame_line(2, [])]
    s = _score(tmp_path, people, [0, 1, 2], lines).score
    assert [(b.lo_m, b.annotated, b.tracked) for b in s.bins] == [(0, 1, 1), (1, 0, 0), (2, 2, 1)]
    assert s.bins[0].mean_error_m == pytest.approx(0.1) and s.bins[2].mean_error_m == pytest.approx(0.3)
    assert s.bins[1].mean_error_m is None


def test_average_over_videos(tmp_path):
    a = _score(tmp_path, [person(0, 1, 2.0, 0.0, target=True)], [0], [frame_line(0, [track(1, 2.2, 0.0, target=True)])]).score
    b = _score(tmp_path, [person(0, 1, 2.0, 0.0, target=True)], [0], [frame_line(0, [])]).score
    avg = average_scores([a, b])
    assert avg["M1"] == pytest.approx(0.5) and avg["M2"] == pytest.approx(0.5)
    assert avg["M3"] == pytest.approx(0.2) and avg["M3_videos"] == 1  # a video never tracked has no M3
