"""ROI's looks beside its target: zoom, scan strips, the schedule, the time budget (no model)."""
from __future__ import annotations

import numpy as np
import pytest

from panotrack.pipeline.config import DetectorConfig
from panotrack.pipeline.detection.looks import (
    LookBudget,
    LookHint,
    LookScheduler,
    crop_size,
    far_scan_regions,
    inside,
    looked_at,
    scan_regions,
    zoom_factor,
)

W, H = 1920, 960
CFG = DetectorConfig()  # roi_size 576x192, zoom ref 100 px, zoom in [1, 3]


def test_zoom_is_the_papers_crop_at_the_reference_length_and_magnifies_far_people():
    always = DetectorConfig(roi_zoom_from_px=0.0)  # the formula alone, from every length
    assert zoom_factor(100.0, W, always) == 1.0  # 576x192 at the reference length
    assert zoom_factor(50.0, W, always) == 2.0  # half as long (about twice as far): half the crop
    assert crop_size(always, 2.0, W, H) == (288, 96)
    assert zoom_factor(20.0, W, always) == 3.0  # clipped at roi_zoom_max
    assert crop_size(always, 3.0, W, H) == (192, 64)
    assert zoom_factor(300.0, W, always) == 1.0  # near: roi_zoom_min = 1, the paper's crop
    # a 960-wide video: pixel lengths scale with the width, so the same person gets the same zoom
    assert zoom_factor(25.0, 960, always) == 2.0


def test_by_default_only_people_beyond_about_8_m_are_magnified():
    assert zoom_factor(60.0, W, CFG) == 1.0  # ~7 m: the native crop finds them, unbiased
    assert zoom_factor(50.0, W, CFG) == 1.0  # roi_zoom_from_px itself
    assert zoom_factor(40.0, W, CFG) == 2.5  # ~10 m: 100 / 40
    assert zoom_factor(40.0, 960, CFG) == 1.0  # 40 px at W = 960 is a person at ~5 m


def test_zoom_off_or_unknown_length_is_the_papers_crop():
    off = DetectorConfig(roi_zoom_ref_px=0.0)
    assert zoom_factor(30.0, W, off) == 1.0
    for bad in (None, float("nan"), 0.0, -5.0):
        assert zoom_factor(bad, W, CFG) == 1.0


def test_a_near_person_may_get_a_larger_crop_clamped_to_the_frame():
    wide = DetectorConfig(roi_zoom_min=0.25, roi_zoom_from_px=0.0)
    z = zoom_factor(400.0, W, wide)
    assert z == 0.25
    assert crop_size(wide, z, W, H) == (1920, 768)  # 2304x768 would be wider than the frame
    assert crop_size(DetectorConfig(roi_zoom_min=0.1), 0.1, W, H) == (1920, 960)


def test_scan_strips_go_round_the_horizon_across_the_seam():
    strips = scan_regions(W, H, CFG)
    assert len(strips) == 4
    cover = np.zeros(W, int)
    for u0, v0, u1, v1 in strips:
        assert (u1 - u0, v1 - v0) == (576, 192)
        assert v0 == round(0.555 * H - 96)  # rows 437..629: the horizon band of people >= ~2.5 m
        cover[np.arange(int(u0), int(u1)) % W] += 1
    assert cover.min() == 1  # every column, the seam included (strip 0 starts at -288)
    assert (cover == 2).sum() == 4 * 96  # neighbours share 96 columns


def test_far_scan_strips_are_magnified_twice_round_the_horizon():
    strips = far_scan_regions(W, H, CFG)
    assert len(strips) == 8
    cover = np.zeros(W, int)
    for u0, v0, u1, v1 in strips:
        assert (u1 - u0, v1 - v0) == (288, 96)  # 576x192 / 2, magnified to the model input
        assert (v0, v1) == (437, 533)  # centred at 0.505 H: a person 8 m away spans ~451-525
        cover[np.arange(int(u0), int(u1)) % W] += 1
    assert cover.min() == 1 and (cover == 2).sum() == 8 * 48
    assert far_scan_regions(W, H, DetectorConfig(roi_far_scan_count=0)) == []


def test_far_strips_come_round_half_as_often_as_near_ones():
    s = LookScheduler(CFG)  # 4 near strips (period 8), 8 far strips (period 16), nobody tracked
    picks = [s.choose([], None, 1, W, H)[0].source for _ in range(48)]
    near = sum(p.startswith("scan") and int(p[4:]) < 4 for p in picks)
    far = len(picks) - near
    assert near == 24 and far == 24  # 4/8 = 8/16: the same share of the looks, each far strip half as often


