"""The MPLT baseline end to end on the project's sample panorama, with the real pose model."""
import json
import math

import pytest

from panotrack.pipeline.baselines.mplt import MPLTBaseline
from panotrack.pipeline.scenes.photo_panoramas import default_sample


@pytest.mark.model
def test_mplt_finds_people_in_all_four_views_and_keeps_a_target():
    pano = default_sample()
    base = MPLTBaseline()
    for i in range(4):
        r = base.process(pano.image, i, i / 10)
    assert r.strategy == "mplt" and r.image_size == (1920, 960)
    confirmed = [t for t in r.tracks if t.confirmed]
    bearings = [math.degrees(math.atan2(t.y, t.x)) for t in confirmed]
    # people were placed ahead (0 deg), to the left (85), behind on the seam (180) and right (-90)
    for expect in (0.0, 85.0, 180.0, -90.0):
        assert min(abs((b - expect + 180) % 360 - 180) for b in bearings) < 25, (expect, bearings)
    assert r.target_id is not None and sum(t.is_target for t in r.tracks) == 1
    # the seam person is found whole in the back view: a box that runs past W
    assert any(t.box is not None and t.box[2] > 1920 for t in confirmed)
    json.dumps(r.to_json(), allow_nan=False)  # a valid tracks JSONL line (no NaN)
    assert {"remap", "inference", "tracking", "total"} <= set(r.timing_ms)
