"""RosbridgePublisher against a rosbridge-protocol endpoint on 127.0.0.1 (bounded waits)."""
from __future__ import annotations

import base64
import socket
import time

import cv2
import numpy as np
import pytest
from results import simulated_results
from rosbridge_stub import RosbridgeStub

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.people_msgs import ros2_typestore
from panotrack.pipeline.io.ros_messages import RosOutputOptions, RosTopics, people_poses
from panotrack.pipeline.io.rosbridge import RosbridgePublisher, to_rosbridge

TOPICS = RosTopics()
ORIGIN = 1_700_000_000_000_000_000


def wait_for(cond, timeout=60.0, what="condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def stub():
    s = RosbridgeStub()
    s.start()
    yield s
    s.stop()


def results_with_target():
    return [r for r in simulated_results("robot_turning", 120) if r.target_id is not None]


def test_topics_are_advertised_then_published_with_the_frame_contents(stub):
    frames = results_with_target()[:5]
    image = np.full((128, 256, 3), 60, np.uint8)
    with RosbridgePublisher(f"ws://127.0.0.1:{stub.port}", RosOutputOptions(time_origin_ns=ORIGIN, images=True)) as pub:
        wait_for(lambda: pub.connected, what="the first connection")
        for r in frames:
            pub.publish(r, image)
            wait_for(lambda: pub.counts["published"] + pub.counts["dropped_queue"] == pub.counts["queued"], what="the send")
        wait_for(lambda: len(stub.ops_of("publish", 1)) >= 6 * len(frames), what="the publishes")
        stats = pub.stats()
    assert stats["published"] == len(frames) and stats["errors"] == 0 and stats["connects"] == 1
    adverts = {o["topic"]: o["type"] for o in stub.ops_of("advertise")}
    assert adverts == {t.name: t.msgtype for t in (TOPICS.people, TOPICS.target, TOPICS.markers, TOPICS.image, TOPICS.tf,
                                                     TOPICS.people_msgs)}
    # on the wire, each topic is advertised before its first publish
    first = {}
    for k, (_, o) in enumerate(stub.ops):
        first.setdefault((o["op"], o["topic"]), k)
    assert all(first[("advertise", t)] < first[("publish", t)] for t in adverts)
    people = [o["msg"] for o in stub.ops_of("publish") if o["topic"] == TOPICS.people.name]
    ts = ros2_typestore()
    assert people[0] == to_rosbridge(ts, people_poses(ts, frames[0], ORIGIN + round(frames[0].t * 1e9)))
    assert people[-1]["header"]["stamp"] == {"sec": int((ORIGIN + round(frames[-1].t * 1e9)) // 10**9),
                                             "nanosec": int((ORIGIN + round(frames[-1].t * 1e9)) % 10**9)}
    assert len(people[-1]["poses"]) == sum(t.confirmed for t in frames[-1].tracks)
    target = [o["msg"] for o in stub.ops_of("publish") if o["topic"] == TOPICS.target.name][-1]
    tr = next(t for t in frames[-1].tracks if t.is_target)
    assert (target["point"]["x"], target["point"]["y"]) == pytest.approx((tr.x, tr.y))
    img = [o["msg"] for o in stub.ops_of("publish") if o["topic"] == TOPICS.image.name][-1]
    assert img["format"] == "jpeg"
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(img["data"]), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (128, 256, 3) and abs(int(decoded.mean()) - 60) <= 2


def test_reconnects_after_the_bridge_restarts_and_advertises_again(stub):
    frames = results_with_target()
    port = stub.port
    with RosbridgePublisher(f"ws://127.0.0.1:{port}", RosOutputOptions(people_msgs=False), initial_delay_s=0.1,
                            max_delay_s=0.5) as pub:
        wait_for(lambda: pub.connected, what="the first connection")
        pub.publish(frames[0])
        wait_for(lambda: stub.ops_of("publish", 1), what="a publish on the first connection")
        stub.stop()
        wait_for(lambda: not pub.connected, what="the drop to be noticed")
        # while the bridge is away frames are dropped, the caller is never held up
        t0 = time.perf_counter()
        for r in frames[1:40]:
            pub.publish(r)
        # a publish that waited for the bridge would take a reconnect delay (0.1-0.5 s) each, ~10 s
        # for these 39; the bound sits far from both that and a busy machine's queue puts
        assert time.perf_counter() - t0 < 3.0
        wait_for(lambda: pub.counts["dropped_disconnected"] + pub.counts["dropped_queue"] >= 37, what="the drops")
        stub.start(port)
        wait_for(lambda: pub.connected, timeout=15, what="the reconnection")
        for r in frames[40:43]:
            pub.publish(r)
            time.sleep(0.05)
        wait_for(lambda: len([o for o in stub.ops_of("publish", 2) if o["topic"] == TOPICS.people.name]) >= 1,
                 what="publishes on the second connection")
        # the reactor thread counts the connection in its own time
        wait_for(lambda: pub.counts["connects"] == 2, what="the second connection counted")
        stats = pub.stats()
    assert stats["connects"] == 2 and stats["disconnects"] >= 1
    second = [o for n, o in stub.ops if n == 2]
    adverts = [o["topic"] for o in second if o["op"] == "advertise"]
    assert sorted(adverts) == sorted([TOPICS.people.name, TOPICS.target.name, TOPICS.markers.name, TOPICS.tf.name])
    first_publish = next(k for k, o in enumerate(second) if o["op"] == "publish")
    assert {o["topic"] for o in second[:first_publish] if o["op"] == "advertise"} >= {second[first_publish]["topic"]}


def test_a_connection_ready_before_the_publisher_listens_is_still_counted(stub, monkeypatch):
    # Once the Twisted reactor runs (any earlier publisher in the process), roslibpy.Ros() connects
    # at once; here it is made to return only after the connection is ready, the worst case.
    import roslibpy

    class ReadyBeforeReturning(roslibpy.Ros):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.factory.manager.run()
            wait_for(lambda: self.factory._proto is not None, what="the connection before the publisher listens")

    monkeypatch.setattr("panotrack.pipeline.io.rosbridge.roslibpy.Ros", ReadyBeforeReturning)
    with RosbridgePublisher(f"ws://127.0.0.1:{stub.port}", RosOutputOptions(people_msgs=False)) as pub:
        wait_for(lambda: pub.counts["connects"] == 1, what="the connection counted")
        pub.publish(results_with_target()[0])
        wait_for(lambda: pub.counts["published"] == 1, what="the publish")
        time.sleep(0.2)  # a second count of the same connection would come from the reactor now
        assert pub.counts["connects"] == 1


def test_no_bridge_at_all_drops_and_counts_without_blocking():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens here once the socket is closed
    frames = simulated_results("robot_turning", 120)
    pub = RosbridgePublisher(f"ws://127.0.0.1:{port}", initial_delay_s=0.1, max_delay_s=0.2, queue_size=1)
    try:
        t0 = time.perf_counter()
        for r in frames[:50]:
            pub.publish(r)
        assert time.perf_counter() - t0 < 3.0  # waiting on the refused connection: >= 0.1 s a frame
        wait_for(lambda: pub.counts["dropped_queue"] + pub.counts["dropped_disconnected"] == 50, what="every frame counted")
        assert pub.counts["published"] == 0 and not pub.connected
    finally:
        pub.close()


def test_a_slow_bridge_makes_the_publisher_drop_not_pile_up(stub):
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (960, 1920, 3), dtype=np.uint8)  # ~2 MB per JPEG: buffers fill fast
    frames = results_with_target()
    with RosbridgePublisher(f"ws://127.0.0.1:{stub.port}", RosOutputOptions(images=True, people_msgs=False)) as pub:
        wait_for(lambda: pub.connected, what="the first connection")
        stub.reading.clear()
        for r in frames[:40]:
            pub.publish(r, noise)
            time.sleep(0.03)
        wait_for(lambda: pub.counts["dropped_slow"] > 0, what="a drop for the slow bridge")
        stalled = pub.counts["published"]
        assert stalled < 40
        stub.reading.set()  # the link recovers: frames flow again
        for r in frames[40:60]:
            pub.publish(r, noise)
            time.sleep(0.03)
        wait_for(lambda: pub.counts["published"] > stalled, what="publishing to resume")


def test_bad_settings_are_input_errors():
    with pytest.raises(InputError, match="must be a WebSocket URL"):
        RosbridgePublisher("robot:9090")
    with pytest.raises(InputError, match="queue size must be 1 or 2"):
        RosbridgePublisher("ws://127.0.0.1:9", queue_size=5)
