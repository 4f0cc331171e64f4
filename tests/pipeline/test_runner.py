"""The composed pipeline (runner) on the simulator, and `panotrack track` on a real video with the model."""
import json
import math

import cv2
import numpy as np
import pytest

from panotrack.app.bench.tracker_sim import SimStrategy, paint_people, run_sim, textured_background
from panotrack.app.cli import main
from panotrack.pipeline.config import PanotrackConfig
from panotrack.pipeline.runner import TrackingPipeline
from panotrack.pipeline.scenes.observation_sim import simulate
from panotrack.pipeline.scenes.suite import get_scene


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
    from panotrack.pipeline.tracking.odometry import LiveOdometry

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
    from panotrack.pipeline.scenes.photo_panoramas import default_sample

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
    from panotrack.pipeline.io.sources import open_source

    pipe = TrackingPipeline(PanotrackConfig(), strategy_name="roi")
    with open_source(turning_video) as src:
        results = [pipe.process(f.image, f.index, f.t) for f in src]
    boot = [r.extra["bootstrap"] for r in results]
    chosen = next(k for k, r in enumerate(results) if r.target_id is not None)
    assert all(boot[: chosen + 1]) and not any(boot[chosen + 1:])
    assert chosen < len(results) - 1
    assert results[-1].strategy == "roi" and results[-1].target_id == results[chosen].target_id


def _crowd(frames=60):
    scene = get_scene("crowd_five")
    sim = simulate(scene, seed=2, frames=range(frames))
    cam = scene.camera()
    bg = textured_background(cam.width, cam.height)
    return sim, [paint_people(bg, f.truth, cam) for f in sim]


def test_an_operator_hands_the_target_over_and_reid_learns_the_new_person():
    sim, images = _crowd()
    pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(sim), egomotion="none")
    results = [pipe.process(images[i], f.frame, f.t) for i, f in enumerate(sim[:40])]
    before = results[-1]
    assert before.target_id is not None and pipe.target.model.samples > 0
    other = next(t.id for t in before.tracks if t.confirmed and t.id != before.target_id)
    pipe.hand_over(other)
    r = pipe.process(images[40], sim[40].frame, sim[40].t)
    assert r.target_id == other and r.extra["target_handover"] == {"from": before.target_id, "to": other}
    assert [t.id for t in r.tracks if t.is_target] == [other]
    assert before.target_id in pipe.target.others  # the old target is someone else now
    assert pipe.target.model.samples == 1  # learning the new person from their own crops, from scratch
    later = [pipe.process(images[i], sim[i].frame, sim[i].t) for i in range(41, 50)]
    assert all(x.target_id == other for x in later) and "target_handover" not in later[-1].extra
    assert pipe.target.model.samples == 10 and pipe.target.handovers == 1
    # released: nobody is the target, and no rule or re-id chooses one again
    pipe.hand_over(None)
    released = [pipe.process(images[i], sim[i].frame, sim[i].t) for i in range(50, 60)]
    assert released[0].extra["target_handover"] == {"from": other, "to": None}
    assert all(x.target_id is None and x.extra["target_state"] == "released" for x in released)
    with pytest.raises(Exception, match="track_id: 999 is not tracked"):
        pipe.hand_over(999)


def test_a_snapshot_restores_the_whole_state_and_shares_the_model():
    sim, images = _crowd(50)
    estimator = object()
    pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(sim), egomotion="visual")
    pipe.estimator = estimator
    for i in range(25):
        pipe.process(images[i], sim[i].frame, sim[i].t)
    snap = pipe.snapshot()
    assert snap.estimator is estimator and snap.tracker is not pipe.tracker
    first = [pipe.process(images[i], sim[i].frame, sim[i].t).to_json() for i in range(25, 50)]
    pipe.restore(snap)
    again = [pipe.process(images[i], sim[i].frame, sim[i].t).to_json() for i in range(25, 50)]
    for a, b in zip(first, again):
        a.pop("timing_ms"), b.pop("timing_ms")
    assert again == first
    pipe.restore(snap)  # a snapshot can be used twice
    assert pipe.process(images[25], sim[25].frame, sim[25].t).target_id == first[0]["target_id"]


def test_each_track_reports_its_position_covariance_in_the_robots_axes():
    from panotrack.pipeline.tracking.ground_frame import Pose2D

    sim, images = _crowd(12)
    pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(sim), egomotion="none")
    for i in range(12):
        r = pipe.process(images[i], sim[i].frame, sim[i].t)
    tr = pipe.tracker.tracks[0]
    out = next(t for t in r.tracks if t.id == tr.id)
    assert np.ravel(out.extra["cov"]) == pytest.approx(tr.P[:2, :2].ravel(), abs=1e-5)  # no turn: the ground's axes
    pipe.pose = Pose2D(0.0, 0.0, math.pi / 2)  # turned left by 90°: x_robot = y_ground, y_robot = -x_ground
    turned = pipe._outputs([tr], pipe.target._status(None, True, False))[0].extra["cov"]
    p = tr.P[:2, :2]
    assert np.ravel(turned) == pytest.approx([p[1, 1], -p[0, 1], -p[1, 0], p[0, 0]], abs=1e-5)


def test_the_frames_outputs_in_one_array_step_equal_each_tracks_own():
    # _outputs transforms every track at once; each must equal what the track itself says, and
    # what the track alone gives
    from panotrack.pipeline.tracking.ground_frame import Pose2D

    sim, images = _crowd(12)
    pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(sim), egomotion="none")
    for i in range(12):
        pipe.process(images[i], sim[i].frame, sim[i].t)
    pipe.pose = Pose2D(0.4, -0.2, 2.5)  # a turned, moved robot
    tracks = pipe.tracker.tracks
    assert len(tracks) >= 2
    status = pipe.target._status(None, True, False)
    for tr, out in zip(tracks, pipe._outputs(tracks, status)):
        assert (out.x, out.y) == tr.robot_position(pipe.pose) and (out.vx, out.vy) == tr.robot_velocity(pipe.pose)
        assert out.to_json() == pipe._outputs([tr], status)[0].to_json()
    assert pipe._outputs([], status) == []