def test_inside_wraps_the_seam():
    box = (-100.0, 400.0, 200.0, 600.0)
    assert inside(box, 1900.0, 500.0, W) and inside(box, 150.0, 500.0, W)
    assert not inside(box, 1700.0, 500.0, W) and not inside(box, 0.0, 700.0, W)


def test_looked_at_near_people_everywhere_far_people_only_in_a_region():
    regions = [(1800.0, 400.0, 2376.0, 592.0)]  # wraps: columns 1800..1919 and 0..455
    z = np.array([
        [300.0, 300.0, 300.0, 600.0],  # 300 px long: FULL sees them wherever they are
        [100.0, 450.0, 100.0, 520.0],  # far, inside the region across the seam
        [1000.0, 450.0, 1000.0, 520.0],  # far, nowhere looked at
        [100.0, 450.0, 100.0, 598.0],  # too short for FULL (148 px), ankle below the region
    ])
    assert looked_at(z, regions, W, 150.0).tolist() == [True, True, False, False]
    assert looked_at(z, regions, W, None).tolist() == [True] * 4  # FULL / TILES: everywhere


def _hint(i, u, extent=60.0):
    return LookHint(i, (u, 500.0), extent)


def test_schedule_alternates_bystanders_and_scan_strips_by_staleness():
    s = LookScheduler(DetectorConfig(roi_far_scan_count=0))
    hints = [_hint(1, 600.0), _hint(2, 1400.0)]
    picks = [s.choose(hints, None, 1, W, H) for _ in range(24)]
    assert all(len(p) == 1 for p in picks)
    # one look a frame for two bystanders (period 3) and four strips (period 8): each bystander's
    # position is analysed (by its own look or a strip over it) at least every 4 frames, and
    # every strip comes round within 16 frames
    for h in hints:
        frames = [i for i, p in enumerate(picks) if inside(p[0].box, *h.centre, W)]
        assert max(np.diff([-1, *frames, 24])) <= 4, (h.id, [p[0].source for p in picks])
    for k in range(4):
        frames = [i for i, p in enumerate(picks) if p[0].source == f"scan{k}"]
        assert max(np.diff([-1, *frames, 24])) <= 16, (k, [p[0].source for p in picks])


def test_schedule_skips_people_full_or_the_target_crop_already_sees():
    s = LookScheduler(CFG)
    near = LookHint(1, (600.0, 550.0), 200.0)  # FULL sees them
    beside_target = _hint(2, 1010.0)
    target_box = (700.0, 400.0, 1276.0, 592.0)
    for _ in range(5):
        chosen = s.choose([near, beside_target], target_box, 1, W, H)
        assert [c.source[:4] for c in chosen] == ["scan"]


def test_a_track_look_is_zoomed_and_wraps_the_seam():
    s = LookScheduler(DetectorConfig(roi_scan_count=0, roi_far_scan_count=0))
    (look,) = s.choose([_hint(7, 10.0, extent=40.0)], None, 1, W, H)
    u0, v0, u1, v1 = look.box
    assert look.source == "look7" and (u1 - u0, v1 - v0) == (231, 77)  # 576x192 / 2.5
    assert u0 < 0 < u1  # centred on column 10: starts left of the seam
    assert inside(look.box, 10.0, 500.0, W)
    assert s.choose([], None, 2, W, H) == []  # nothing to look at, no scan strips: no crop


def test_zero_looks_is_the_papers_roi():
    s = LookScheduler(CFG)
    assert s.choose([_hint(1, 600.0)], None, 0, W, H) == []


def test_budget_fits_looks_into_the_frame_time():
    b = LookBudget(budget_ms=50.0, max_looks=4, start=1)
    # a frame of 40 ms with 1 look and a crop batch of 2 crops in 20 ms: 10 ms per crop, 30 ms base
    assert b.observe(40.0, 1, 20.0, 2) == 2  # (50 - 30) / 10
    b2 = LookBudget(budget_ms=35.0, max_looks=4, start=1)
    assert b2.observe(40.0, 1, 20.0, 2) == 0  # over budget: no looks
    b3 = LookBudget(budget_ms=500.0, max_looks=4, start=1)
    assert b3.observe(40.0, 1, 20.0, 2) == 4  # capped at max_looks
    b4 = LookBudget(budget_ms=50.0, max_looks=4, start=1)
    assert b4.observe(float("nan"), 1, 0.0, 0) == 1  # nothing measured yet: keeps its start


@pytest.mark.parametrize("looks", [0, 1, 3])
def test_schedule_never_returns_more_crops_than_asked(looks):
    s = LookScheduler(CFG)
    hints = [_hint(i, 200.0 * i) for i in range(1, 8)]
    for _ in range(6):
        assert len(s.choose(hints, None, looks, W, H)) <= looks
