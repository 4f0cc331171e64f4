"""The recall benchmark end to end on one rendered frame (the real model)."""
import pytest


@pytest.mark.model
def test_near_people_are_recalled_by_every_strategy():
    from app.bench.scene_recall import run_recall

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
    assert doc["bands"][0]["band_m"] == [2.0, 3.0] and set(doc["detect_ms_per_frame"]) == {"full", "tiles", "roi"}
    assert set(doc["bands"][0]["median_range_ratio"]) == {"full", "tiles", "roi", "full@target"}
    assert "median range ratio" in report.table()
