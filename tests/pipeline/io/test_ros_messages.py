"""FrameResult -> ROS 2 messages: contents, geometry, and CDR round trips with rosbags."""
from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest
from results import simulated_results

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.io.people_msgs import ros2_typestore
from panotrack.pipeline.io.ros_messages import (
    NECK_OVER_STATURE, PERSON_RGBA, TARGET_RGBA, FrameMessages, RosOutputOptions, RosTopics, frame_jpeg, lift_keypoints,
    odom_transform, people_msg, people_poses, skeleton_segments, target_point, track_markers,
)
from panotrack.pipeline.types import COCO_SKELETON, FrameResult, TrackOutput

TS = ros2_typestore()
CAM = EquirectCamera(1920, 960)
STAMP = 1_700_000_000_500_000_001


def track(id, x, y, vx=0.0, vy=0.0, confirmed=True, is_target=False, height=1.4, keypoints=None, pos_var=0.0):
    return TrackOutput(id=id, confirmed=confirmed, is_target=is_target, x=x, y=y, height=height, vx=vx, vy=vy,
                       keypoints=keypoints, extra={"pos_var": pos_var})


def result(tracks, target_id=None, robot_pose=(1.0, 2.0, 0.5)):
    extra = {} if robot_pose is None else {"robot_pose": list(robot_pose)}
    return FrameResult(frame=3, t=0.1, image_size=(1920, 960), strategy="sim", target_id=target_id, tracks=tracks, extra=extra)


def cylinder_keypoints(x, y, seed=0):
    """Keypoints of joints on the vertical cylinder through the person: their lift is exact."""
    rng = np.random.default_rng(seed)
    rho, theta = math.hypot(x, y), math.atan2(y, x)
    dtheta = rng.uniform(-0.05, 0.05, 17)
    z = rng.uniform(0.1, 1.7, 17)
    pts = np.stack([rho * np.cos(theta + dtheta), rho * np.sin(theta + dtheta), z], axis=1)
    u, v = CAM.project(pts[:, 0], pts[:, 1], pts[:, 2])
    return np.stack([u, v, np.full(17, 0.9)], axis=1), pts


def roundtrip(msg, msgtype):
    return TS.deserialize_cdr(TS.serialize_cdr(msg, msgtype), msgtype)


def test_people_are_the_confirmed_tracks_facing_along_their_velocity():
    r = result([track(1, 2.0, 1.0, vx=0.0, vy=0.5), track(2, -1.0, 0.0, vx=0.05), track(3, 4.0, 0.0, confirmed=False)])
    msg = roundtrip(people_poses(TS, r, STAMP), "geometry_msgs/msg/PoseArray")
    assert msg.header.frame_id == "base_link"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_000, 500_000_001)
    assert [(p.position.x, p.position.y, p.position.z) for p in msg.poses] == [(2.0, 1.0, 0.0), (-1.0, 0.0, 0.0)]
    q = msg.poses[0].orientation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(math.pi / 2)  # moving left
    assert (msg.poses[1].orientation.z, msg.poses[1].orientation.w) == (0.0, 1.0)  # standing: no heading


def test_target_point_only_with_a_target():
    assert target_point(TS, result([track(1, 2.0, 1.0)]), STAMP) is None
    msg = target_point(TS, result([track(1, 2.0, 1.0), track(2, 3.0, -1.0, is_target=True)], target_id=2), STAMP)
    msg = roundtrip(msg, "geometry_msgs/msg/PointStamped")
    assert (msg.point.x, msg.point.y, msg.point.z, msg.header.frame_id) == (3.0, -1.0, 0.0, "base_link")


def test_tf_places_the_robot_in_odom():
    msg = roundtrip(odom_transform(TS, result([]), STAMP), "tf2_msgs/msg/TFMessage")
    (tr,) = msg.transforms
    assert (tr.header.frame_id, tr.child_frame_id) == ("odom", "base_link")
    assert (tr.transform.translation.x, tr.transform.translation.y) == (1.0, 2.0)
    assert 2 * math.atan2(tr.transform.rotation.z, tr.transform.rotation.w) == pytest.approx(0.5)
    assert odom_transform(TS, result([], robot_pose=None), STAMP) is None


def test_keypoints_are_lifted_at_the_track_range():
    kp, pts = cylinder_keypoints(3.0, -2.0)
    np.testing.assert_allclose(lift_keypoints(CAM, kp, math.hypot(3.0, -2.0)), pts, atol=1e-9)
    kp[[5, 11]] = [0.0, 0.0, 0.1]  # left shoulder and left hip not seen
    segs = skeleton_segments(CAM, track(1, 3.0, -2.0, keypoints=kp), keypoint_threshold=0.3)
    assert len(segs) == sum(1 for a, b in COCO_SKELETON if {a, b}.isdisjoint({5, 11}))
    assert skeleton_segments(CAM, track(1, 3.0, -2.0), 0.3) == []


