"""The composed pipeline (runner) on the simulator, and `panotrack track` on a real video with the model."""
import json
import math

import cv2
import numpy as np
import pytest

from app.bench.tracker_sim import SimStrategy, paint_people, run_sim, textured_background
from app.cli import main
from pipeline.config import PanotrackConfig
from pipeline.runner import TrackingPipeline
from pipeline.scenes.observation_sim import simulate
from pipeline.scenes.suite import get_scene


def test_pipeline_on_the_simulator_fills_the_contract():
    scene = get_scene("target_ahead")
    frames = simulate(scene, seed=1, frames=range(90))
    strategy = SimStrategy(frames)
    pipe = TrackingPipeline(PanotrackConfig(), strategy=strategy, egomotion="none")
    cam = scene.camera()
    bg = textured_background(cam.width, cam.height)
    results = [pipe.process(paint_people(bg, f.truth, cam), f.frame, f.t) for f in frames]
    last = results[-1].to_json()
    for key in ("frame", "t", "image_size", "strategy", "target_id", "tracks", "timing_ms"):
        assert key in last
    assert last["image_size"] == [1920, 960]
    assert {"detect", "egomotion", "track", "reid", "total"} <= set(last["timing_ms"])
    tr = next(t for t in last["tracks"] if t["is_target"])
    for key in ("id", "confirmed", "is_target", "x", "y", "height", "vx", "vy", "neck", "ankle", "box", "keypoints"):
        assert key in tr
    assert tr["id"] == last["target_id"] and 0.0 < tr["target_confidence"] <= 1.0
    truth = next(p for p in frames[-1].truth if p.is_target)
    assert math.hypot(tr["x"] - truth.x, tr["y"] - truth.y) < 0.3
    # the ROI steering got the target's body centre, between its neck and ankles
    u, v = strategy.targets[-1]
    assert abs(((u - truth.neck_px[0] + 960) % 1920) - 960) < 40 and truth.neck_px[1] < v < truth.ankle_px[1]
    assert pipe.summary()["frames"] == 90


class NobodyEstimator:
    """A pose model that finds nobody: what is tested is which crops the strategies ask for."""

    def infer(self, images, input_size, timing=None, source=None):
        return [[] for _ in images]


def test_switching_to_roi_at_run_time_starts_with_the_tiles_bootstrap():
    frame = np.zeros((960, 1920, 3), np.uint8)
    pipe = TrackingPipeline(estimator=NobodyEstimator(), strategy_name="full")
    first = pipe.process(frame, 0, 0.0)
    assert first.extra["bootstrap"] is False and first.regions == []
    pipe.reconfigure(strategy="roi")
    r = pipe.process(frame, 1, 0.1)
    # no target yet: ROI detects with TILES (TargetConfig.roi_bootstrap), as when it starts as ROI
    assert r.strategy == "roi" and r.extra["bootstrap"] is True and len(r.regions) == 3
    fresh = TrackingPipeline(estimator=NobodyEstimator(), strategy_name="roi").process(frame, 0, 0.0)
    assert fresh.extra["bootstrap"] is True and fresh.regions == r.regions


def test_seam_crossing_people_keep_their_ids_on_a_few_seeds():
    # the full 100-seed sweep is `panotrack bench-track` (docs/tracker.md)
    for seed in range(2):
        run = run_sim("seam_crossings", seed, appearance=False)
        assert run.seam_crossings >= 2
        assert run.seam_switches == 0, f"seed {seed}: an ID switch at the seam"
        assert run.id_switches <= 3


