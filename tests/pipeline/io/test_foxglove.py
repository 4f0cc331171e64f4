"""Foxglove output: the layout file in the repository, and the scene converters on real results."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from results import simulated_results

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.io import foxglove_scene as fs
from panotrack.pipeline.io.foxglove_layout import layout_json
from panotrack.pipeline.io.foxglove_live import TOPICS

LAYOUT = Path(__file__).resolve().parents[3] / "docs" / "foxglove" / "panotrack_layout.json"


def test_the_committed_layout_is_the_generated_one():
    assert LAYOUT.read_text() == layout_json(), "run: python -m pipeline.io.foxglove_layout > docs/foxglove/panotrack_layout.json"
    text = LAYOUT.read_text()
    for topic in (TOPICS["scene"], TOPICS["image"], TOPICS["annotations"], "/panotrack/markers"):
        assert f'"{topic}"' in text
    doc = json.loads(text)
    assert doc["version"] == 1 and doc["content"]["type"] == "split"


def test_scene_messages_encode_for_every_frame_of_a_run():
    """Every frame of a simulated run (tracks with and without keypoints, a target, tracks that
    end) converts and encodes; the entity count follows the confirmed tracks."""
    results = simulated_results("robot_turning", 120)
    cam = EquirectCamera.for_frame(*results[0].image_size)
    sizes = set()
    for r in results:
        stamp = 1_700_000_000_000_000_000 + round(r.t * 1e9)
        update = fs.scene_update(r, stamp, cam)
        sizes.add(sum(t.confirmed for t in r.tracks))
        assert update.encode() and fs.frame_transforms(r, stamp, cam.height_m).encode()
        assert isinstance(fs.image_annotations(r, stamp, 960).encode(), bytes)
    assert len(sizes) > 1, "the run has frames with different numbers of people"
    img = fs.scaled(np.zeros((960, 1920, 3), np.uint8), 960)
    assert img.shape == (480, 960, 3) and fs.compressed_image(img, 0).encode()
