"""The server and ROS bags / robot outputs: a bag opened as a source and in the panel, the ROS 2
bag export, the live Foxglove server (a real WebSocket client with the foxglove.sdk.v1
subprotocol), rosbridge from `serve`, and the token rule for Foxglove."""
from __future__ import annotations

import asyncio
import io
import json
import threading
import time
import zipfile

import cv2
import numpy as np
import pytest
from bags import T0_NS, BagBuilder, panorama, png
from fastapi.testclient import TestClient
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from rosbags.highlevel import AnyReader
from rosbridge_stub import RosbridgeStub
from websockets.asyncio.client import connect

from panotrack.app.cli import main
from panotrack.app.server.main import create_app
from panotrack.app.server.robot.robot_outputs import start_sinks
from panotrack.app.server.settings import Settings
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.people_msgs import ros2_typestore

from server_support import FakeProcessor, wait_until

N, FPS = 20, 10.0


class OdometryFactory:
    """FakeProcessor for every session; remembers the odometry a bag session was given."""

    def __init__(self, delay_s: float = 0.0):
        self.delay_s = delay_s
        self.odometry = []

    def __call__(self, strategy, params, odometry=None):
        self.odometry.append(odometry)
        return FakeProcessor(strategy, params, self.delay_s)


@pytest.fixture()
def data(tmp_path):
    """A data folder with a rosbag2 MCAP folder (N PNG panoramas, /odom) and a ROS 1 .bag file."""
    d = tmp_path / "data"
    d.mkdir()
    for path, fmt in ((d / "run", "mcap"), (d / "old.bag", "rosbag1")):
        b = BagBuilder(path, fmt)
        for i in range(N):
            stamp = T0_NS + round(i * 1e9 / FPS)
            b.compressed("/theta/image/compressed", stamp, png(panorama(i)), "png")
            b.odometry("/odom", stamp, 0.1 * i, 0.0, 0.05 * i)
        b.write()
    return d


def client(data, factory=None, **kw):
    s = Settings(data_dirs=(data,), annotations_dir=data / "ann", open_default_session=False, enable_viser=False, **kw)
    return TestClient(create_app(s, processor_factory=factory or OdometryFactory()), base_url="http://127.0.0.1")


def test_bags_are_listed_as_sources_and_open_with_their_odometry(data):
    factory = OdometryFactory()
    with client(data, factory) as c:
        files = c.get("/api/files").json()["files"]
        assert {"name": "run", "kind": "bag"} in files and {"name": "old.bag", "kind": "bag"} in files
        assert not any(f["name"].startswith("run/") for f in files), "a rosbag2 folder is one source"
        r = c.post("/api/sessions", json={"source": "run", "realtime": False})
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        info = wait_until(lambda: (lambda j: j if j["state"] == "ended" else None)(c.get(f"/api/sessions/{sid}").json()),
                          what="the bag session to end")
        assert info["processed"] == N and info["frame_count"] == N and info["fps_source"] == pytest.approx(FPS)
        odo = factory.odometry[-1]
        assert odo is not None and odo.source == "/odom"
        assert odo.pose_at(1.0).x == pytest.approx(1.0) and odo.pose_at(1.0).yaw == pytest.approx(0.5)
        # frame times are the bag's header stamps
        assert c.get(f"/api/sessions/{sid}/frames/7").json()["t"] == pytest.approx(0.7)
        bad = c.post("/api/sessions", json={"source": "run", "image_topic": "/nope"})
        assert bad.status_code == 400 and "/nope" in bad.json()["detail"]


def test_the_panel_shows_a_bag_like_a_video(data):
    with client(data) as c:
        names = [v["name"] for v in c.get("/api/videos").json()["videos"]]
        assert "run" in names and "old.bag" in names
        info = c.get("/api/videos/run").json()
        assert (info["frames"], info["width"], info["height"], info["annotation_file"]) == (N, 256, 128, "run.json")
        for i in (5, 2, 3):  # a seek back, then the next frame
            jpg = c.get(f"/api/videos/run/frames/{i}.jpg")
            assert jpg.status_code == 200
            img = cv2.imdecode(np.frombuffer(jpg.content, np.uint8), cv2.IMREAD_COLOR)
            assert np.abs(img.astype(int) - panorama(i).astype(int)).mean() < 3, f"frame {i} is message {i}"
        assert c.get(f"/api/videos/run/frames/{N}.jpg").status_code == 404
        # an annotation file for the bag keys frames by message index, and is checked against the bag
        doc = c.get("/api/annotations/run").json()
        doc["images"] = [{"id": N - 1, "width": 256, "height": 128}]
        assert c.put("/api/annotations/run", json=doc).status_code == 200
        doc["images"] = [{"id": N, "width": 256, "height": 128}]
        doc["version"] = 1
        r = c.put("/api/annotations/run", json=doc)
        assert r.status_code == 422 and "past the end" in r.json()["detail"]


