"""--backend / --precision / $PANOTRACK_BACKEND on the commands that run the model: bad values are
one line and exit 2; `track --json` reports the end-to-end frames/s and the backend;
`bench-detect --compare-backends --json` has one row per backend x precision x strategy."""
from __future__ import annotations

import json

import pytest

from panotrack.app.cli import main
from panotrack.app.server.settings import Settings
from panotrack.pipeline.errors import InputError

from media import write_mjpg_avi


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("panotrack: error: ") and "Traceback" not in "\n".join(err)
    return err[-1]


@pytest.mark.parametrize("command", [
    ["track", "in.mp4", "--out", "t.jsonl"],
    ["detect"],
    ["bench-detect"],
    ["scene-recall"],
])
@pytest.mark.parametrize("flags, message", [
    (["--backend", "tensorrt"], "--backend must be one of auto, onnxruntime, openvino, not 'tensorrt'"),
    (["--precision", "fp8"], "--precision must be one of auto, fp32, bf16, int8, not 'fp8'"),
    (["--backend", "onnxruntime", "--precision", "int8"], "onnxruntime runs fp32 only"),
    (["--backend", "onnxruntime", "--precision", "bf16"], "onnxruntime runs fp32 only"),
])
def test_bad_backend_values_are_one_line(capsys, tmp_path, monkeypatch, command, flags, message):
    monkeypatch.chdir(tmp_path)
    if command[0] == "track":
        write_mjpg_avi(tmp_path / "in.mp4", [__import__("numpy").zeros((64, 128, 3), "uint8")] * 2)
    code = main(command + flags)
    assert code == 2
    assert message in error_line(capsys)


def test_a_bad_panotrack_backend_is_one_line(capsys, monkeypatch):
    monkeypatch.setenv("PANOTRACK_BACKEND", "cuda")
    assert main(["detect"]) == 2
    assert "$PANOTRACK_BACKEND must be one of auto, onnxruntime, openvino, not 'cuda'" in error_line(capsys)


def test_the_server_setting_is_checked():
    with pytest.raises(InputError, match="--backend must be one of"):
        Settings(backend="gpu", open_default_session=False)
    with pytest.raises(InputError, match="--precision must be one of"):
        Settings(precision="half", open_default_session=False)
    assert Settings(backend="openvino", precision="fp32", open_default_session=False).backend == "openvino"


def test_the_server_passes_its_backend_to_every_session_unless_the_session_asks(monkeypatch):
    from panotrack.app.server.sessions import processing

    made = []
    monkeypatch.setattr(processing, "SessionPipeline", lambda strategy, params, model, odo: made.append(params))
    make = processing.pipeline_factory(Settings(backend="onnxruntime", open_default_session=False))
    make("roi", {})
    make("roi", {"detector.backend": "openvino", "precision": "bf16"})
    assert made == [{"detector.backend": "onnxruntime", "precision": "auto"},
                    {"detector.backend": "openvino", "precision": "bf16"}]


@pytest.mark.model
def test_track_json_reports_end_to_end_fps_and_the_backend(capsys, tmp_path):
    import cv2

    from panotrack.pipeline.scenes.photo_panoramas import default_sample

    img = cv2.resize(default_sample().image, (960, 480), interpolation=cv2.INTER_AREA)
    write_mjpg_avi(tmp_path / "v.avi", [img] * 4)
    assert main(["track", str(tmp_path / "v.avi"), "--out", str(tmp_path / "t.jsonl"), "--strategy", "roi",
                 "--backend", "onnxruntime", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 4 and doc["fps"] > 0
    assert doc["model_ms_per_frame"] > 0 and 0.0 < doc["non_model_share"] < 1.0
    assert doc["wall_ms_per_frame"] == pytest.approx(1000.0 / doc["fps"], rel=0.02)
    assert doc["backend"] == {"backend": "onnxruntime", "precision": "fp32", "device": "cpu", "threads": doc["backend"]["threads"]}
    lines = (tmp_path / "t.jsonl").read_text().splitlines()
    assert [json.loads(x)["frame"] for x in lines] == [0, 1, 2, 3]  # the pipelined loop: all, in order


@pytest.mark.model
def test_compare_backends_has_a_row_per_backend_precision_strategy(capsys):
    from panotrack.pipeline.detection import backend_choice

    assert main(["bench-detect", "--frames", "2", "--warmup", "2", "--strategies", "full,roi", "--compare-backends",
                 "--rounds", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = doc["backends"]
    want = {(be, prec, s) for be, prec in backend_choice.candidates() for s in ("full", "roi")}
    assert {(r["backend"], r["precision"], r["strategy"]) for r in rows} == want
    for r in rows:
        assert r["fps"] > 0 and {"backend", "precision", "strategy", "fps", "ratio_to_onnxruntime_fp32", "auto"} <= set(r)
        assert r["rounds"] == 2 and len(r["fps_rounds"]) == 2 and r["frames"] == 4 and r["tile_input"] is None
        lo, hi = r["ratio_spread"]
        assert lo <= r["ratio_to_onnxruntime_fp32"] <= hi  # the median of the rounds' ratios
        if (r["backend"], r["precision"]) == ("onnxruntime", "fp32"):
            assert r["ratio_to_onnxruntime_fp32"] == 1.0 and r["ratio_spread"] == [1.0, 1.0]
    assert sum(r["auto"] for r in rows) == 2  # auto is one of them, on both strategies
    assert all("backend" in t and "precision" in t for t in doc["strategies"])
