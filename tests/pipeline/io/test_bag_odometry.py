"""Odometry from a bag (nav_msgs/Odometry or tf) on the image frames' clock."""
from __future__ import annotations

import math

import numpy as np
import pytest
from bags import FORMATS, T0_NS, BagBuilder, bag_path, jpeg, panorama, png

from panotrack.pipeline.config import PanotrackConfig
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.bag_odometry import read_bag_odometry, yaw_from_quaternion
from panotrack.pipeline.io.bag_source import BagClock, BagSource
from panotrack.pipeline.runner import TrackingPipeline
from panotrack.pipeline.scenes.observation_sim import simulate
from panotrack.pipeline.scenes.suite import get_scene
from panotrack.pipeline.tracking.odometry import CsvOdometry
from panotrack.app.bench.tracker_sim import SimStrategy
from panotrack.pipeline.scenes.video import odometry_csv

CLOCK = BagClock(T0_NS)


def ns(t: float) -> int:
    return T0_NS + round(t * 1e9)


@pytest.mark.parametrize("fmt", FORMATS)
def test_odometry_topic_gives_the_robot_pose_at_each_frame(tmp_path, fmt):
    """Every 5th frame of the robot_turning scene as images, its robot poses at 3x that rate
    on /odom (between the images: what pose_at interpolates)."""
    scene = get_scene("robot_turning")
    b = BagBuilder(bag_path(tmp_path, fmt), fmt)
    data = png(panorama(0))
    shown = list(range(0, 300, 5))
    for i in shown:
        b.compressed("/camera/image/compressed", ns(scene.time_of(i)), data, "png")
    odo_times = [k * 5 / (3 * scene.fps) for k in range(3 * len(shown))]
    for t in odo_times:
        b.odometry("/odom", ns(t), *scene.robot.pose(t))
    path = b.write()
    with BagSource(path) as src:
        frames = list(src)
        odo = read_bag_odometry(path, src.clock)
    assert odo.source == "/odom" and len(odo) == len(odo_times) and odo.skipped_rows == 0
    yaws = []
    for f in frames:
        p = odo.pose_at(f.t)
        x, y, yaw = scene.robot_pose_at(shown[f.index])
        assert (p.x, p.y) == pytest.approx((x, y), abs=1e-9)
        assert math.remainder(p.yaw - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        yaws.append(p.yaw)
    assert abs(yaws[-1] - yaws[0]) > 0.3, "the scene turns the robot"


def test_yaw_from_quaternion():
    for yaw in (0.0, 1.2, -2.5, math.pi):
        assert yaw_from_quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)) == pytest.approx(yaw)
    # a robot pitched 0.2 rad and yawed 0.7 rad (z-y-x order) still has yaw 0.7
    cy, sy, cp, sp = math.cos(0.35), math.sin(0.35), math.cos(0.1), math.sin(0.1)
    assert yaw_from_quaternion(-sy * sp, cy * sp, sy * cp, cy * cp) == pytest.approx(0.7)


@pytest.mark.parametrize("fmt", ["mcap", "rosbag1"])
def test_tf_chain_through_an_intermediate_frame(tmp_path, fmt):
    b = BagBuilder(bag_path(tmp_path, fmt), fmt)
    b.compressed("/pano", T0_NS, png(panorama(0)), "png")
    # base_footprint -> base_link is static: 0.2 m ahead, turned 0.1 rad
    b.tf(T0_NS, [("base_footprint", "base_link", 0.2, 0.0, 0.1)], topic="/tf_static")
    for k in range(20):
        t = k * 0.05
        b.tf(ns(t), [("map", "odom", 5.0, 5.0, 1.0), ("odom", "base_footprint", 1.0 * t, 0.5 * t, 0.4 * t),
                     ("base_link", "camera", 0.0, 0.0, 0.0)])
    path = b.write()
    odo = read_bag_odometry(path, CLOCK)
    assert odo.source == "tf odom -> base_footprint -> base_link"
    for t, tol in ((0.0, 1e-9), (0.35, 1e-9), (0.95, 1e-9), (0.33, 1e-4)):  # 0.33: between samples
        p = odo.pose_at(t)
        yaw = 0.4 * t
        expect = (1.0 * t + 0.2 * math.cos(yaw), 0.5 * t + 0.2 * math.sin(yaw), yaw + 0.1)
        assert (p.x, p.y, p.yaw) == pytest.approx(expect, abs=tol)
    # other frame names
    odo = read_bag_odometry(path, CLOCK, odom_frame="map", base_frame="base_footprint")
    assert odo.pose_at(0.0).x == pytest.approx(5.0)


