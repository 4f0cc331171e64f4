"""Paper eq. 1: S = |B1 ∩ B2| / min(|B1|, |B2|) on the torso box, and duplicate removal, seam included."""
from __future__ import annotations

from dataclasses import replace

import pytest

from panotrack.pipeline.detection.merge import drop_cut_copies, merge_duplicates, merge_score, points_box, torso_box, torso_boxes

from skeletons import skeleton, torso

W = 1000.0


@pytest.mark.parametrize(
    "b1, b2, expected",
    [
        ((0, 0, 100, 100), (0, 0, 100, 100), 1.0),  # identical
        ((0, 0, 100, 100), (20, 20, 60, 60), 1.0),  # small box inside a big one: min() makes it 1
        ((0, 0, 100, 100), (50, 0, 150, 100), 0.5),  # half overlap: 5000 / 10000
        ((0, 0, 100, 100), (50, 50, 250, 250), 0.25),  # 50x50 / min(100x100, 200x200)
        ((0, 0, 100, 100), (200, 0, 300, 100), 0.0),  # apart
        ((980, 0, 1040, 100), (0, 0, 40, 100), 1.0),  # wrapping box holds one right of the seam
        ((980, 0, 1040, 100), (10, 0, 50, 100), 0.75),  # cols 10..40 shared: 3000 / min(6000, 4000)
        ((-20, 0, 40, 100), (10, 0, 50, 100), 0.75),  # the same box written with u0 < 0
        ((900, 0, 950, 100), (0, 0, 50, 100), 0.0),  # either side of the seam but 50 px apart
        ((0, 0, 0, 100), (0, 0, 100, 100), 0.0),  # empty box
    ],
)
def test_merge_score_on_hand_made_boxes(b1, b2, expected):
    assert merge_score(b1, b2, W) == pytest.approx(expected)
    assert merge_score(b2, b1, W) == pytest.approx(expected)  # symmetric


def test_points_box_across_the_seam_is_narrow():
    box = points_box([990, 995, 5, 12], [10, 20, 30, 40], W)
    assert box == pytest.approx((990, 10, 1012, 40))


def test_torso_box_uses_shoulders_and_hips_only():
    s = torso(500, 400, half_w=20, width=W)
    assert torso_box(s, W) == pytest.approx((480, 400, 520, 460))


def test_torso_box_falls_back_to_the_person_box():
    s = skeleton({"nose": (500, 300)}, box=(480, 290, 530, 480), width=W)
    assert torso_box(s, W) == pytest.approx((480, 290, 530, 480))


def test_the_same_person_in_two_tiles_is_kept_once_with_the_fuller_skeleton():
    whole = torso(700, width=W, source="tile1")
    # tile0 ends at the person's middle: its copy sees only the left shoulder and hip
    half = skeleton({"left_shoulder": (685, 450), "left_hip": (688, 510)}, source="tile0", score=0.95, width=W)
    kept = merge_duplicates([half, whole], W, threshold=0.9)
    assert kept == [whole]


def test_two_people_side_by_side_are_both_kept():
    a, b = torso(300, width=W, source="tile0"), torso(340, width=W, source="tile1")
    assert merge_score(torso_box(a, W), torso_box(b, W), W) < 0.9
    assert len(merge_duplicates([a, b], W)) == 2


def test_overlapping_people_in_one_crop_are_left_to_nms():
    a, b = torso(300, width=W, source="full"), torso(302, width=W, source="full")
    assert len(merge_duplicates([a, b], W)) == 2
    assert len(merge_duplicates([a, b], W, across_sources_only=False)) == 1


def test_a_person_on_the_seam_seen_by_two_crops_is_one_person():
    # One copy from the tile that crosses the seam (shoulders at 985 and 15, mapped mod W),
    # the other from the neighbouring tile, which only holds the part right of the seam.
    whole = torso(0.0, width=W, source="tile0")
    right_part = skeleton({"right_shoulder": (15, 450), "right_hip": (12, 510)}, source="tile2", width=W)
    assert torso_box(whole, W)[0] == pytest.approx(985)
    kept = merge_duplicates([right_part, whole], W)
    assert kept == [whole]


# -- copies cut by a crop border (measured case: a person at the left edge of TILES tile 1) ------
TILE_REGIONS = {"tile0": (-75, 240, 715, 720), "tile1": (565, 240, 1355, 720), "tile2": (1205, 240, 1995, 720)}


def _torso_between(u0, u1, v0, v1, source):
    return skeleton({"left_shoulder": (u0, v0), "right_shoulder": (u1, v0), "left_hip": (u0, v1), "right_hip": (u1, v1)}, source=source)


def test_the_cut_copy_at_a_tile_border_yields_to_the_whole_one():
    whole = _torso_between(556, 572, 467, 507, "tile0")  # 150 px inside tile 0
    cut = _torso_between(564, 575, 468, 504, "tile1")  # 4.5 px from tile 1's left edge
    assert merge_score(torso_box(whole, 1920), torso_box(cut, 1920), 1920) < 0.9  # eq. 1 alone keeps both
    assert drop_cut_copies([whole, cut], TILE_REGIONS, 1920, strip_px=59) == [whole]
    assert len(merge_duplicates(drop_cut_copies([whole, cut], TILE_REGIONS, 1920, 59), 1920)) == 1


