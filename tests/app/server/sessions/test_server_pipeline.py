"""The server's processor (processing.SessionPipeline) on the real model: a strategy or parameter
change at run time keeps the tracker (and its track IDs), and the analysed regions ride along."""
from __future__ import annotations

import numpy as np
import pytest

from panotrack.app.server.sessions.processing import SessionPipeline


@pytest.mark.model
def test_strategy_switch_keeps_tracker_state_and_reports_regions():
    from panotrack.pipeline.scenes.photo_panoramas import default_sample

    pano = default_sample(1280, 640).image
    p = SessionPipeline("tiles", {})
    first = [p.process(pano, i, i / 10) for i in range(3)]
    assert len(first[-1].extra["regions"]) == 3  # TILES: three tiles
    ids_before = {t.id for t in first[-1].tracks}
    assert ids_before
    tracker = p.pipeline.tracker
    p.configure(strategy="full", score_threshold=0.3)
    r = p.process(pano, 3, 0.3)
    assert r.strategy == "full" and r.extra["regions"] == []
    assert p.pipeline.tracker is tracker and p.config.detector.score_threshold == 0.3
    assert ids_before & {t.id for t in r.tracks}  # the same people keep their IDs across the switch
    p.configure(tile_overlap_px=200)  # a detector value: new estimator config, strategy kept
    r = p.process(pano, 4, 0.4)
    assert r.strategy == "full" and p.pipeline.strategy.config.tile_overlap_px == 200


@pytest.mark.model
def test_switching_to_roi_at_run_time_starts_with_the_bootstrap():
    from panotrack.pipeline.scenes.photo_panoramas import default_sample

    pano = default_sample(1280, 640).image
    p = SessionPipeline("full", {})
    assert p.process(pano, 0, 0.0).extra["bootstrap"] is False
    p.configure(strategy="roi")
    r = p.process(pano, 1, 0.1)
    # no target chosen yet: the TILES bootstrap detects, as for a session started with ROI
    assert r.strategy == "roi" and r.extra["bootstrap"] is True and len(r.extra["regions"]) == 3
