"""`panotrack detect` and `panotrack bench-detect` end to end (in-process), good and bad inputs."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from panotrack.app.cli import main
from panotrack.pipeline.scenes.photo_panoramas import default_sample

from fake_models import write_wrong_output_model
from media import numbered_frame, truncate, write_mjpg_avi


@pytest.fixture(scope="module")
def pano_small():
    return cv2.resize(default_sample().image, (1440, 720), interpolation=cv2.INTER_AREA)


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and err[-1].startswith("panotrack: error: ")
    assert "Traceback" not in "\n".join(err)
    return err[-1]


@pytest.mark.model
def test_detect_on_the_default_sample_prints_json(capsys):
    assert main(["detect", "--strategy", "tiles", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames_processed"] == 1 and doc["strategy"] == "tiles"
    (frame,) = doc["frames"]
    assert frame["image_size"] == [1920, 960] and len(frame["regions"]) == 3
    assert len(frame["detections"]) >= 5
    d = frame["detections"][0]
    assert {"keypoints", "box", "neck", "ankle", "bearing_deg", "x", "y", "height", "score"} <= set(d)
    assert len(d["keypoints"]) == 17


@pytest.mark.model
def test_detect_image_writes_out_file_and_overlay(tmp_path, capsys, pano_small):
    img = tmp_path / "pano.jpg"
    cv2.imwrite(str(img), pano_small)
    out, ov = tmp_path / "det.json", tmp_path / "ov.png"
    assert main(["detect", str(img), "--strategy", "full", "--out", str(out), "--overlay", str(ov)]) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed
    doc = json.loads(out.read_text())
    assert doc["frames"][0]["image_size"] == [1440, 720]
    assert cv2.imread(str(ov)).shape == (720, 1440, 3)


@pytest.mark.model
def test_detect_video_with_roi_and_a_bad_frame(tmp_path, capsys, pano_small):
    from media import corrupt_jpeg_frame

    small = cv2.resize(pano_small, (960, 480))
    video = write_mjpg_avi(tmp_path / "v.avi", [small] * 4, fps=5)
    corrupt_jpeg_frame(video, 2)
    assert main(["detect", str(video), "--strategy", "roi", "--json", "--max-frames", "3"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [f["frame"] for f in doc["frames"]] == [0, 1, 3]  # frame 2 skipped
    assert doc["frames_skipped"] == 1
    # frame 0: no target yet, only ROI's one look (a scan strip); then the target's crop and one look
    assert len(doc["frames"][0]["regions"]) == 1 and len(doc["frames"][1]["regions"]) == 2


@pytest.mark.parametrize(
    "name, data, match",
    [
        ("text.jpg", b"I am a text file", "not a readable image"),
        ("empty.mp4", b"", "empty file"),
        ("text.mp4", b"I am a text file", "cannot be opened as a video"),
    ],
)
def test_detect_bad_files_exit_2_with_one_line(tmp_path, capsys, name, data, match):
    p = tmp_path / name
    p.write_bytes(data)
    assert main(["detect", str(p)]) == 2
    assert match in error_line(capsys)


def test_detect_missing_input(tmp_path, capsys):
    assert main(["detect", str(tmp_path / "nope.mp4")]) == 2
    assert "not found" in error_line(capsys)


@pytest.mark.model
def test_detect_one_pixel_image(tmp_path, capsys):
    p = tmp_path / "dot.png"
    cv2.imwrite(str(p), np.zeros((1, 1, 3), np.uint8))
    assert main(["detect", str(p)]) == 2
    assert "1x1" in error_line(capsys)


@pytest.mark.model
def test_detect_truncated_video(tmp_path, capsys):
    frames = [cv2.resize(numbered_frame(i), (128, 64)) for i in range(20)]
    video = truncate(write_mjpg_avi(tmp_path / "cut.avi", frames), 0.5)
    assert main(["detect", str(video), "--strategy", "full"]) == 2
    assert "truncated" in error_line(capsys)


def test_detect_wrong_output_shape_model(tmp_path, capsys):
    model = write_wrong_output_model(tmp_path / "wrong.onnx", 3)
    assert main(["detect", "--model", str(model)]) == 2
    assert "expected [N, 56, anchors]" in error_line(capsys)


def test_detect_missing_model_names_the_fix(tmp_path, capsys):
    assert main(["detect", "--model", str(tmp_path / "none.onnx")]) == 2
    assert "panotrack model fetch" in error_line(capsys)


@pytest.mark.parametrize("argv, match", [
    (["detect", "--tile-input", "500x300"], "multiples of 32"),
    (["detect", "--max-frames", "0"], "--max-frames"),
    (["bench-detect", "--strategies", "fast"], "--strategies"),
])
def test_bad_options(capsys, argv, match):
    assert main(argv) == 2
    assert match in error_line(capsys)


@pytest.mark.model
def test_bench_detect_json(tmp_path, capsys, pano_small):
    img = tmp_path / "pano.png"
    cv2.imwrite(str(img), pano_small)
    md = tmp_path / "bench.md"
    assert main(["bench-detect", str(img), "--frames", "2", "--warmup", "1", "--strategies", "full,roi", "--json", "--md", str(md)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frame_size"] == [1920, 960]  # inputs are resized to the benchmark size
    names = [s["strategy"] for s in doc["strategies"]]
    assert names == ["full", "roi"]
    for s in doc["strategies"]:
        assert s["ms"]["inference"] > 0 and s["ms"]["total"] >= s["ms"]["inference"]
        assert s["fps"] == pytest.approx(1000 / s["ms"]["total"], rel=1e-2)
        assert 0 < s["model_share"] <= 1
    assert "| ROI |" in md.read_text()


@pytest.mark.model
def test_bench_detect_scene_recall_table(capsys, tmp_path):
    md = tmp_path / "b.md"
    argv = ["bench-detect", "--frames", "1", "--warmup", "0", "--strategies", "full",
            "--recall-scenes", "1", "--tile-sizes", "640x384", "--json", "--md", str(md)]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    sc = doc["scene_recall"]
    assert sc["people"] == 4 * len(sc["bands_m"])
    assert [r["detector"] for r in sc["results"]] == ["tiles 640x384", "full 640x320"]
    # near people (1-2 m) are found by TILES on rendered frames
    assert sc["results"][0]["recall_by_band"]["1-2"] >= 0.5
    assert "| tiles 640x384 |" in md.read_text()
