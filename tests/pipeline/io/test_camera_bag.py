"""CameraBagWriter / video_to_bag: a recording as a robot makes it, read back by BagSource and
read_bag_odometry (the formats' own library on both sides)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from bags import panorama
from media import write_mjpg_avi

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.bag_odometry import read_bag_odometry
from panotrack.pipeline.io.bag_source import BagSource
from panotrack.pipeline.io.camera_bag import BAG_FORMATS, CameraBagWriter, bag_target, video_to_bag
from panotrack.pipeline.io.sources import open_source

T0 = 1_700_000_000_000_000_000


@pytest.mark.parametrize("fmt", BAG_FORMATS)
@pytest.mark.parametrize("image_format", ["png", "bgr8", "rgb8", "jpeg"])
def test_frames_stamps_and_odometry_read_back(tmp_path, fmt, image_format):
    path = bag_target(tmp_path, "run", fmt)
    images = [panorama(i) for i in range(6)]
    with CameraBagWriter(path, fmt, image_format=image_format, tf=True) as bag:
        for i, img in enumerate(images):
            stamp = T0 + i * 100_000_000
            bag.image(stamp, img)
            bag.odometry(stamp, 0.2 * i, -0.1 * i, 0.3 * i)
    with BagSource(path) as src:
        frames = list(src)
        odo = read_bag_odometry(path, src.clock)
        assert src.clock.origin_ns == T0 and src.describe()["clock"] == "header stamps"
    assert [f.t for f in frames] == pytest.approx([0.1 * i for i in range(6)])
    for f, img in zip(frames, images):
        err = np.abs(f.image.astype(int) - img.astype(int)).mean()
        assert err == 0 if image_format != "jpeg" else err < 4
    p = odo.pose_at(0.25)  # between samples 2 and 3
    assert (p.x, p.y, p.yaw) == pytest.approx((0.5, -0.25, 0.75))
    assert odo.source == "/odom"


def test_an_existing_target_is_refused_and_a_failed_write_leaves_nothing(tmp_path):
    (tmp_path / "taken").mkdir()
    with pytest.raises(InputError, match="exists already"):
        CameraBagWriter(tmp_path / "taken", "mcap")
    with pytest.raises(RuntimeError):
        with CameraBagWriter(tmp_path / "half", "mcap") as bag:
            bag.image(T0, panorama(0))
            raise RuntimeError("the recording stops")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_video_to_bag_keeps_the_video_frames_and_times(tmp_path):
    video = write_mjpg_avi(tmp_path / "v.avi", [panorama(i) for i in range(5)], fps=5.0)
    summary = video_to_bag(video, tmp_path / "v_bag", "mcap", poses=lambda t: (t, 0.0, math.pi * t), image_format="png")
    assert summary["images"] == summary["odometry"] == 5
    with open_source(video) as a, open_source(tmp_path / "v_bag") as b:
        for fa, fb in zip(a, b):
            assert fa.index == fb.index and fa.t == pytest.approx(fb.t) and np.array_equal(fa.image, fb.image)


def test_open_source_routes_bags_and_refuses_a_topic_for_anything_else(tmp_path):
    video = write_mjpg_avi(tmp_path / "v.avi", [panorama(i) for i in range(2)])
    video_to_bag(video, tmp_path / "b.bag", "rosbag1")
    assert open_source(tmp_path / "b.bag").kind == "bag"
    with pytest.raises(InputError, match="is not a ROS bag"):
        open_source(video, image_topic="/camera/image/compressed")
    with pytest.raises(InputError, match="image topic /other is not in the bag"):
        open_source(tmp_path / "b.bag", image_topic="/other")
