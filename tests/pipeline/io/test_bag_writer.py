"""BagWriter: a rosbag2 MCAP read back with rosbags and with the mcap library."""
from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from bags import T0_NS, image_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from results import simulated_results
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.bag_source import BagSource
from panotrack.pipeline.io.bag_writer import BagWriter
from panotrack.pipeline.io.people_msgs import ros2_typestore
from panotrack.pipeline.io.ros_messages import RosOutputOptions, RosTopics

TOPICS = RosTopics()
STANDARD = get_typestore(Stores.ROS2_HUMBLE)
WITH_PEOPLE = ros2_typestore()
ORIGIN = 1_700_000_000_000_000_000


def mark_corner(image, result):
    """A stand-in overlay: a white square in the top-left corner."""
    image[:40, :40] = 255
    return image


def stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    results = simulated_results("robot_turning", 120)
    # the last frames without the target and without track 2: a target-less frame and a track ending
    results = list(results[:110]) + [replace(r, target_id=None, tracks=[t for t in r.tracks if t.id != 2 and not t.is_target])
                                     for r in results[110:]]
    out = tmp_path_factory.mktemp("out") / "run_tracks"
    frame = np.full((960, 1920, 3), 90, np.uint8)
    with BagWriter(out, RosOutputOptions(time_origin_ns=ORIGIN, images=True, overlay=mark_corner)) as w:
        for i, r in enumerate(results):
            w.write(r, frame if i % 10 == 0 else None)
    return out, results, w.summary()


def test_the_bag_reads_back_with_rosbags_and_every_message_deserialises(written):
    out, results, summary = written
    assert (out / "metadata.yaml").is_file() and [p.suffix for p in out.glob("*.mcap")] == [".mcap"]
    assert not list(out.parent.glob(".*partial*"))
    counts, stamps = Counter(), {}
    with AnyReader([out]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {t.name: t.msgtype for t in (TOPICS.people, TOPICS.target, TOPICS.markers, TOPICS.image,
                                                       TOPICS.tf, TOPICS.people_msgs)}
        for conn, log_ns, raw in reader.messages():
            store = WITH_PEOPLE if conn.msgtype.startswith("people_msgs/") else STANDARD
            msg = store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
            if conn.topic != TOPICS.tf.name and conn.topic != TOPICS.markers.name:
                assert stamp(msg) == log_ns
            stamps.setdefault(conn.topic, []).append(log_ns)
    n = len(results)
    with_target = sum(r.target_id is not None for r in results)
    assert with_target < n
    assert counts == {TOPICS.people.name: n, TOPICS.markers.name: n, TOPICS.tf.name: n, TOPICS.people_msgs.name: n,
                      TOPICS.target.name: with_target, TOPICS.image.name: 12}
    assert summary["messages"] == dict(sorted(counts.items())) and summary["frames"] == n
    assert stamps[TOPICS.people.name] == [ORIGIN + round(r.t * 1e9) for r in results]
    with pytest.raises(KeyError):
        STANDARD.types["people_msgs/msg/People"]  # people_msgs really comes from the registered definition


def test_the_mcap_reads_back_with_the_mcap_library(written):
    out, results, _ = written
    (mcap_file,) = out.glob("*.mcap")
    seen = Counter()
    with mcap_file.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        header_profile = reader.get_header().profile
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            seen[(channel.topic, schema.name)] += 1
            if channel.topic == TOPICS.people.name and seen[(channel.topic, schema.name)] == len(results):
                last_people = decoded
            if channel.topic == TOPICS.image.name:
                img = cv2.imdecode(np.frombuffer(bytes(decoded.data), np.uint8), cv2.IMREAD_COLOR)
                assert img.shape == (960, 1920, 3)
                assert img[:30, :30].min() > 240 and abs(int(img[500, 900, 0]) - 90) < 6  # the overlay drawn
    assert header_profile == "ros2"
    assert seen[(TOPICS.markers.name, "visualization_msgs/msg/MarkerArray")] == len(results)
    assert seen[(TOPICS.people_msgs.name, "people_msgs/msg/People")] == len(results)
    expect = [v for t in results[-1].tracks if t.confirmed for v in (t.x, t.y)]
    assert [v for p in last_people.poses for v in (p.position.x, p.position.y)] == pytest.approx(expect)


def test_markers_delete_the_track_that_ended(written):
    out, results, _ = written
    M = STANDARD.types["visualization_msgs/msg/Marker"]
    deleted = []
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == TOPICS.markers.name]
        for conn, log_ns, raw in reader.messages(conns):
            arr = STANDARD.deserialize_cdr(raw, conn.msgtype)
            deleted += [(log_ns, m.ns, m.id) for m in arr.markers if m.action == M.DELETE and m.ns == "person"]
    assert (ORIGIN + round(results[110].t * 1e9), "person", 2) in deleted


def test_output_stamps_are_the_input_bag_stamps(tmp_path):
    path, stamps, _ = image_bag(tmp_path, "mcap", n=5)
    template = simulated_results("robot_turning", 120)[50]
    out = tmp_path / "tracks"
    with BagSource(path) as src, BagWriter(out, RosOutputOptions(time_origin_ns=src.clock.origin_ns)) as w:
        for f in src:
            w.write(replace(template, frame=f.index, t=f.t))
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == TOPICS.people.name]
        got = [stamp(reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages(conns)]
    assert got == stamps and stamps[0] == T0_NS


def test_a_failure_leaves_no_bag_and_an_existing_target_is_refused(tmp_path):
    out = tmp_path / "tracks"
    results = simulated_results("robot_turning", 120)
    with pytest.raises(RuntimeError):
        with BagWriter(out) as w:
            w.write(results[30])
            raise RuntimeError("the pipeline failed")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(InputError, match="exists already"):
        BagWriter(out)
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and len(list(tmp_path.iterdir())) == 1


def test_a_bag_without_images_tf_or_people_msgs(tmp_path):
    out = tmp_path / "small"
    with BagWriter(out, RosOutputOptions(tf=False, people_msgs=False)) as w:
        for r in simulated_results("robot_turning", 120)[:20]:
            w.write(r, np.zeros((960, 1920, 3), np.uint8))  # images=False: the frame is not written
    with AnyReader([Path(out)]) as reader:
        assert sorted(c.topic for c in reader.connections) == sorted([TOPICS.people.name, TOPICS.target.name, TOPICS.markers.name])