def test_an_odometry_topic_wins_over_tf_and_tf_can_be_asked_for(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    b.compressed("/pano", T0_NS, png(panorama(0)), "png")
    for k in range(5):
        b.odometry("/wheel/odom", ns(k * 0.1), 1.0, 0.0, 0.0)
        b.tf(ns(k * 0.1), [("odom", "base_link", 2.0, 0.0, 0.0)])
    path = b.write()
    assert read_bag_odometry(path, CLOCK).pose_at(0.2).x == pytest.approx(1.0)
    assert read_bag_odometry(path, CLOCK, odom_topic="/tf").pose_at(0.2).x == pytest.approx(2.0)
    assert read_bag_odometry(path, CLOCK, odom_topic="/wheel/odom").source == "/wheel/odom"


def test_ambiguous_missing_and_wrong_odometry(tmp_path):
    b = BagBuilder(tmp_path / "two", "sqlite3")
    b.compressed("/pano", T0_NS, png(panorama(0)), "png")
    b.odometry("/odom", T0_NS, 0.0, 0.0, 0.0)
    b.odometry("/odometry/filtered", T0_NS, 0.0, 0.0, 0.0)
    two = b.write()
    with pytest.raises(InputError, match=r"2 odometry topics \(/odom, /odometry/filtered\): choose one with --odom-topic"):
        read_bag_odometry(two, CLOCK)
    with pytest.raises(InputError, match="odometry topic /pano is a sensor_msgs/msg/CompressedImage topic"):
        read_bag_odometry(two, CLOCK, odom_topic="/pano")
    b = BagBuilder(tmp_path / "none", "sqlite3")
    b.compressed("/pano", T0_NS, png(panorama(0)), "png")
    b.tf(T0_NS, [("odom", "base_footprint", 0.0, 0.0, 0.0)])
    none = b.write()
    assert read_bag_odometry(none, CLOCK) is None  # no Odometry topic; tf does not reach base_link
    with pytest.raises(InputError, match="does not link odom to base_link"):
        read_bag_odometry(none, CLOCK, odom_topic="/tf")


def test_odometry_follows_the_images_onto_receive_time(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    for i in range(3):
        b.compressed("/pano", 0, png(panorama(i)), "png", log_ns=T0_NS + i * 10**8)
    for k in range(3):
        b.odometry("/odom", T0_NS + 100 * 10**9 + k * 10**8, float(k), 0.0, 0.0)
    path = b.write()
    with BagSource(path) as src:
        assert src.clock.use_receive_time
        odo = read_bag_odometry(path, src.clock)
    # the builder writes odometry with receive time = header stamp, 100 s after the first image
    assert odo.pose_at(100.1).x == pytest.approx(1.0)


def test_the_turning_scene_tracks_the_same_from_the_bag_as_from_csv_odometry(tmp_path):
    """The robot_turning scene, simulated detections: odometry from the bag's /odom and frame
    times from its stamps give the same ground-frame tracks as the scene's CSV odometry."""
    scene = get_scene("robot_turning")
    n = 150
    frames = simulate(scene, seed=0, frames=range(n), p_false=0.0)
    blank = np.zeros((scene.height, scene.width, 3), np.uint8)
    b = BagBuilder(tmp_path / "run", "mcap")
    data = jpeg(blank)
    for i in range(n):
        b.compressed("/pano", ns(scene.time_of(i)), data)
        b.odometry("/odom", ns(scene.time_of(i)), *scene.robot_pose_at(i))
    path = b.write()
    csv = tmp_path / "odometry.csv"
    csv.write_text(odometry_csv(scene))

    def run(odometry, times):
        pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(frames), odometry=odometry)
        return [pipe.process(img, i, t) for i, t, img in times]

    with BagSource(path) as src:
        bag_frames = [(f.index, f.t, f.image) for f in src]
        odo = read_bag_odometry(path, src.clock)
    from_bag = run(odo, bag_frames)
    from_csv = run(CsvOdometry(csv), [(i, scene.time_of(i), blank) for i in range(n)])
    assert abs(scene.robot_pose_at(n - 1)[2] - scene.robot_pose_at(0)[2]) > 0.5
    for a, c in zip(from_bag, from_csv):
        assert a.extra["robot_pose"] == pytest.approx(c.extra["robot_pose"], abs=1e-4)
        assert [t.id for t in a.tracks] == [t.id for t in c.tracks]
        for ta, tc in zip(a.tracks, c.tracks):
            assert ta.extra["world"] == pytest.approx(tc.extra["world"], abs=1e-3)
    # and the tracks are right: every person's world position found at the end
    for p in frames[-1].truth:
        best = min(from_bag[-1].tracks, key=lambda t: math.dist(t.extra["world"], (p.world_x, p.world_y)))
        assert math.dist(best.extra["world"], (p.world_x, p.world_y)) < 0.3
