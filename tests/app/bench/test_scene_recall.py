"""The recall benchmark end to end on one rendered frame (the real model)."""
import pytest


@pytest.mark.model
def test_near_people_are_recalled_by_every_strategy():
    from panotrack.app.bench.scene_recall import run_recall

    report = run_recall(frames_per_band=1, bands=((2.0, 3.0),))
    (band,) = report.bands
    assert band.people == 4 and band.targets == 1
    # 2-3 m: about 170-250 px tall at full resolution; TILES (full resolution) finds them all,
    # ROI finds its target
    assert band.recall("tiles") == 1.0
    assert band.recall("roi") == 1.0
    assert band.median_error("tiles") < 0.4  # metres, from the ankle pixels through eq. 4
    # no range bias beyond the model's scatter (shoe-less cut-outs gave 1.05-1.08: ankles too high)
    assert abs(band.median_range_ratio("tiles") - 1.0) < 0.05
    doc = report.to_json()
    assert doc["bands"][0]["band_m"] == [2.0, 3.0]
    assert set(doc["detect_ms_per_frame"]) == {"full", "tiles", "roi", "roi_fixed"}
    assert set(doc["bands"][0]["median_range_ratio"]) == {"full", "tiles", "roi", "roi_fixed", "full@target"}
    assert "median range ratio" in report.table()


@pytest.mark.model
def test_the_zoomed_crop_finds_a_far_target_the_papers_fixed_crop_misses():
    """10-12 m: the target is ~35-40 px from neck to ankle; the crop zoomed by that length
    (x2.5-3, about 210x70 magnified to 576x192) finds it in most frames, the paper's 576x192
    crop at native resolution in few (measured: 4 of 4 against 1 of 4; docs/detection.md)."""
    from panotrack.app.bench.scene_recall import run_recall

    report = run_recall(frames_per_band=4, bands=((10.0, 12.0),))
    (band,) = report.bands
    assert band.targets == 4
    assert band.recall("roi") >= 0.75
    assert band.recall("roi") > band.recall("roi_fixed")


@pytest.mark.model
def test_against_fp32_reports_the_agreement_with_onnxruntime():
    """OpenVINO fp32 computes what onnxruntime fp32 computes (0.00 px measured): every detection
    pairs and the medians are far below a pixel; the reference's own agreement would be exact."""
    from panotrack.app.bench.scene_recall import run_recall
    from panotrack.pipeline.config import DetectorConfig

    report = run_recall(frames_per_band=1, bands=((2.0, 3.0),), detector=DetectorConfig(backend="openvino", precision="fp32"),
                        against_reference=True)
    ag = report.to_json()["agreement_with_onnxruntime_fp32"]
    assert ag["reference_detections"] >= 4 and ag["paired"] == ag["reference_detections"] == ag["candidate_detections"]
    assert ag["box_median_px"] < 0.05 and ag["keypoint_median_px"] < 0.05
    assert report.to_json()["backend"]["backend"] == "openvino"


@pytest.mark.model
def test_the_per_view_study_has_a_row_per_view_and_band():
    """2-3 m, one frame per view: side, back and seated people are found by TILES as the front
    ones are (the same four places in every view's frame)."""
    from panotrack.app.bench.scene_recall import run_recall

    report = run_recall(frames_per_band=1, bands=((2.0, 3.0),), views=("side", "back", "sitting"))
    assert [(b.view, b.band) for b in report.bands] == [("side", (2.0, 3.0)), ("back", (2.0, 3.0)), ("sitting", (2.0, 3.0))]
    for b in report.bands:
        assert b.people == 4 and b.recall("tiles") == 1.0, b.view
    doc = report.to_json()
    assert "bands" not in doc and [r["view"] for r in doc["views"]] == ["side", "back", "sitting"]
    assert "| sitting | 2-3 m |" in report.table()


def test_unknown_views_are_one_line(capsys):
    from panotrack.app.cli import main

    assert main(["scene-recall", "--views", "front,upside-down"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--views: unknown view upside-down; valid: front, side, back, sitting" in err[0]
