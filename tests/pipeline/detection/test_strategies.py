"""FULL / TILES / ROI: geometry without the model, then the real model on a panorama of real photos."""
from __future__ import annotations

import numpy as np
import pytest

from panotrack.app.bench.photo_recall import recall_panoramas, recalled, reference_people
from panotrack.pipeline.config import DetectorConfig
from panotrack.pipeline.detection.pose import PoseEstimator
from panotrack.pipeline.detection.strategies import (
    FullStrategy,
    RoiStrategy,
    TilesStrategy,
    make_strategy,
    roi_region,
    shift_skeletons,
    tile_regions,
)
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.scenes.photo_panoramas import BUS_SEAM_PERSON_X, PhotoPlacement, default_sample, load_asset, place_photos
from panotrack.pipeline.wrap import pixel_distance

from skeletons import torso

W, H = 1920, 960
CFG = DetectorConfig()
PAPER_ROI = DetectorConfig(roi_looks=0, roi_zoom_ref_px=0.0)  # the paper's ROI: one fixed 576x192 crop


# -- geometry (no model) ---------------------------------------------------------------------------
def test_tiles_cover_the_whole_circle_with_150px_overlaps_across_the_seam():
    regions = tile_regions(W, H, CFG)
    assert len(regions) == 3
    widths = {r[2] - r[0] for r in regions}
    assert widths == {W / 3 + 150}  # three equal tiles, 790 px
    assert all(r[1] == 240 and r[3] == 720 for r in regions)  # band 0.25..0.75 of H
    cover = np.zeros(W, int)
    for u0, _, u1, _ in regions:
        cover[np.arange(int(u0), int(u1)) % W] += 1
    assert cover.min() == 1  # no column missed, the seam included
    assert (cover == 2).sum() == 3 * 150  # three overlaps, one of them across the seam
    assert cover[W - 75 :].min() == 2 and cover[:75].min() == 2


def test_roi_wraps_across_the_seam_and_stays_inside_rows():
    assert roi_region((10, 480), W, H, (576, 192)) == (-278, 384, 298, 576)
    assert roi_region((1900, 950), W, H, (576, 192)) == (1612, 768, 2188, 960)
    assert roi_region((960, 0), W, H, (576, 192))[1] == 0


def test_skeletons_from_a_wrapping_crop_come_back_modulo_w():
    s = torso(70, width=10_000)  # found at column 70 of a crop starting at u = -75
    [back] = shift_skeletons([s], -75.0, 240.0, W, H, "tile0")
    assert np.all((back.keypoints[:, 0] >= 0) & (back.keypoints[:, 0] < W))
    assert back.keypoints[5, 0] == pytest.approx((70 - 15 - 75) % W)
    assert 0 <= back.box[0] < W and back.box[2] > W  # the box wraps: u1 > W
    assert back.keypoints[5, 1] == pytest.approx(450 + 240)


def test_a_batchs_skeletons_shift_in_one_step_as_one_by_one():
    # the crops of one batch, each with its own offset and name, shifted in one array step
    found = [torso(70, width=10_000), torso(500, cv=100, width=10_000), torso(20, cv=900, width=10_000)]
    before = [s.keypoints.copy() for s in found]
    du, dv, src = [-75.0, 1700.0, 1900.0], [240.0, -150.0, 200.0], ["roi", "look3", "scan1"]
    batch = shift_skeletons(found, du, dv, W, H, src)
    for s, d_u, d_v, name, got in zip(found, du, dv, src, batch):
        [want] = shift_skeletons([s], d_u, d_v, W, H, name)  # alone, with scalar offsets
        assert np.array_equal(got.keypoints, want.keypoints) and got.box == want.box
        assert (got.score, got.source) == (want.score, name)
    assert batch[1].keypoints[5, 0] == pytest.approx((500 - 15 + 1700) % W)  # past the seam: mod W
    assert batch[1].keypoints[:, 1].min() >= 0.0 and batch[2].keypoints[:, 1].max() <= H  # rows clamped
    assert 0 <= batch[1].box[0] < W and batch[1].box[2] - batch[1].box[0] == pytest.approx(60)  # width kept
    assert all(np.array_equal(s.keypoints, b) for s, b in zip(found, before))  # the inputs are untouched
    assert shift_skeletons([], 1.0, 2.0, W, H, "full") == []