def test_pipeline_with_odometry_keeps_a_standing_person_still_while_the_robot_turns():
    from pipeline.tracking.odometry import LiveOdometry

    scene = get_scene("robot_turning")
    frames = simulate(scene, seed=0, frames=range(0, 300), p_false=0.0)
    odo = LiveOdometry()
    for f in frames:
        odo.push(f.t, *f.robot_pose)
    pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(frames), odometry=odo)
    blank = np.zeros((960, 1920, 3), np.uint8)
    results = [pipe.process(blank, f.frame, f.t) for f in frames]
    assert results[-1].extra["robot_pose"] == pytest.approx(list(frames[-1].robot_pose), abs=1e-3)
    turned = abs(frames[-1].robot_pose[2] - frames[0].robot_pose[2])
    assert turned > 0.5, "the scene turns the robot"
    # every person: the tracked ground position matches the truth's world position
    for p in frames[-1].truth:
        best = min(results[-1].tracks, key=lambda t: math.dist(t.extra["world"], (p.world_x, p.world_y)))
        assert math.dist(best.extra["world"], (p.world_x, p.world_y)) < 0.3
    assert pipe.summary()["egomotion"] == "odometry"


@pytest.fixture(scope="module")
def turning_video(tmp_path_factory):
    """A real panorama (package photos reprojected), the robot turning 6 px per frame."""
    from pipeline.scenes.photo_panoramas import default_sample

    img = default_sample().image
    path = tmp_path_factory.mktemp("vid") / "turn.mp4"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10, (img.shape[1], img.shape[0]))
    for k in range(10):
        vw.write(np.roll(img, 6 * k, axis=1))
    vw.release()
    return path


@pytest.mark.model
def test_track_command_on_a_real_video(turning_video, tmp_path, capsys):
    out = tmp_path / "tracks.jsonl"
    assert main(["track", str(turning_video), "--strategy", "tiles", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(lines) == summary["frames"] == 10
    assert summary["confirmed_tracks"] >= 2 and summary["target_id_changes"] == 0
    assert [p.name for p in tmp_path.iterdir()] == ["tracks.jsonl"]  # no temp file left
    # the camera turned 6 px x 9 = 10.1 deg to the left; the panorama says so
    assert math.degrees(summary["visual_yaw"]["yaw_rad"]) == pytest.approx(54 * 360 / 1920, abs=0.5)
    assert lines[-1]["target_id"] is not None
    # people stand still in the ground frame while they turn in the robot frame
    first = {t["id"]: t for t in lines[5]["tracks"]}
    for t in lines[-1]["tracks"]:
        if t["id"] in first and t["confirmed"]:
            assert math.dist(t["world"], first[t["id"]]["world"]) < 0.15


def test_track_command_bad_inputs(tmp_path, capsys):
    assert main(["track", str(tmp_path / "missing.mp4"), "--out", str(tmp_path / "t.jsonl")]) == 2
    assert "panotrack: error:" in capsys.readouterr().err
    bad = tmp_path / "odom.csv"
    bad.write_text("time,x\n1,2\n")
    video = tmp_path / "v.mp4"
    video.write_bytes(b"")
    assert main(["track", str(video), "--out", str(tmp_path / "t.jsonl"), "--odometry", str(bad)]) == 2
    assert "lacks column" in capsys.readouterr().err
    assert not (tmp_path / "t.jsonl").exists()


def test_bench_track_command_small(capsys):
    assert main(["bench-track", "--seeds", "1", "--compare-seeds", "1", "--scenes", "stand_and_go",
                 "--skip", "timing", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["seam_sweep"]["runs"] == 1 and doc["seam_sweep"]["seam_switches"] == 0
    assert set(doc["compare"]["variants"]) == {"gnn (default)", "greedy (ref code)", "gnn, ref birth rule"}
    assert main(["bench-track", "--scenes", "nowhere"]) == 2
    assert "unknown scene" in capsys.readouterr().err


@pytest.mark.model
def test_roi_boots_with_tiles_until_the_target_is_chosen(turning_video):
    from pipeline.io.sources import open_source

    pipe = TrackingPipeline(PanotrackConfig(), strategy_name="roi")
    with open_source(turning_video) as src:
        results = [pipe.process(f.image, f.index, f.t) for f in src]
    boot = [r.extra["bootstrap"] for r in results]
    chosen = next(k for k, r in enumerate(results) if r.target_id is not None)
    assert all(boot[: chosen + 1]) and not any(boot[chosen + 1:])
    assert chosen < len(results) - 1
    assert results[-1].strategy == "roi" and results[-1].target_id == results[chosen].target_id
