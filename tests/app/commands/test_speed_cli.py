"""The speed work of issue 13 through the commands: the pipelined `track` loop (paced reader,
frame-only work on the reader thread) writes exactly the serial loop's tracks; `track --json`
splits the frame time into stages and names the tile input; `bench-detect --tile-input` and
`--rounds` are checked; the inference threads follow the machine's cores."""
from __future__ import annotations

import json

import numpy as np
import pytest

from panotrack.app.cli import main

from media import write_mjpg_avi


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("panotrack: error: ") and "Traceback" not in "\n".join(err)
    return err[-1]


@pytest.mark.parametrize("argv, message", [
    (["bench-detect", "--tile-input", "576x350"], "--tile-input '576x350': both sides must be positive multiples of 32"),
    (["bench-detect", "--tile-input", "wide"], "--tile-input 'wide' must look like 544x352"),
    (["bench-detect", "--tile-input", "8192x480"], "--tile-input '8192x480': each side must be at most 4096"),
    (["bench-detect", "--compare-backends", "--rounds", "0"], "--rounds must be 1..100, not 0"),
    (["track", "v.avi", "--out", "t.jsonl", "--tile-input", "500x480"], "--tile-input '500x480': both sides must be positive multiples of 32"),
])
def test_a_bad_tile_input_or_rounds_is_one_line(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    write_mjpg_avi(tmp_path / "v.avi", [np.zeros((64, 128, 3), np.uint8)] * 2)
    assert main(argv) == 2
    assert error_line(capsys) == f"panotrack: error: {message}"


@pytest.fixture(scope="module")
def turning_clip(tmp_path_factory):
    """8 frames of the sample panorama (people in it), turning 12 px per frame, 1920x960."""
    from panotrack.pipeline.scenes.photo_panoramas import default_sample

    base = default_sample().image
    return write_mjpg_avi(tmp_path_factory.mktemp("clip") / "turn.avi", [np.roll(base, 12 * k, axis=1) for k in range(8)])


def tracks_without_timings(path) -> list[dict]:
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    for d in lines:
        d.pop("timing_ms")
    return lines


@pytest.mark.model
@pytest.mark.parametrize("strategy", ["roi", "tiles", "full"])
def test_the_pipelined_loop_writes_the_serial_loops_tracks(capsys, tmp_path, turning_clip, strategy):
    runs = {}
    for prefetch in ("0", "2"):
        out = tmp_path / f"t{prefetch}.jsonl"
        assert main(["track", str(turning_clip), "--out", str(out), "--strategy", strategy, "--backend", "onnxruntime",
                     "--prefetch", prefetch, "--detections", "--json"]) == 0
        runs[prefetch] = (tracks_without_timings(out), json.loads(capsys.readouterr().out))
    (serial, doc0), (piped, doc2) = runs["0"], runs["2"]
    assert [d["frame"] for d in piped] == list(range(8))
    assert sum(len(d["detections"]) for d in piped) >= 8  # people found: the comparison compares something
    assert piped == serial  # every field but the timings, detections included
    for doc in (doc0, doc2):
        parts = doc["stage_ms_per_frame"]
        assert set(parts) == {"model", "detection_other", "egomotion", "tracker", "reid", "pipeline_other",
                              "read_wait", "emit", "loop_other", "wall", "decode"}
        assert parts["model"] == pytest.approx(doc["model_ms_per_frame"], abs=0.01)
        assert parts["wall"] == pytest.approx(doc["wall_ms_per_frame"], abs=0.01)
        assert sum(v for k, v in parts.items() if k not in ("wall", "decode")) == pytest.approx(parts["wall"], abs=0.02)
        # ROI starts on TILES (its bootstrap) until the target is chosen
        assert doc["tile_input"] == (None if strategy == "full" else "800x480")


@pytest.mark.model
def test_bench_detect_rows_name_their_tile_input(capsys):
    assert main(["bench-detect", "--frames", "1", "--warmup", "0", "--strategies", "tiles,full", "--tile-input", "576x352",
                 "--backend", "onnxruntime", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["tile_input"] == "576x352"
    assert {r["strategy"]: r["tile_input"] for r in doc["strategies"]} == {"tiles": "576x352", "full": None}


@pytest.mark.model
@pytest.mark.parametrize("backend", ["onnxruntime", "openvino"])
def test_the_inference_threads_follow_the_machines_cores(monkeypatch, backend):
    import os

    from panotrack.pipeline.config import DetectorConfig
    from panotrack.pipeline.detection.pose import PoseEstimator, available_cores

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3, 4, 5})  # a 6-core machine
    assert available_cores() == 6
    est = PoseEstimator(None, DetectorConfig(backend=backend, precision="fp32"))
    assert est.threads == 6 and est.describe()["threads"] == 6
    if backend == "onnxruntime":
        assert est.backend.session.get_session_options().intra_op_num_threads == 6
    else:
        from panotrack.pipeline.detection.backends import openvino_config

        # asked for 6; OpenVINO itself caps the threads at the cores it finds (2 on this machine)
        assert est.backend.threads == 6 and openvino_config(est.backend.threads, None)["INFERENCE_NUM_THREADS"] == 6
        req = next(iter(est.backend._compiled.values()))
        assert 1 <= req.get_compiled_model().get_property("INFERENCE_NUM_THREADS") <= 6
    # an explicit --threads wins
    assert PoseEstimator(None, DetectorConfig(backend=backend, precision="fp32", threads=1)).threads == 1