def test_unknown_strategy_is_an_input_error():
    with pytest.raises(InputError, match="unknown strategy 'fast'"):
        make_strategy("fast", estimator=None)


# -- the real model ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def estimator():
    return PoseEstimator()


@pytest.fixture(scope="module")
def sample():
    return default_sample(W, H)


def found(result, u, v, tol=40.0):
    return [d for d in result.detections if d.neck is not None and pixel_distance(d.neck, (u, v), W) < tol]


@pytest.mark.model
def test_full_strategy_on_the_sample(estimator, sample):
    r = FullStrategy(estimator).detect(sample.image, sample.camera)
    assert r.strategy == "full" and r.image_size == (W, H) and r.regions == []
    assert set(r.timing_ms) == {"preprocess", "inference", "postprocess", "merge", "total"}
    assert len(r.detections) >= 2  # at 640x320 the near people are found
    assert all(d.skeleton.source == "full" for d in r.detections)


@pytest.mark.model
def test_tiles_find_more_people_and_the_person_on_the_seam_once(estimator, sample):
    full = FullStrategy(estimator).detect(sample.image, sample.camera)
    tiles = TilesStrategy(estimator).detect(sample.image, sample.camera)
    assert len(tiles.detections) > len(full.detections)
    assert len(tiles.regions) == 3 and tiles.regions[0][2] > W  # tile 0 wraps
    for d in tiles.detections:
        assert np.all((d.keypoints[:, 0] >= 0) & (d.keypoints[:, 0] < W))
    seam_photo = sample.photos[1]
    su, sv = seam_photo.to_panorama(BUS_SEAM_PERSON_X, 496)  # that person's neck in bus.jpg
    assert min(su, W - su) < 5  # the sample really puts them on the seam
    on_seam = found(tiles, su, sv)
    assert len(on_seam) == 1, [d.neck for d in tiles.detections]
    box = on_seam[0].box
    assert box[0] < W <= box[2]  # one box that runs past W, not two halves
    refs = reference_people(estimator, sample)
    assert len(refs) == 6  # two per bus.jpg copy (the others lack a confident ankle or shoulder)
    assert np.mean(recalled(tiles, refs)) >= 0.6


@pytest.mark.model
def test_roi_first_frame_full_only_then_crop_on_the_target(estimator, sample):
    roi = RoiStrategy(estimator, PAPER_ROI)
    first = roi.detect(sample.image, sample.camera)
    assert first.regions == [] and all(d.skeleton.source == "full" for d in first.detections)
    assert roi.target is not None  # the first person detected became the target
    t0 = roi.target
    second = roi.detect(sample.image, sample.camera)
    (region,) = second.regions
    assert region[2] - region[0] == 576 and region[3] - region[1] == 192
    assert pixel_distance(((region[0] + region[2]) / 2, 0), (t0[0], 0), W) < 2
    assert any(d.skeleton.source == "roi" for d in second.detections)
    assert len(second.detections) >= len(first.detections)


@pytest.mark.model
def test_roi_steered_onto_the_seam_finds_that_person_once(estimator, sample):
    roi = make_strategy("roi", estimator, PAPER_ROI)
    roi.detect(sample.image, sample.camera)
    su, sv = sample.photos[1].to_panorama(BUS_SEAM_PERSON_X, 496)
    roi.set_target((float(su), float(sv) + 40))
    r = roi.detect(sample.image, sample.camera)
    (region,) = r.regions
    assert region[0] < W < region[2]  # the crop wraps
    on_seam = found(r, su, sv)
    assert len(on_seam) == 1 and on_seam[0].skeleton.source == "roi"
    # nobody steering: the crop follows its own target (the seam person, nearest to the last position)
    assert pixel_distance(roi.target, (su, sv + 40), W) < 100
    roi.set_target(None)
    assert roi.detect(sample.image, sample.camera).regions == []


@pytest.mark.model
def test_a_person_alone_on_the_seam_is_one_detection_in_every_strategy(estimator):
    bus = load_asset("bus.jpg")
    pano = place_photos([("bus.jpg", bus, PhotoPlacement(180.0, 40.0, anchor_x=BUS_SEAM_PERSON_X))], W, H)
    su, sv = pano.photos[0].to_panorama(BUS_SEAM_PERSON_X, 496)
    tiles = TilesStrategy(estimator).detect(pano.image, pano.camera)
    assert len(found(tiles, su, sv)) == 1
    roi = RoiStrategy(estimator)
    roi.set_target((float(su), float(sv) + 40))
    assert len(found(roi.detect(pano.image, pano.camera), su, sv)) == 1


