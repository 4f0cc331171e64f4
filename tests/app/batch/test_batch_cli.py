"""`panotrack batch` end to end with the real model: a folder of three small rendered scenes and
one corrupt file, through the process pool and through a local Ray; resume after a killed run;
a ROS bag as input; the progress display.

The scenes are short (12 frames at 640x320) so the suite stays fast; what is checked is the
machinery (same tracks as `track`, skip, atomicity, failures), not tracking quality.
"""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from panotrack.app.batch.inputs import expand_inputs
from panotrack.app.batch.runner import run_batch
from panotrack.app.batch.settings import BatchSettings
from panotrack.app.cli import main
from panotrack.pipeline.io.tracks_jsonl import read_tracks
from panotrack.pipeline.scenes.suite import get_scene
from panotrack.pipeline.scenes.video import render_scene

pytestmark = pytest.mark.model

SCENES = ("indoor_demo", "seam_crossings", "robot_turning")  # robot_turning: odometry CSV beside it
REPO = Path(__file__).resolve().parents[3]


def lines_without_timing(path: Path) -> list[dict]:
    out = []
    for line in path.read_text().splitlines():
        d = json.loads(line)
        d.pop("timing_ms")  # wall-clock times differ run to run; everything else is the tracker's
        out.append(d)
    return out


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A folder with three rendered scenes (mp4 + annotation json, + odometry csv) and broken.mp4."""
    d = tmp_path_factory.mktemp("dataset")
    for name in SCENES:
        scene = dataclasses.replace(get_scene(name), duration_s=1.5, fps=8.0, width=640, height=320)
        render_scene(scene, d)
    (d / "broken.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + os.urandom(4000))
    return d


@pytest.fixture(scope="module")
def track_outputs(dataset, tmp_path_factory):
    """What `panotrack track` writes for each scene (the reference the batch must equal)."""
    out = tmp_path_factory.mktemp("track")
    for name in SCENES:
        argv = ["track", str(dataset / f"{name}.mp4"), "--out", str(out / f"{name}.jsonl")]
        odo = dataset / f"{name}.odometry.csv"
        if odo.is_file():
            argv += ["--odometry", str(odo)]
        assert main(argv) == 0
    return out


@pytest.fixture(scope="module")
def pool_run(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("pool")
    code = main(["batch", str(dataset), "--out", str(out), "--workers", "2", "--annotations", str(dataset), "--json"])
    return out, code


def test_the_pool_writes_what_track_writes_for_each_input_and_reports_the_corrupt_one(pool_run, track_outputs, capsys):
    out, code = pool_run
    assert code == 1  # one input failed
    for name in SCENES:
        assert lines_without_timing(out / f"{name}.tracks.jsonl") == lines_without_timing(track_outputs / f"{name}.jsonl")
        summary = json.loads((out / f"{name}.summary.json").read_text())
        assert summary["frames"] == 12
    report = json.loads((out / "batch_report.json").read_text())
    assert report["counts"] == {"done": 3, "skipped": 0, "failed": 1}
    (failed,) = report["failed"]
    assert failed["name"] == "broken" and "cannot be opened as a video" in failed["error"] and "\n" not in failed["error"]
    assert not (out / "broken.tracks.jsonl").exists() and not (out / "broken.batch.json").exists()
    assert "| broken |" in (out / "batch_report.md").read_text() and "## Failed inputs" in (out / "batch_report.md").read_text()


def test_each_worker_gets_its_share_of_the_cores(pool_run):
    out, _ = pool_run
    cores = len(os.sched_getaffinity(0))
    report = json.loads((out / "batch_report.json").read_text())
    plan = report["plan"]
    assert plan["workers"] == 2 and plan["inference_threads_per_worker"] == max(1, cores // 2)
    done = [r for r in report["inputs"] if r["status"] == "done"]
    # the onnxruntime sessions' own options, read back in the workers
    assert {r["inference_threads"] for r in done} == {max(1, cores // 2)}
    assert len({r["worker"] for r in done}) <= 2


def test_the_report_scores_every_annotated_input_in_the_paper_layout(pool_run):
    out, _ = pool_run
    report = json.loads((out / "batch_report.json").read_text())
    table = report["results"]["roi"]
    assert set(table) == {*SCENES, "average"}
    assert table["average"]["videos"] == 3
    # the average is the mean of the per-video values (eq. 7 averaged over videos, as Table 1)
    assert table["average"]["M1"] == pytest.approx(sum(table[s]["M1"] for s in SCENES) / 3, abs=1e-4)
    assert sum(b["annotated"] for b in report["error_by_distance"]) == sum(
        json.loads((out / f"{s}.score.json").read_text())["annotated_frames"] for s in SCENES)
    md = (out / "batch_report.md").read_text()
    for head in ("M1, normalised tracking time", "M3, localisation error (m)", "Error by distance", "MOT metrics", "frames/s"):
        assert head in md


def test_a_second_run_skips_what_is_done_and_force_redoes_it(pool_run, dataset, capsys):
    out, _ = pool_run
    before = {n: (out / f"{n}.tracks.jsonl").stat().st_mtime_ns for n in SCENES}
    assert main(["batch", str(dataset), "--out", str(out), "--workers", "2", "--annotations", str(dataset)]) == 1
    err = capsys.readouterr().err
    assert "3 of 4 inputs already done with these settings: skipped" in err
    assert {n: (out / f"{n}.tracks.jsonl").stat().st_mtime_ns for n in SCENES} == before
    report = json.loads((out / "batch_report.json").read_text())
    assert report["counts"] == {"done": 0, "skipped": 3, "failed": 1}
    assert set(report["results"]["roi"]) == {*SCENES, "average"}  # skipped inputs are in the report too
    # another strategy is other settings: nothing is skipped
    # a changed input (new mtime) is redone, the others stay
    video = dataset / "seam_crossings.mp4"
    st = video.stat()
    os.utime(video, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert main(["batch", str(dataset / "indoor_demo.mp4"), str(video), "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {r["name"]: r["status"] for r in report["inputs"]} == {"indoor_demo": "skipped", "seam_crossings": "done"}
    assert main(["batch", str(dataset / "indoor_demo.mp4"), "--out", str(out), "--force", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["counts"]["done"] == 1


def test_a_killed_run_leaves_no_half_written_file_and_the_next_run_finishes_the_rest(dataset, tmp_path):
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "panotrack", "batch", *[str(dataset / f"{s}.mp4") for s in SCENES], "--out", str(out),
            "--workers", "1"]
    proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("*.batch.json")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert proc.poll() is None, "the batch finished before it could be killed"
        time.sleep(0.3)  # the next input is under way
        os.killpg(proc.pid, signal.SIGKILL)  # the batch and its worker, as a lost machine
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    done = {p.name.removesuffix(".batch.json") for p in out.glob("*.batch.json")}
    assert 1 <= len(done) < len(SCENES)
    for p in out.glob("*.tracks.jsonl"):  # every file under its final name is whole
        assert len(read_tracks(p).frames) == 12
    for name in done:
        assert (out / f"{name}.tracks.jsonl").is_file() and (out / f"{name}.summary.json").is_file()
    time.sleep(1.0)  # let an orphaned worker notice its parent is gone
    res = subprocess.run(argv + ["--json"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["counts"] == {"done": len(SCENES) - len(done), "skipped": len(done), "failed": 0}
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temp file left
    for name in SCENES:
        assert len(read_tracks(out / f"{name}.tracks.jsonl").frames) == 12


def test_the_progress_bar_shows_inputs_frames_per_second_and_eta(dataset, tmp_path):
    env = dict(os.environ, PANOTRACK_PROGRESS="1")
    res = subprocess.run([sys.executable, "-m", "panotrack", "batch", str(dataset / "indoor_demo.mp4"), str(dataset / "broken.mp4"),
                          "--out", str(tmp_path), "--workers", "2"], cwd=REPO, capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 1
    assert "batch: broken: failed: " in res.stderr
    assert "inputs 2/2, 1 failed" in res.stderr and "frame/s" in res.stderr and "/12 [" in res.stderr  # tqdm: n/total [elapsed<eta, rate]
    assert "1 tracked, 0 skipped (already done), 1 failed" in res.stdout


def test_a_ros_bag_is_an_input_like_a_video(dataset, tmp_path, capsys):
    from panotrack.pipeline.io.camera_bag import video_to_bag

    bag = tmp_path / "bags" / "indoor_bag"  # the turning robot's frames and its odometry on /odom
    video_to_bag(dataset / "robot_turning.mp4", bag, "mcap", poses=get_scene("robot_turning").robot.pose)
    (inp,) = expand_inputs([str(tmp_path / "bags")])
    assert (inp.name, inp.kind) == ("indoor_bag", "bag")
    assert main(["track", str(bag), "--out", str(tmp_path / "track.jsonl")]) == 0
    capsys.readouterr()
    assert main(["batch", str(tmp_path / "bags"), "--out", str(tmp_path / "out"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["inputs"][0]["kind"] == "bag" and report["inputs"][0]["status"] == "done"
    assert json.loads((tmp_path / "out" / "indoor_bag.summary.json").read_text())["odometry"].startswith("bag ")
    assert lines_without_timing(tmp_path / "out" / "indoor_bag.tracks.jsonl") == lines_without_timing(tmp_path / "track.jsonl")


def test_ray_runs_the_same_jobs_with_the_same_tracks(dataset, pool_run, tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is the optional extra panotrack[ray]; scripts/setup.sh installs it")
    out = tmp_path / "ray"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcome = run_batch(expand_inputs([str(dataset)]), out, BatchSettings(), workers=2, ray=True,
                            annotations=dataset)
    finally:
        ray.shutdown()
    assert outcome.doc["runner"] == "ray (local)"
    assert outcome.doc["counts"] == {"done": 3, "skipped": 0, "failed": 1}
    assert "cannot be opened as a video" in outcome.doc["failed"][0]["error"]
    pool_out, _ = pool_run
    for name in SCENES:
        assert lines_without_timing(out / f"{name}.tracks.jsonl") == lines_without_timing(pool_out / f"{name}.tracks.jsonl")
    assert {r["inference_threads"] for r in outcome.doc["inputs"] if r["status"] == "done"} == {1}
    assert outcome.doc["results"]["roi"]["average"]["videos"] == 3


def test_the_panel_prefills_every_video_of_the_dataset_from_the_batch_output(pool_run, dataset, tmp_path):
    from fastapi.testclient import TestClient

    from panotrack.app.server.main import create_app
    from panotrack.app.server.settings import Settings

    out, _ = pool_run
    settings = Settings(data_dirs=(dataset,), annotations_dir=tmp_path / "annotations", tracks_dirs=(out,),
                        enable_viser=False, open_default_session=False)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        for name in SCENES:
            meta = client.get(f"/api/videos/{name}.mp4").json()
            assert meta["tracks_file"] == f"{name}.tracks.jsonl"
            r = client.get(f"/api/annotations/{name}.mp4/prefill/11")
            assert r.status_code == 200 and r.json()["in_tracks"] is True
        # the proposals are the batch's own tracks of that frame
        last = json.loads((out / "indoor_demo.tracks.jsonl").read_text().splitlines()[11])
        people = client.get("/api/annotations/indoor_demo.mp4/prefill/11").json()["people"]
        ids = {t["id"] for t in last["tracks"]}
        assert ids and people and {p["track_id"] for p in people} <= ids


def test_bench_runs_its_videos_on_the_pool_with_the_scores_of_the_serial_bench(dataset, tmp_path, capsys):
    scenes = ("indoor_demo", "robot_turning")  # robot_turning: the odometry CSV beside it reaches the workers too
    videos = [a for s in scenes for a in ("--video", str(dataset / f"{s}.mp4"), str(dataset / f"{s}.json"))]
    docs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        assert main(["bench", *videos, "--strategies", "roi,tiles", "--max-frames", "8", "--workers", workers,
                     "--out", str(out), "--json"]) == 0
        docs[workers] = json.loads(capsys.readouterr().out)
    assert "workers" not in docs["1"]
    assert docs["2"]["workers"]["workers"] == 2 and docs["2"]["workers"]["runner"] == "pool"
    for s in scenes:
        for strategy in ("roi", "tiles"):
            name = f"{s}.{strategy}.jsonl"
            assert lines_without_timing(tmp_path / "w2" / "tracks" / name) == lines_without_timing(tmp_path / "w1" / "tracks" / name)
            for k in ("M1", "M2", "M3"):
                assert docs["2"]["results"][strategy][s][k] == docs["1"]["results"][strategy][s][k]


def test_out_bags_writes_each_inputs_ros2_bag_and_resume_counts_it(dataset, tmp_path, capsys):
    from rosbags.highlevel import AnyReader

    out = tmp_path / "out"
    argv = ["batch", str(dataset / "indoor_demo.mp4"), "--out", str(out), "--out-bags", "--max-frames", "4", "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["done"] == 1
    with AnyReader([out / "indoor_demo.rosbag2"]) as reader:
        people = [c for c in reader.connections if c.topic == "/panotrack/people"]
        assert sum(1 for _ in reader.messages(connections=people)) == 4
    assert json.loads((out / "indoor_demo.summary.json").read_text())["out_bag"]["path"] == "indoor_demo.rosbag2"
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["counts"] == {"done": 0, "skipped": 1, "failed": 0}
    assert main([*argv, "--force"]) == 0  # the old bag is replaced, not refused
    assert json.loads(capsys.readouterr().out)["counts"]["done"] == 1
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
