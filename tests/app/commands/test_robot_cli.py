"""`panotrack track/detect/bench` on real ROS bags, end to end with the real model.

Two scenes of the suite with a moving robot (robot_turning, robot_driving) are rendered small
(640x320, 10 frames/s, 6 s) by `panotrack scene --bag`, which also writes the frames (lossless,
PNG) and the robot's odometry into a rosbag2 MCAP; the same frames go into a sqlite3 bag (raw
bgr8 Image) and a ROS 1 bag. The tracker then sees the same pixels from the MP4 and from each
bag, so every difference between the runs is the bag path: its stamps and its odometry.
"""
from __future__ import annotations

import json
import math

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosbridge_stub import RosbridgeStub

from panotrack.app.cli import main
from panotrack.pipeline.io.bag_source import BagSource
from panotrack.pipeline.io.camera_bag import video_to_bag
from panotrack.pipeline.io.people_msgs import ros2_typestore
from panotrack.pipeline.scenes.suite import get_scene
from panotrack.pipeline.tracking.odometry import CsvOdometry

pytestmark = pytest.mark.model

SIZE, FPS, DURATION = "640x320", 10, 6
ORIGIN_NS = 1_700_000_000_000_000_000  # camera_bag.video_to_bag's default


def run_json(capsys, argv) -> dict:
    assert main([*argv, "--json"]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("panotrack: error: ") and "\n" not in err, err
    return err


def read_jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """name -> {mp4, csv, annotations, mcap, sqlite3, rosbag1} for both scenes."""
    out = {}
    for name in ("robot_turning", "robot_driving"):
        d = tmp_path_factory.mktemp(name)
        assert main(["scene", name, "--out", str(d), "--size", SIZE, "--fps", str(FPS), "--duration", str(DURATION),
                     "--bag", "mcap", "--bag-image-format", "png", "--json"]) == 0
        paths = {"mp4": d / f"{name}.mp4", "csv": d / f"{name}.odometry.csv", "annotations": d / f"{name}.json",
                 "mcap": d / f"{name}_mcap", "dir": d}
        pose = get_scene(name).robot.pose
        paths["sqlite3"] = d / f"{name}_sqlite3"
        video_to_bag(paths["mp4"], paths["sqlite3"], "sqlite3", poses=pose, image_format="bgr8")
        paths["rosbag1"] = d / f"{name}.bag"
        video_to_bag(paths["mp4"], paths["rosbag1"], "rosbag1", poses=pose, image_format="png")
        out[name] = paths
    return out


@pytest.fixture(scope="module")
def mp4_runs(scenes, tmp_path_factory):
    """The reference: each scene's MP4 with its odometry CSV."""
    runs = {}
    for name, p in scenes.items():
        out = p["dir"] / "mp4.tracks.jsonl"
        assert main(["track", str(p["mp4"]), "--odometry", str(p["csv"]), "--strategy", "full", "--out", str(out)]) == 0
        runs[name] = read_jsonl(out)
    return runs


def assert_same_tracks(a: list[dict], b: list[dict]) -> int:
    """Frame by frame: the same frames, times, robot poses and tracks (ids, positions)."""
    assert [f["frame"] for f in a] == [f["frame"] for f in b]
    n = 0
    for fa, fb in zip(a, b):
        assert fa["t"] == pytest.approx(fb["t"], abs=1e-4)
        assert fa["robot_pose"] == pytest.approx(fb["robot_pose"], abs=2e-4)
        assert [t["id"] for t in fa["tracks"]] == [t["id"] for t in fb["tracks"]]
        for ta, tb in zip(fa["tracks"], fb["tracks"]):
            assert (ta["x"], ta["y"]) == pytest.approx((tb["x"], tb["y"]), abs=2e-3)
            assert ta["world"] == pytest.approx(tb["world"], abs=2e-3)
        n += sum(t["confirmed"] for t in fa["tracks"])
    return n


@pytest.mark.parametrize("name,fmt", [("robot_turning", "mcap"), ("robot_turning", "sqlite3"),
                                      ("robot_turning", "rosbag1"), ("robot_driving", "mcap")])
def test_a_bag_tracks_as_the_mp4_with_its_odometry_csv(scenes, mp4_runs, capsys, name, fmt):
    p = scenes[name]
    out = p["dir"] / f"{fmt}.tracks.jsonl"
    summary = run_json(capsys, ["track", str(p[fmt]), "--strategy", "full", "--out", str(out)])
    assert summary["input_kind"] == "bag" and summary["frames"] == FPS * DURATION
    assert summary["clock"] == "header stamps" and summary["time_origin_ns"] == ORIGIN_NS
    assert summary["stamps"] == {"gaps": 0, "duplicates": 0, "out_of_order": 0, "zero_stamps": 0, "largest_gap_s": 0.0}
    assert summary["odometry"] == "bag /odom" and summary["egomotion"] == "odometry"
    frames = read_jsonl(out)
    # frame times are the header stamps: frame i at i / fps
    assert [f["t"] for f in frames] == pytest.approx([i / FPS for i in range(FPS * DURATION)], abs=1e-6)
    # the robot pose is the scene's: the odometry came from the bag
    scene = get_scene(name)
    for f in frames[::10]:
        x, y, yaw = scene.robot.pose(f["t"])
        assert f["robot_pose"][:2] == pytest.approx([x, y], abs=1e-3)
        assert math.remainder(f["robot_pose"][2] - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-3)
    assert abs(frames[-1]["robot_pose"][2] - frames[0]["robot_pose"][2]) > 0.5 or \
        abs(frames[-1]["robot_pose"][0] - frames[0]["robot_pose"][0]) > 2.0, "the robot moves in both scenes"
    assert assert_same_tracks(frames, mp4_runs[name]) > 20, "the tracker found people"


def test_both_runs_score_the_same(scenes, mp4_runs, capsys):
    p = scenes["robot_driving"]
    bag_out = p["dir"] / "mcap.tracks.jsonl"
    if not bag_out.is_file():
        assert main(["track", str(p["mcap"]), "--strategy", "full", "--out", str(bag_out)]) == 0
    scores = [run_json(capsys, ["score", str(t), str(p["annotations"])])["videos"][0]
              for t in (bag_out, p["dir"] / "mp4.tracks.jsonl")]
    for key in ("M1", "M2", "M3", "tracked_frames"):
        assert scores[0][key] == pytest.approx(scores[1][key], abs=1e-3), key
    assert scores[0]["tracked_frames"] > 0


def test_an_explicit_odometry_csv_wins_over_the_bags(scenes, tmp_path, capsys):
    p = scenes["robot_turning"]
    csv = tmp_path / "standing_still.csv"
    csv.write_text("t,x,y,yaw\n0,1.5,-2.0,0.25\n100,1.5,-2.0,0.25\n")
    summary = run_json(capsys, ["track", str(p["mcap"]), "--odometry", str(csv), "--strategy", "full",
                                "--max-frames", "5", "--out", str(tmp_path / "t.jsonl")])
    assert summary["odometry"] == f"csv {csv}"
    assert all(f["robot_pose"] == [1.5, -2.0, 0.25] for f in read_jsonl(tmp_path / "t.jsonl"))


def test_out_bag_reads_back_with_rosbags_and_mcap(scenes, tmp_path, capsys):
    p = scenes["robot_turning"]
    out_bag = tmp_path / "result"
    summary = run_json(capsys, ["track", str(p["mcap"]), "--strategy", "full", "--out", str(tmp_path / "t.jsonl"),
                                "--out-bag", str(out_bag), "--bag-images", "--bag-image-width", "320"])
    counts = summary["out_bag"]["messages"]
    n = FPS * DURATION
    assert counts["/panotrack/people"] == counts["/panotrack/markers"] == counts["/tf"] == counts["/people"] == n
    assert counts["/panotrack/image"] == n and 0 < counts.get("/panotrack/target", 0) <= n
    assert sorted(f.name for f in out_bag.iterdir()) == ["metadata.yaml", "result.mcap"]
    # every message deserialises with the standard type store (plus people_msgs), stamped like the input
    with BagSource(p["mcap"]) as src:
        in_stamps = [src.stamp_ns(f.t) for f in src]
    ts = ros2_typestore()
    seen: dict[str, int] = {}
    with AnyReader([out_bag], default_typestore=ts) as reader:
        for conn, log_ns, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            assert log_ns in in_stamps
            if conn.topic == "/panotrack/image":
                assert bytes(msg.data[:2]) == b"\xff\xd8" and msg.format == "jpeg"
            if conn.topic == "/tf":
                assert msg.transforms[0].header.frame_id == "odom" and msg.transforms[0].child_frame_id == "base_link"
            elif hasattr(msg, "header"):
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                assert stamp == log_ns
    assert seen == counts
    # and with the MCAP library's own ROS 2 decoder (the definitions are in the file)
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(out_bag / "result.mcap", "rb") as fh:
        decoded = sum(1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert decoded == sum(counts.values())


def test_no_tf_without_a_pose_and_no_bag_over_an_existing_one(scenes, tmp_path, capsys):
    p = scenes["robot_turning"]
    out_bag = tmp_path / "plain"
    summary = run_json(capsys, ["track", str(p["mp4"]), "--egomotion", "none", "--strategy", "full", "--max-frames", "5",
                                "--out", str(tmp_path / "t.jsonl"), "--out-bag", str(out_bag)])
    assert "/tf" not in summary["out_bag"]["messages"] and summary["out_bag"]["messages"]["/panotrack/people"] == 5
    tracks = tmp_path / "again.jsonl"
    assert main(["track", str(p["mp4"]), "--out", str(tracks), "--out-bag", str(out_bag)]) == 2
    assert "exists already" in error_line(capsys) and not tracks.exists()


@pytest.mark.parametrize("argv,match", [
    (["--image-topic", "/nope"], "image topic /nope is not in the bag"),
    (["--odom-topic", "/camera/image/compressed"], "odometry topic /camera/image/compressed is a sensor_msgs/msg/CompressedImage topic"),
    (["--bag-images"], "--bag-images needs --out-bag"),
    (["--rosbridge", "http://robot:9090"], "must be a WebSocket URL"),
])
def test_bad_bag_options_are_one_line_errors(scenes, tmp_path, capsys, argv, match):
    out = tmp_path / "t.jsonl"
    assert main(["track", str(scenes["robot_turning"]["mcap"]), "--out", str(out), *argv]) == 2
    assert match in error_line(capsys) and not out.exists()


def test_bag_only_flags_on_a_video_are_refused(scenes, tmp_path, capsys):
    mp4 = scenes["robot_turning"]["mp4"]
    for flag in (["--image-topic", "/x"], ["--odom-topic", "/odom"]):
        assert main(["track", str(mp4), "--out", str(tmp_path / "t.jsonl"), *flag]) == 2
        assert "not a ROS bag" in error_line(capsys)


def test_track_publishes_to_rosbridge(scenes, tmp_path, capsys):
    stub = RosbridgeStub()
    port = stub.start()
    try:
        summary = run_json(capsys, ["track", str(scenes["robot_turning"]["mcap"]), "--strategy", "full", "--max-frames", "20",
                                    "--out", str(tmp_path / "t.jsonl"), "--rosbridge", f"ws://127.0.0.1:{port}"])
    finally:
        stub.stop()
    stats = summary["rosbridge"]
    assert stats["connects"] == 1 and stats["published"] > 0
    assert stats["published"] + stats["dropped_queue"] + stats["dropped_disconnected"] + stats["dropped_slow"] == 20
    advertised = {op["topic"]: op["type"] for _, op in stub.ops if op["op"] == "advertise"}
    assert advertised["/panotrack/people"] == "geometry_msgs/msg/PoseArray" and advertised["/tf"] == "tf2_msgs/msg/TFMessage"
    people = [op["msg"] for _, op in stub.ops if op["op"] == "publish" and op["topic"] == "/panotrack/people"]
    assert len(people) == stats["published"]
    stamp = people[0]["header"]["stamp"]
    assert stamp["sec"] * 1_000_000_000 + stamp["nanosec"] >= ORIGIN_NS  # the bag's own stamps


def test_detect_reads_a_bag(scenes, capsys):
    doc = run_json(capsys, ["detect", str(scenes["robot_turning"]["rosbag1"]), "--strategy", "full", "--max-frames", "3"])
    assert [f["frame"] for f in doc["frames"]] == [0, 1, 2] and doc["frames"][0]["image_size"] == [640, 320]


def test_bench_scores_a_bag_with_its_annotations(scenes, tmp_path, capsys):
    p = scenes["robot_turning"]
    doc = run_json(capsys, ["bench", "--video", str(p["mcap"]), str(p["annotations"]), "--strategies", "full",
                            "--max-frames", "20", "--out", str(tmp_path / "bench")])
    bench = json.loads((tmp_path / "bench" / "bench.json").read_text())
    run = next(r for r in bench["runs"] if r["strategy"] == "full")
    assert run["video"] == "robot_turning_mcap" and run["frames_processed"] == 20 and run["annotated_frames"] == 20


def test_odometry_csv_of_the_scene_is_what_the_bag_carries(scenes):
    """The fixture's premise: the bag's /odom and the scene's CSV describe the same motion."""
    p = scenes["robot_driving"]
    from panotrack.pipeline.io.bag_odometry import read_bag_odometry

    with BagSource(p["mcap"]) as src:
        odo = read_bag_odometry(p["mcap"], src.clock)
    csv = CsvOdometry(p["csv"])
    for t in (0.0, 1.3, 3.7, 5.9):
        a, b = odo.pose_at(t), csv.pose_at(t)
        assert (a.x, a.y, a.yaw) == pytest.approx((b.x, b.y, b.yaw), abs=1e-4)


def test_rosbags_ros1_store_reads_the_ros1_bag(scenes):
    with AnyReader([scenes["robot_turning"]["rosbag1"]], default_typestore=get_typestore(Stores.ROS1_NOETIC)) as r:
        assert {c.topic: c.msgtype for c in r.connections} == {"/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
                                                              "/odom": "nav_msgs/msg/Odometry"}