def test_session_export_is_a_ros2_bag(data):
    with client(data) as c:
        sid = c.post("/api/sessions", json={"source": "run", "realtime": False}).json()["id"]
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "ended", what="end")
        r = c.get(f"/api/sessions/{sid}/rosbag.zip?images=true&image_width=128")
        assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    out = data.parent / "unzipped"
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(out)
    bag = out / "run_panotrack"
    assert sorted(f.name for f in bag.iterdir()) == ["metadata.yaml", "run_panotrack.mcap"]
    ts = ros2_typestore()
    counts: dict[str, int] = {}
    stamps = set()
    with AnyReader([bag], default_typestore=ts) as reader:
        for conn, log_ns, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            stamps.add(log_ns)
            if conn.topic == "/panotrack/image":
                assert cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR).shape == (64, 128, 3)
    assert counts["/panotrack/people"] == counts["/panotrack/image"] == counts["/panotrack/target"] == N
    assert stamps == {T0_NS + round(i * 1e9 / FPS) for i in range(N)}, "the input bag's own stamps"


# -- Foxglove ------------------------------------------------------------------------------------

def decoder(channel: dict):
    """A protobuf message class for an advertised channel, from its FileDescriptorSet schema."""
    import base64

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def foxglove_session(port: int, seconds: float, subscribed):
    """Connect, subscribe to every channel (then set `subscribed`), collect (channel topic, log
    time ns, payload, arrival) for `seconds`."""
    got = []
    async with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        info = json.loads(await ws.recv())
        assert info["op"] == "serverInfo"
        channels = {}
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                continue
            if isinstance(msg, str):
                op = json.loads(msg)
                if op["op"] == "advertise":
                    subs = []
                    for ch in op["channels"]:
                        channels[len(channels)] = ch
                        subs.append({"id": len(channels) - 1, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    await asyncio.sleep(0.2)  # the server applies the subscription
                    subscribed.set()
                continue
            assert msg[0] == 1  # messageData: u8 opcode, u32 subscription, u64 log time, payload
            sub = int.from_bytes(msg[1:5], "little")
            got.append((channels[sub]["topic"], int.from_bytes(msg[5:13], "little"), msg[13:], time.monotonic()))
        return channels, got


def test_foxglove_clients_get_the_scene_at_the_processing_rate(data):
    delay = 0.05  # a 20 frames/s "pipeline"
    factory = OdometryFactory(delay_s=delay)
    with client(data, factory, foxglove_port=0) as c:
        port = c.get("/api/robot").json()["outputs"][0]["port"]
        sid = c.post("/api/sessions", json={"source": "run", "realtime": False, "autoplay": False}).json()["id"]
        subscribed, result = threading.Event(), {}
        th = threading.Thread(target=lambda: result.update(r=asyncio.run(foxglove_session(port, 3.0, subscribed))))
        th.start()
        assert subscribed.wait(10), "the client never got the channels"
        c.post(f"/api/sessions/{sid}/control", json={"action": "play"})
        th.join(20)
        info = c.get(f"/api/sessions/{sid}").json()
        stats = c.get("/api/robot").json()["outputs"][0]
    channels, got = result["r"]
    adv = {ch["topic"]: ch for ch in channels.values()}
    assert {t: ch["schemaName"] for t, ch in adv.items()} == {
        "/panotrack/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransforms",
        "/panotrack/image": "foxglove.CompressedImage", "/panotrack/annotations": "foxglove.ImageAnnotations"}
    assert all(ch["encoding"] == "protobuf" for ch in adv.values())
    scenes = [g for g in got if g[0] == "/panotrack/scene"]
    # every processed frame reached the client, as fast as they were processed (nothing dropped)
    assert info["processed"] == N and stats["dropped_queue"] == 0
    assert [g[1] for g in scenes] == [T0_NS + round(i * 1e9 / FPS) for i in range(N)], "one per frame, the bag's stamps"
    spread = scenes[-1][3] - scenes[0][3]
    assert (N - 1) * delay * 0.8 <= spread <= (N - 1) * delay * 3, f"{N} frames arrived over {spread:.2f} s"
    # contents: the fake person (id 1, the target) as a cylinder at its ground position, and the robot
    SceneUpdate = decoder(adv["/panotrack/scene"])
    update = SceneUpdate.FromString(scenes[-1][2])
    assert sorted(e.id for e in update.entities) == ["person/1", "robot"]
    assert update.deletions[0].type == 1  # ALL, then the current entities
    person = next(e for e in update.entities if e.id == "person/1")
    assert person.frame_id == "base_link" and person.texts[0].text == "1 target"
    assert person.cylinders[0].pose.position.x == pytest.approx(3.0 - 0.05 * (N - 1), abs=1e-6)
    images = [g for g in got if g[0] == "/panotrack/image"]
    # the panorama at most 5 times a second (the default image_hz): every other 10 Hz frame
    assert [g[1] for g in images] == [T0_NS + round(i * 1e9 / FPS) for i in range(0, N, 2)]
    assert bytes(images[-1][2]).find(b"\xff\xd8") >= 0
    tf = decoder(adv["/tf"]).FromString([g for g in got if g[0] == "/tf"][-1][2])
    assert [(t.parent_frame_id, t.child_frame_id) for t in tf.transforms] == [("base_link", "camera")]
    notes = decoder(adv["/panotrack/annotations"]).FromString([g for g in got if g[0] == "/panotrack/annotations"][-1][2])
    assert notes.texts[0].text == "#1 target" and len(notes.points[0].points) % 2 == 0


def test_foxglove_is_refused_off_loopback_because_it_cannot_check_the_token(capsys, tmp_path):
    with pytest.raises(InputError, match="cannot check the access token"):
        start_sinks(Settings(host="0.0.0.0", token="secret", foxglove_port=0, data_dirs=(tmp_path,)))
    assert main(["serve", str(tmp_path), "--host", "0.0.0.0", "--token", "secret", "--foxglove-port", "8765"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("panotrack: error: --foxglove-port") and "SSH tunnel" in err and "\n" not in err


def test_serve_publishes_the_shown_session_to_rosbridge(data):
    stub = RosbridgeStub()
    port = stub.start()
    try:
        with client(data, rosbridge=f"ws://127.0.0.1:{port}") as c:
            c.post("/api/sessions", json={"source": "old.bag", "realtime": False})
            wait_until(lambda: any(op["op"] == "publish" and op["topic"] == "/panotrack/target" for _, op in stub.ops),
                       what="a published target")
            stats = c.get("/api/robot").json()["outputs"][0]
            assert stats["kind"] == "rosbridge" and stats["connects"] == 1
    finally:
        stub.stop()
    target = next(op["msg"] for _, op in stub.ops if op["op"] == "publish" and op["topic"] == "/panotrack/target")
    stamp = target["header"]["stamp"]["sec"] * 1_000_000_000 + target["header"]["stamp"]["nanosec"]
    assert (stamp - T0_NS) % round(1e9 / FPS) == 0 and 0 <= stamp - T0_NS < N * 1e9 / FPS


def test_serve_bag_opens_it_at_start_up_with_the_topic_flags(data):
    factory = OdometryFactory()
    s = Settings(data_dirs=(data,), annotations_dir=data / "ann", enable_viser=False, source=str(data / "run"),
                 image_topic="/theta/image/compressed", odom_topic="/odom")
    with TestClient(create_app(s, processor_factory=factory), base_url="http://127.0.0.1") as c:
        sessions = c.get("/api/sessions").json()
        assert len(sessions) == 1 and sessions[0]["frame_count"] == N
        wait_until(lambda: factory.odometry, what="the session's pipeline")
        assert factory.odometry[0].source == "/odom"
    bad = Settings(data_dirs=(data,), annotations_dir=data / "ann", enable_viser=False, source=str(data / "run"),
                   image_topic="/front/image_raw")
    with TestClient(create_app(bad, processor_factory=factory), base_url="http://127.0.0.1") as c:
        assert "image topic /front/image_raw is not in the bag" in c.get("/api/info").json()["startup_error"]
