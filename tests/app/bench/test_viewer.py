"""The benchmark's viewer-alone control (app/bench/viewer.py): a real headless Chromium
plays a `.viser` recording of tracker results from static files, with no panotrack server, and
the counters see it draw; the recording is long enough to outlast any baseline; "steady" needs
several good seconds in a row."""
from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

import pytest

from panotrack.app.bench import viewer as bench_viewer
from panotrack.app.bench.cores import CorePlan
from panotrack.pipeline.types import FrameResult, TrackOutput

UNPINNED = CorePlan(pipeline=(0,), browser=(0,), threads=0)


def results(n: int) -> list[FrameResult]:
    return [FrameResult(frame=i, t=i / 10, image_size=(1920, 960), strategy="roi", target_id=1,
                        tracks=[TrackOutput(id=1, confirmed=True, is_target=True, x=3.0 + 0.05 * i, y=0.0, height=1.45,
                                            vx=0.5, vy=0.0)])
            for i in range(n)]


def test_the_recording_repeats_the_run_until_it_outlasts_the_longest_baseline():
    assert bench_viewer.recording_copies(100, 10.0, 150.0) == 15  # 10 s of frames, 15 times
    assert bench_viewer.recording_copies(40, 10.0, 150.0) == 38  # 4 s: 37.5 rounded up
    assert bench_viewer.recording_copies(5000, 10.0, 150.0) == 1
    with pytest.raises(ValueError):
        bench_viewer.recording_copies(0, 10.0)


def test_steady_means_every_one_of_the_last_checks_was_fast_enough():
    history: list = []
    fast, slow = bench_viewer.DRAWING_FPS, bench_viewer.DRAWING_FPS - 1
    # the software-WebGL pattern: a few quick frames, a multi-second stall, then a steady pace
    seen = [bench_viewer._steady(history, f) for f in [fast, fast, slow, fast, fast, fast, fast]]
    assert seen == [False, False, False, False, False, False, True]


def test_a_real_browser_plays_the_recording_with_no_server(tmp_path):
    assert Path(bench_viewer.CHROMIUM).exists(), "Debian chromium is missing: run scripts/setup.sh (apt-get install chromium)"
    import cv2
    import numpy as np

    jpg = cv2.imencode(".jpg", np.full((350, 700, 3), 90, np.uint8))[1].tobytes()
    viewer = bench_viewer.RecordingViewer(tmp_path, UNPINNED, results(20), 10.0, [jpg, jpg], min_seconds=40.0)
    try:
        page = urllib.request.urlopen(viewer.url, timeout=10).read().decode()
        assert 'src="/viser/index.html?playbackPath=/recording.viser"' in page  # the counters find it by /viser/
        with viewer.playing() as drawn:
            time.sleep(2.0)
        assert drawn["box"][0] == bench_viewer.VIEWPORT["width"] // 2  # the left half, as in the viewer
        assert drawn["box"][1] == bench_viewer.VIEWPORT["height"] - bench_viewer.HEADER_PX
        # it draws the frames as they come (~10 a second here), not just the first one
        assert drawn["updates"] >= 5, json.dumps(drawn)
        assert drawn["animation_fps"] >= bench_viewer.DRAWING_FPS / 2
        assert 4 <= drawn["images"] <= 2.0 * bench_viewer.PANO_HZ + 1  # panoramas at the viewer's pace
    finally:
        viewer.close()
    assert viewer._proc.poll() is not None  # the file server's process is gone