def test_a_copy_at_a_border_that_nobody_else_sees_is_kept():
    cut = _torso_between(564, 575, 468, 504, "tile1")
    other = _torso_between(300, 316, 467, 507, "tile0")
    assert drop_cut_copies([cut, other], TILE_REGIONS, 1920, 59) == [cut, other]


def test_cut_copies_across_the_seam():
    # tile 0 starts at -75 (= 1845): a person at u = 1850 is whole in tile 2 and cut in tile 0
    whole = _torso_between(1842, 1858, 467, 507, "tile2")
    cut = _torso_between(1849, 1861, 468, 504, "tile0")
    assert drop_cut_copies([cut, whole], TILE_REGIONS, 1920, 59) == [whole]


def test_people_one_above_the_other_are_not_the_same_person():
    cut = _torso_between(564, 575, 400, 440, "tile1")
    whole = _torso_between(556, 572, 467, 507, "tile0")
    assert len(drop_cut_copies([whole, cut], TILE_REGIONS, 1920, 59)) == 2


# -- copies cut by the ROI crop's top or bottom (measured: a target 1.4-2 m away, 250 px tall) ----
ROI_REGION = {"roi": (677.0, 461.0, 1253.0, 653.0)}  # 576 x 192, inside the 960-px-high frame


def test_a_person_taller_than_the_roi_crop_yields_to_the_full_frame_copy():
    # measured (recede_approach, frame 9, target 1.4 m away): the crop holds thighs to shins, the
    # model puts "hips" at row 558, below the whole copy's hips at 538, and ankles on the bottom edge
    whole = skeleton({"left_shoulder": (934, 428), "right_shoulder": (978, 429), "left_hip": (938, 537), "right_hip": (972, 538),
                      "left_ankle": (960, 680), "right_ankle": (970, 681)}, source="full", box=(896, 353, 1047, 712))
    cut = skeleton({"left_hip": (934, 558), "right_hip": (988, 558.5), "left_ankle": (1005, 651), "right_ankle": (1019, 652)},
                   source="roi", box=(902, 461, 1033, 653))
    assert drop_cut_copies([whole, cut], ROI_REGION, 1920, 59, height=960, touch_px=2) == [whole]
    # without the top/bottom rule both copies survive, and eq. 1 does not merge them
    assert len(drop_cut_copies([whole, cut], ROI_REGION, 1920, 59)) == 2
    assert len(merge_duplicates([whole, cut], 1920)) == 2


def test_a_far_person_inside_the_roi_crop_is_kept_over_the_full_frame_copy():
    roi = replace(torso(960, 500, half_w=6, source="roi"), box=(945, 480, 975, 600))  # clear of both edges
    full = replace(torso(961, 501, half_w=6, source="full"), box=(944, 481, 976, 601))
    out = drop_cut_copies([roi, full], ROI_REGION, 1920, 59, height=960, touch_px=2)
    assert len(out) == 2  # nothing is cut: the paper's merge (eq. 1) decides


def test_a_crop_edge_on_the_frame_border_cuts_nobody():
    region = {"roi": (672.0, 768.0, 1248.0, 960.0)}  # clamped to the bottom of the frame
    low = replace(torso(960, 800, source="roi"), box=(900, 780, 1030, 960))
    full = replace(torso(960, 800, source="full"), box=(900, 780, 1030, 960))
    assert len(drop_cut_copies([low, full], region, 1920, 59, height=960, touch_px=2)) == 2


def test_a_close_person_cut_below_in_both_tiles_still_yields_by_the_side_rule():
    whole = _torso_between(556, 572, 467, 507, "tile0")
    cut = _torso_between(564, 575, 468, 504, "tile1")
    whole, cut = (replace(s, box=(s.box[0], s.box[1], s.box[2], 720.0)) for s in (whole, cut))  # feet below the band
    assert drop_cut_copies([whole, cut], TILE_REGIONS, 1920, 59, height=960, touch_px=2) == [whole]


def test_both_merge_steps_share_one_frames_torso_boxes():
    # a seam-crossing person seen by two tiles and a second person: the cache gives the same
    # result as computing every torso box where it is needed, and holds each skeleton's box once
    a, b = torso(1990, source="tile2", width=W), torso(1990 + 3, source="tile0", width=W)
    c = torso(400, source="tile0", width=W)
    regions = {"tile0": (-75.0, 0.0, 715.0, 480.0), "tile2": (565.0, 0.0, 1075.0, 480.0)}
    cache: dict = {}
    kept = drop_cut_copies([a, b, c], regions, W, strip_px=40.0, torso=cache)
    assert kept == drop_cut_copies([a, b, c], regions, W, strip_px=40.0)
    assert set(cache) == {id(a), id(b), id(c)} and cache[id(c)] == torso_box(c, W)
    merged = merge_duplicates(kept, W, torso=cache)
    assert merged == merge_duplicates(kept, W) and len(merged) == 2
    assert torso_boxes([a, c], W, cache=cache) == [torso_box(a, W), torso_box(c, W)] == torso_boxes([a, c], W)
