"""pipeline/io/annotation_tools.py: interpolation between keyframes, prefill, exports (pure)."""
from __future__ import annotations

import numpy as np
import pytest

from panotrack.pipeline.io.annotation_tools import interpolate_annotations, interpolate_pair, prefill_from_frame_result, to_csv
from panotrack.pipeline.io.annotations import AnnotationSet, ImageInfo, PersonAnnotation

W, H = 1000, 500


def ann(frame, kp, track=1, **kw):
    return PersonAnnotation(image_id=frame, track_id=track, keypoints=np.array(kp, dtype=float).reshape(3, 3), **kw)


def aset(*anns):
    return AnnotationSet("v.mp4", images={a.image_id: ImageInfo(a.image_id, W, H, a.image_id / 10) for a in anns}, annotations=list(anns))


def test_linear_in_v_and_the_short_way_round_in_u():
    a = ann(0, [990, 100, 2, 980, 300, 2, 10, 300, 2])
    b = ann(4, [30, 140, 2, 20, 340, 2, 50, 300, 2])
    m = interpolate_pair(a, b, 1, W)
    # neck 990 -> 30 is +40 px across the seam: a quarter of the way is 1000 = column 0
    assert m.keypoints[0].tolist() == pytest.approx([0, 110, 2])
    assert m.keypoints[1].tolist() == pytest.approx([990, 310, 2])
    assert m.keypoints[2].tolist() == pytest.approx([20, 300, 2])
    assert m.keyframe is False


def test_visibility_is_the_lower_of_the_two_and_unlabelled_stays_unlabelled():
    a = ann(0, [100, 100, 2, 100, 300, 1, 0, 0, 0])
    b = ann(2, [100, 100, 2, 100, 300, 2, 120, 300, 2])
    m = interpolate_pair(a, b, 1, W)
    assert m.keypoints[:, 2].tolist() == [2, 1, 0]


def test_fills_every_gap_and_skips_gaps_next_to_out_of_view():
    s = aset(
        ann(0, [100, 100, 2] * 3, is_target=True),
        ann(10, [200, 100, 2] * 3, is_target=True),
        ann(20, [0] * 9, out_of_view=True, is_target=True),
        ann(30, [300, 100, 2] * 3, is_target=True),
    )
    out = interpolate_annotations(s)
    frames = sorted(a.image_id for a in out.annotations)
    assert frames == list(range(0, 11)) + [20, 30]
    five = next(a for a in out.annotations if a.image_id == 5)
    assert five.keypoints[0].tolist() == [150, 100, 2] and five.is_target and not five.keyframe
    assert out.images[5].t == pytest.approx(0.5) and out.images[5].width == W
    assert len(s.annotations) == 4  # the input is not modified


def test_running_again_after_a_keyframe_moved_replaces_the_old_line():
    s = interpolate_annotations(aset(ann(0, [100, 100, 2] * 3), ann(4, [140, 100, 2] * 3)))
    for a in s.annotations:
        if a.image_id == 4:
            a.keypoints[0, 0] = 180
    again = interpolate_annotations(s)
    assert len(again.annotations) == 5
    two = next(a for a in again.annotations if a.image_id == 2)
    assert two.keypoints[0, 0] == 140


def test_max_gap_and_track_selection():
    s = aset(ann(0, [100, 100, 2] * 3), ann(50, [100, 100, 2] * 3), ann(0, [5, 5, 2] * 3, track=2), ann(2, [5, 5, 2] * 3, track=2))
    assert len(interpolate_annotations(s, max_gap=10).annotations) == 4 + 1
    only2 = interpolate_annotations(s, track_ids=[2])
    assert sorted((a.track_id, a.image_id) for a in only2.annotations) == [(1, 0), (1, 50), (2, 0), (2, 1), (2, 2)]


def test_prefill_uses_ankle_keypoints_else_the_ankle_midpoint():
    kps = [[0, 0, 0]] * 17
    kps = [list(k) for k in kps]
    kps[15], kps[16] = [410, 300, 0.9], [390, 300, 0.1]  # right ankle below the threshold
    line = {"frame": 3, "tracks": [
        {"id": 4, "is_target": True, "neck": [400, 150], "ankle": [405, 300], "keypoints": kps},
        {"id": 5, "neck": None, "ankle": [600, 320], "keypoints": None},
        {"id": 6, "neck": None, "ankle": None, "keypoints": None},
    ]}
    p = prefill_from_frame_result(line)
    assert [a.track_id for a in p] == [4, 5]  # nothing to propose for track 6
    assert p[0].keypoints.tolist() == [[400, 150, 2], [410, 300, 2], [0, 0, 0]] and p[0].is_target
    assert p[1].keypoints.tolist() == [[0, 0, 0], [600, 320, 2], [600, 320, 2]]
    assert all(not a.keyframe for a in p)


def test_csv_target_only():
    s = aset(ann(0, [500, 250, 2, 500, 375, 2, 500, 375, 2], is_target=True), ann(1, [0] * 9, track=2, out_of_view=True))
    s.images[1] = ImageInfo(1, W, H)
    rows = to_csv(s, target_only=True).splitlines()
    assert len(rows) == 2
    # v = 375 of 500: phi = -45 deg, rho = 1.1 m straight ahead (u = W/2)
    assert rows[1].split(",")[-3:] == ["1.1000", "0.0000", "1.2000"]