def test_markers_per_track_and_deletes_when_tracks_end():
    kp, pts = cylinder_keypoints(2.0, 0.5)
    first = result([track(1, 2.0, 0.5, keypoints=kp, is_target=True, height=1.435), track(2, -3.0, 1.0)], target_id=1)
    arr, shown = track_markers(TS, first, STAMP, CAM)
    arr = roundtrip(arr, "visualization_msgs/msg/MarkerArray")
    M = TS.types["visualization_msgs/msg/Marker"]
    by = {(m.ns, m.id): m for m in arr.markers}
    assert set(by) == {("person", 1), ("label", 1), ("skeleton", 1), ("person", 2), ("label", 2)} == shown
    cyl = by[("person", 1)]
    assert cyl.type == M.CYLINDER and cyl.action == M.ADD and cyl.header.frame_id == "base_link"
    assert cyl.scale.z == pytest.approx(1.435 / NECK_OVER_STATURE) and cyl.pose.position.z == pytest.approx(cyl.scale.z / 2)
    assert (cyl.color.r, cyl.color.g, cyl.color.b, cyl.color.a) == pytest.approx(TARGET_RGBA)
    assert (by[("person", 2)].color.r, by[("person", 2)].color.a) == pytest.approx((PERSON_RGBA[0], PERSON_RGBA[3]))
    assert by[("label", 1)].type == M.TEXT_VIEW_FACING and by[("label", 1)].text == "1 target" and by[("label", 2)].text == "2"
    line = by[("skeleton", 1)]
    assert line.type == M.LINE_LIST and len(line.points) == 2 * len(COCO_SKELETON)
    a, b = COCO_SKELETON[0]
    assert (line.points[0].x, line.points[0].y, line.points[0].z) == pytest.approx(tuple(pts[a]))
    assert (line.points[1].x, line.points[1].y, line.points[1].z) == pytest.approx(tuple(pts[b]))
    # next frame: track 2 ended, track 1 not seen by the detector (no skeleton)
    second = result([track(1, 2.1, 0.5, is_target=True)], target_id=1)
    arr, shown = track_markers(TS, second, STAMP + 10**8, CAM, shown)
    deletes = sorted((m.ns, m.id) for m in arr.markers if m.action == M.DELETE)
    assert deletes == [("label", 2), ("person", 2), ("skeleton", 1)]
    assert shown == {("person", 1), ("label", 1)}


def test_people_msgs_person_per_track():
    r = result([track(4, 1.0, 2.0, vx=0.3, vy=-0.1, is_target=True, pos_var=0.25), track(5, 0.0, -1.0)], target_id=4)
    msg = roundtrip(people_msg(TS, r, STAMP), "people_msgs/msg/People")
    p, q = msg.people
    assert (p.name, p.position.x, p.position.y, p.velocity.x, p.velocity.y) == ("4", 1.0, 2.0, 0.3, -0.1)
    assert p.reliability == pytest.approx(0.8) and q.reliability == 1.0
    assert list(p.tagnames) == ["track_id", "target"] and list(p.tags) == ["4", "true"] and list(q.tags) == ["5", "false"]


def test_a_frame_of_the_real_pipeline_gives_every_topic():
    results = simulated_results("robot_turning", 120)
    enc = FrameMessages(TS)
    topics = RosTopics()
    r = next(r for r in results if r.target_id is not None and any(t.keypoints is not None for t in r.tracks if t.confirmed))
    msgs = dict((topic.name, (topic, msg)) for topic, msg in enc.messages(r, STAMP, jpeg=b"\xff\xd8fake"))
    assert set(msgs) == {topics.people.name, topics.target.name, topics.markers.name, topics.image.name, topics.tf.name,
                         topics.people_msgs.name}
    for topic, msg in msgs.values():
        back = roundtrip(msg, topic.msgtype)
        assert dataclasses.fields(back) and back.__msgtype__ == topic.msgtype
    poses = msgs[topics.people.name][1].poses
    assert len(poses) == sum(t.confirmed for t in r.tracks) >= 1
    # the robot_turning robot has turned: /tf carries the pose the tracker used
    tr = msgs[topics.tf.name][1].transforms[0]
    assert 2 * math.atan2(tr.transform.rotation.z, tr.transform.rotation.w) == pytest.approx(r.extra["robot_pose"][2], abs=1e-4)


def test_the_image_is_drawn_on_a_copy_scaled_down_and_stamped_like_the_rest():
    frame = np.full((960, 1920, 3), 90, np.uint8)

    def overlay(img, res):
        img[:100, :100] = 255
        return img

    opts = RosOutputOptions(time_origin_ns=STAMP, images=True, overlay=overlay, image_width=960)
    out = cv2.imdecode(np.frombuffer(frame_jpeg(frame, result([]), opts), np.uint8), cv2.IMREAD_COLOR)
    assert out.shape == (480, 960, 3) and out[:40, :40].min() > 240 and frame.max() == 90
    stamp, msgs = FrameMessages(TS, opts).frame(result([track(1, 2.0, 0.0)]), frame)
    assert stamp == STAMP + 100_000_000  # t = 0.1 s
    image = next(m for t, m in msgs if t.name == "/panotrack/image")
    assert (image.header.stamp.sec, image.header.stamp.nanosec) == divmod(stamp, 10**9)
    assert all(t.name != "/panotrack/image" for t, _ in FrameMessages(TS, RosOutputOptions()).frame(result([]), frame)[1])
