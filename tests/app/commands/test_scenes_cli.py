"""`panotrack scene`: the suite listing, bad inputs, and (with the real model) a full render whose
people the pose model finds where the ground truth says."""
from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from panotrack.app.cli import main
from panotrack.pipeline.detection import model_store
from panotrack.pipeline.io.annotations import load_annotations
from panotrack.pipeline.scenes.suite import SUITE
from panotrack.pipeline.wrap import pixel_distance


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("panotrack: error: ")
    assert "Traceback" not in "\n".join(err)
    return err[-1]


def test_list_prints_one_scene_a_line(capsys):
    assert main(["scene", "--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split("\t")[0] for ln in lines] == list(SUITE)
    assert all(len(ln.split("\t")[1]) > 20 for ln in lines)
    assert main(["scene", "--list", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc) == len(SUITE) >= 10 and {"name", "description", "duration_s"} <= set(doc[0])


@pytest.mark.parametrize(
    "argv,message",
    [
        (["scene", "no_such_scene", "--out", "{tmp}"], "unknown scene 'no_such_scene'; valid scenes: indoor_demo"),
        (["scene", "indoor_demo", "--out", "{tmp}", "--seed", "abc"], "--seed must be an integer, got 'abc'"),
        (["scene", "indoor_demo", "--out", "{tmp}", "--seed", "-2"], "--seed must be a non-negative integer"),
        (["scene", "indoor_demo", "--out", "{tmp}", "--duration", "zero"], "--duration must be a number"),
        (["scene", "indoor_demo", "--out", "{tmp}", "--duration", "-1"], "--duration must be in (0, 600]"),
        (["scene", "indoor_demo"], "--out DIR is required"),
        (["scene"], "give a scene NAME"),
        (["scene", "indoor_demo", "--out", "{file}/sub"], "is not writable"),
    ],
)
def test_bad_input_is_one_clear_line(argv, message, tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    argv = [a.format(tmp=tmp_path / "out", file=f) for a in argv]
    assert main(argv) == 2
    assert message in error_line(capsys)
    assert not (tmp_path / "out" / "indoor_demo.mp4").exists()


def test_missing_sample_photo_names_the_fetch_command(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PANOTRACK_CACHE", str(tmp_path / "empty_cache"))
    assert main(["scene", "target_ahead", "--out", str(tmp_path / "out"), "--duration", "0.2"]) == 2
    assert "panotrack model fetch" in error_line(capsys)
    assert not list((tmp_path / "out").glob("*.mp4"))


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch) -> Path:
    """A cache with the real model and photos but no cut-outs yet (they are built by the test)."""
    real = model_store.cache_dir()
    cache = tmp_path / "cache"
    cache.mkdir()
    for sub in ("models", "assets"):
        os.symlink(real / sub, cache / sub)
    monkeypatch.setenv("PANOTRACK_CACHE", str(cache))
    return cache


@pytest.mark.model
def test_rendered_people_are_found_by_the_pose_model_at_their_ground_truth(fresh_cache, tmp_path, capsys):
    from panotrack.pipeline.camera import EquirectCamera
    from panotrack.pipeline.detection.describe import describe
    from panotrack.pipeline.detection.pose import PoseEstimator

    assert main(["scene", "indoor_demo", "--out", str(tmp_path / "out"), "--duration", "0.4", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 12 and Path(doc["video"]).name == "indoor_demo.mp4"
    people = json.loads((fresh_cache / "people" / "people.json").read_text())["people"]
    assert len(people) >= 2  # bus.jpg holds at least two whole people
    for p in people:
        assert p["neck"][1] < p["left_ankle"][1] - 200  # neck well above the ankles, high-res photo
        # the shoes are part of the person: opaque rows reach well below the ankle joints (the
        # cut used to end at the trouser hems, and the model then put rendered ankles too high)
        alpha = cv2.imread(str(fresh_cache / "people" / p["file"]), cv2.IMREAD_UNCHANGED)[..., 3]
        lowest = np.flatnonzero((alpha > 128).any(axis=1)).max()
        ankle = max(p["left_ankle"][1], p["right_ankle"][1])
        assert lowest > ankle + 0.1 * (ankle - p["neck"][1]), p["name"]
    ann = load_annotations(doc["annotations"])
    cap = cv2.VideoCapture(doc["video"])
    ok, frame = cap.read()
    assert ok
    cam = EquirectCamera(1920, 960)
    est = PoseEstimator()
    # the whole frame at full resolution: every visible person (2.4-4.7 m away) is found, neck
    # and ankles within a few pixels of the exact ground truth
    found = [describe(s, cam) for s in est.infer([frame], (1920, 960))[0]]
    for a in ann.for_frame(0):
        if a.keypoints[0, 2] != 2:
            continue
        gt = np.array(a.joint("neck"))
        d = [pixel_distance(f.neck, gt, 1920) for f in found if f.neck]
        assert d and min(d) < 12, f"person {a.track_id} not found near its neck {gt}"
