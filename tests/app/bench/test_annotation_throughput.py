"""The annotation-throughput harness (`panotrack bench-annotate`) on a tiny video in a real
browser: each workflow's keys, clicks and drags are what the protocol needs, and every workflow
ends with the same keyframes at the true pixels."""
from __future__ import annotations

import json

import pytest

from panotrack.app.bench.annotation_throughput import bench_annotate
from panotrack.pipeline.io.annotations import parse_annotations, save_annotations

from panel_fixtures import FRAMES, H, W, make_video, target_pixels, write_tracks

pytestmark = pytest.mark.browser
OFF = 12.0  # frame 20: the tracker's left ankle is this far from the truth, so it needs a drag


def truth_doc(path):
    anns = []
    for f in range(FRAMES):
        (nu, nv), (au, av) = target_pixels(f)
        left = au + 4 + (OFF if f == 20 else 0.0)
        anns.append({"image_id": f, "track_id": 1, "keypoints": [nu, nv, 2, left, av, 2, au - 4, av, 2], "is_target": True})
    doc = {"version": 0, "target_track_id": 1, "images": [{"id": f, "width": W, "height": H} for f in range(FRAMES)],
           "annotations": anns}
    return save_annotations(path, parse_annotations(doc))


def test_each_workflow_counts_what_the_protocol_takes(tmp_path, capsys):
    video = make_video(tmp_path / "data" / "walk.mp4")
    truth = truth_doc(tmp_path / "truth.json")
    tracks = write_tracks(tmp_path / "walk.tracker.jsonl", range(FRAMES), lost={15})
    result = bench_annotate(video, truth, tracks, every=10, out_dir=tmp_path / "out", frames=21)
    by = {w["workflow"]: w for w in result["workflows"]}
    # manual: V V to the keyframes 10 and 20, three clicks on each of 0, 10, 20, then I
    assert (by["manual"]["keys"], by["manual"]["clicks"], by["manual"]["drags"]) == (3, 9, 0)
    # prefill: V V, P and Enter at each keyframe, I; the one ankle that is off is dragged
    assert (by["prefill"]["keys"], by["prefill"]["clicks"], by["prefill"]["drags"]) == (9, 0, 1)
    # assisted: P, Shift+Enter, Home, space (review), Home, ] ] to frame 20, I; one drag
    assert (by["assisted"]["keys"], by["assisted"]["clicks"], by["assisted"]["drags"]) == (8, 0, 1)
    assert by["assisted"]["review_s"] == pytest.approx(21 / (10.0 * 2))
    for w in by.values():
        assert w["keyframes"] == 3 and w["annotated_frames"] == 21, w
        assert w["joint_error_px"] < 1.0, w  # every workflow ends at the true pixels
    assert by["assisted"]["actions"] < by["prefill"]["actions"] < by["manual"]["actions"]
    assert by["assisted"]["klm_s"] < by["manual"]["klm_s"]
    assert not (tmp_path / "out" / "annotations" / "walk.json").exists()  # the harness leaves no annotation behind
    json.dumps(result)