@pytest.mark.model
def test_frame_and_camera_must_agree(estimator, sample):
    from panotrack.pipeline.camera import EquirectCamera

    with pytest.raises(InputError, match="camera model is for"):
        FullStrategy(estimator).detect(sample.image, EquirectCamera(1280, 640))


@pytest.mark.model
def test_people_in_the_tile_overlaps_are_one_detection_each(estimator):
    # bus.jpg six times, 60 deg apart: three copies centred on the tile overlaps, one on the seam
    (pano,) = recall_panoramas(W, H, hfovs=(40.0,), offsets=(0.0,), copies=6)
    refs = reference_people(estimator, pano)
    r = TilesStrategy(estimator).detect(pano.image, pano.camera)
    assert all(recalled(r, refs))
    for ref in refs:
        near = [d for d in r.detections if d.neck is not None and pixel_distance(d.neck, ref.neck, W) < ref.tolerance_px]
        assert len(near) == 1, (ref.neck, [d.skeleton.source for d in near])


def test_tile_overlap_scales_with_the_frame_width():
    # 150 px is a person 1 m away in a 1920-wide panorama; at 3840 they are 300 px wide
    big = tile_regions(3840, 1920, CFG)
    assert {r[2] - r[0] for r in big} == {3840 / 3 + 300}
    small = tile_regions(960, 480, CFG)
    assert {r[2] - r[0] for r in small} == {960 / 3 + 75}


@pytest.mark.model
def test_roi_looks_at_a_far_bystander_the_papers_roi_cannot_see(estimator):
    """Rendered people 6-8 m away: ROI's crop on person 1 (the target) and one look on person 2,
    told where the tracker predicts them, finds person 2; the paper's ROI (FULL at 640x320 beside
    the target's crop) does not. The look is one more crop in the same batch, listed in regions."""
    from panotrack.app.bench.scene_recall import match, render_band_frame
    from panotrack.pipeline.detection.looks import LookHint
    from panotrack.pipeline.scenes.people import scene_people
    from panotrack.pipeline.scenes.render import PreparedCutOut

    prepared = [PreparedCutOut.of(c) for c in scene_people()]
    img, cam, truth = render_band_frame((6.0, 8.0), 0, 0, prepared)
    target, other = truth[0], truth[1]

    def centre(p):
        return (p.neck_px[0], 0.5 * (p.neck_px[1] + p.ankle_px[1]))

    found = {}
    for name, cfg in (("paper", PAPER_ROI), ("looks", DetectorConfig(roi_scan_count=0, roi_far_scan_count=0))):
        roi = RoiStrategy(estimator, cfg)
        roi.set_target(centre(target), target.ankle_px[1] - target.neck_px[1])
        roi.set_bystanders([LookHint(other.id, centre(other), other.ankle_px[1] - other.neck_px[1])])
        r = roi.detect(img, cam)
        found[name] = (set(match(r.detections, truth, W)), len(r.regions), r.full_reach_px)
    assert found["paper"][0] >= {target.id} and other.id not in found["paper"][0] and found["paper"][1] == 1
    assert found["looks"][0] >= {target.id, other.id} and found["looks"][1] == 2
    assert found["looks"][2] == 150.0  # the tracker is told that FULL saw only people >= 150 px long


def test_each_strategy_names_the_model_inputs_it_uses():
    """What PoseEstimator.prepare compiles before the first frame: FULL the 640x320 frame, TILES
    one batch of its tiles, ROI the frame and 1 .. 1 + roi_looks crops at the ROI size."""
    from panotrack.pipeline.config import DetectorConfig
    from panotrack.pipeline.detection.strategies import DEFAULT_TILE_INPUT, make_strategy

    cfg = DetectorConfig(roi_looks=1)
    assert make_strategy("full", None, cfg).model_inputs() == [(1, (640, 320))]
    assert make_strategy("tiles", None, cfg).model_inputs() == [(3, DEFAULT_TILE_INPUT)]
    assert make_strategy("roi", None, cfg).model_inputs() == [(1, (640, 320)), (1, (576, 192)), (2, (576, 192))]
