"""Soak (marked `soak`, not in the default run; about 2-4 minutes on 2 busy cores): 200 sessions
created, played to the end with the real tracker and deleted through the API. The server must
come back to its threads and keep its memory flat after warm-up (issue 16 goal: <= 50 MB growth).
`pytest -m soak -s tests/app/server/test_soak.py` prints the figures README "Reliability" quotes.
The source is a 10-frame 640x320 video with no one in it (the tracker's and the 3D view's fixed
costs per session); PANOTRACK_SOAK_SCENE=crowd_five plays a rendered scene of that size
instead (6 frames), with people, so tracks come and go in the 3D view too (about as long)."""
from __future__ import annotations

import dataclasses
import json
import os

import pytest
from fastapi.testclient import TestClient

from panotrack.app.bench.soak import run_soak
from panotrack.app.server.main import create_app

from panel_fixtures import make_video, settings_for

CYCLES = int(os.environ.get("PANOTRACK_SOAK_CYCLES", "200"))
WARMUP = 20


@pytest.mark.soak
@pytest.mark.model
def test_200_sessions_leave_memory_and_threads_flat(tmp_path):
    # the 3D view on, as `serve` runs (PANOTRACK_SOAK_VISER=0: without it)
    s = dataclasses.replace(settings_for(tmp_path), enable_viser=os.environ.get("PANOTRACK_SOAK_VISER", "1") != "0")
    scene = os.environ.get("PANOTRACK_SOAK_SCENE")
    if scene:
        from panotrack.app.cli import main

        assert main(["scene", scene, "--out", str(s.data_dirs[0]), "--size", "640x320", "--duration", "0.6",
                     "--fps", "10"]) == 0
        source, frames = f"{scene}.mp4", 6
    else:
        source, frames = make_video(s.data_dirs[0] / "short.mp4", frames=10).name, 10
    with TestClient(create_app(s), base_url="http://127.0.0.1") as c:
        report = run_soak(c, source, cycles=CYCLES, warmup=WARMUP)
    print("\nsoak:", report.summary())
    out = os.environ.get("PANOTRACK_SOAK_OUT")
    if out:
        with open(out, "w") as fh:
            json.dump(report.to_json(), fh, indent=1)
    warm, end = report.at(WARMUP), report.samples[-1]
    assert report.frames_per_cycle == frames
    assert end.rss_mb - warm.rss_mb <= 50, report.summary()
    assert end.os_threads <= warm.os_threads + 2, report.summary()
    assert end.py_threads <= report.samples[0].py_threads + 1, report.summary()
