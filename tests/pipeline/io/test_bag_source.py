"""BagSource: frames, stamps, topic choice and every bad input, on bags written by rosbags."""
from __future__ import annotations

import numpy as np
import pytest
from bags import FORMATS, T0_NS, BagBuilder, bag_path, image_bag, jpeg, panorama, png

import cv2
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.bag_source import BagSource, decode_image, is_bag


def read_all(src) -> list:
    return list(src)


@pytest.mark.parametrize("fmt", FORMATS)
def test_frames_and_stamps_read_back_exactly(tmp_path, fmt):
    path, stamps, images = image_bag(tmp_path, fmt, n=12, fps=10.0)
    with BagSource(path) as src:
        assert src.frame_count == 12
        assert src.fps == pytest.approx(10.0)
        frames = read_all(src)
        d = src.describe()
    assert [f.index for f in frames] == list(range(12))
    assert [f.t for f in frames] == [(s - stamps[0]) / 1e9 for s in stamps]
    for f, img in zip(frames, images):
        assert f.image.dtype == np.uint8 and f.image.flags.writeable
        np.testing.assert_array_equal(f.image, img)  # PNG: lossless
    assert d["kind"] == "bag" and d["image_topic"] == "/camera/image/compressed"
    assert d["storage"] == {"mcap": "mcap", "sqlite3": "sqlite3", "rosbag1": "rosbag1"}[fmt]
    assert d["clock"] == "header stamps" and d["time_origin_ns"] == T0_NS
    assert d["stamps"] == {"gaps": 0, "duplicates": 0, "out_of_order": 0, "zero_stamps": 0, "largest_gap_s": 0.0}
    # the writer maps frame times back to the bag's stamps, to the nanosecond
    assert [src.stamp_ns(f.t) for f in frames] == stamps


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3"])
def test_a_rosbag2_storage_file_opens_alone(tmp_path, fmt):
    path, stamps, images = image_bag(tmp_path, fmt, n=4)
    storage = next(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
    with BagSource(storage) as src:
        frames = read_all(src)
    assert len(frames) == 4
    np.testing.assert_array_equal(frames[3].image, images[3])
    # a folder that lost its metadata.yaml still opens through its one storage file
    (path / "metadata.yaml").unlink()
    assert is_bag(path)
    with BagSource(path) as src:
        assert len(read_all(src)) == 4


def test_jpeg_frames_decode_as_opencv_decodes_them(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    data = [jpeg(panorama(i)) for i in range(3)]
    for i, d in enumerate(data):
        b.compressed("/pano/compressed", T0_NS + i * 50_000_000, d)
    with BagSource(b.write()) as src:
        frames = read_all(src)
    for f, d in zip(frames, data):
        np.testing.assert_array_equal(f.image, cv2.imdecode(np.frombuffer(d, np.uint8), cv2.IMREAD_COLOR))
    assert src.fps == pytest.approx(20.0)


@pytest.mark.parametrize("fmt", ["mcap", "rosbag1"])
@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "mono8", "rgba8", "bgra8"])
def test_raw_images_in_every_encoding_with_row_padding(tmp_path, fmt, encoding):
    bgr = panorama(5)
    if encoding == "mono8":
        stored, expect = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), None
        expect = cv2.cvtColor(stored, cv2.COLOR_GRAY2BGR)
    else:
        code = {"rgb8": cv2.COLOR_BGR2RGB, "bgr8": None, "rgba8": cv2.COLOR_BGR2RGBA, "bgra8": cv2.COLOR_BGR2BGRA}[encoding]
        stored, expect = (bgr if code is None else cv2.cvtColor(bgr, code)), bgr
    b = BagBuilder(bag_path(tmp_path, fmt), fmt)
    b.raw("/camera/image_raw", T0_NS, stored, encoding, pad=8)
    b.raw("/camera/image_raw", T0_NS + 100_000_000, stored, encoding)
    with BagSource(b.write()) as src:
        frames = read_all(src)
    assert len(frames) == 2
    for f in frames:
        np.testing.assert_array_equal(f.image, expect)


def test_seek_forward_back_and_past_the_end(tmp_path):
    path, stamps, images = image_bag(tmp_path, "mcap", n=30)
    with BagSource(path) as src:
        src.seek(25)  # beyond what the source has read so far
        f = next(src)
        assert (f.index, f.t) == (25, (stamps[25] - stamps[0]) / 1e9)
        np.testing.assert_array_equal(f.image, images[25])
        src.seek(3)
        assert [next(src).index for _ in range(3)] == [3, 4, 5]
        src.seek(30)
        with pytest.raises(StopIteration):
            next(src)
        src.seek(0)
        assert len(read_all(src)) == 30


def test_seek_between_messages_received_at_the_same_instant(tmp_path):
    b = BagBuilder(tmp_path / "run", "sqlite3")
    for i in range(6):
        # pairs of frames share a receive time; their stamps differ
        b.compressed("/pano", T0_NS + i * 100_000_000, png(panorama(i)), "png", log_ns=T0_NS + (i // 2) * 200_000_000)
    with BagSource(b.write()) as src:
        for i in (5, 3, 1, 4, 0):
            src.seek(i)
            f = next(src)
            assert f.index == i
            np.testing.assert_array_equal(f.image, panorama(i))


def test_irregular_stamps_are_passed_on_and_counted(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    # 10 Hz with one repeated stamp, one going back and a 1 s gap
    offsets_ms = [0, 100, 200, 200, 300, 250, 400, 1400, 1500]
    for k, ms in enumerate(offsets_ms):
        b.compressed("/pano", T0_NS + ms * 1_000_000, png(panorama(k)), "png", log_ns=T0_NS + k * 100_000_000)
    with BagSource(b.write()) as src:
        ts = [f.t for f in src]
        stats = src.describe()["stamps"]
    assert ts == pytest.approx([ms / 1000 for ms in offsets_ms])
    assert stats == {"gaps": 1, "duplicates": 1, "out_of_order": 1, "zero_stamps": 0, "largest_gap_s": 1.0}


def test_headers_without_stamps_fall_back_to_receive_time(tmp_path):
    b = BagBuilder(tmp_path / "run.bag", "rosbag1")
    for i in range(4):
        b.compressed("/pano", 0, png(panorama(i)), "png", log_ns=T0_NS + i * 40_000_000)
    with BagSource(b.write()) as src:
        ts = [f.t for f in src]
        d = src.describe()
    assert ts == pytest.approx([0.0, 0.04, 0.08, 0.12])
    assert d["clock"].startswith("receive time") and d["time_origin_ns"] == T0_NS
    assert src.fps == pytest.approx(25.0)


def test_a_zero_stamp_mid_stream_is_timed_on_the_header_clock(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    for i in range(4):
        stamp = 0 if i == 2 else T0_NS + i * 100_000_000
        b.compressed("/pano", stamp, png(panorama(i)), "png", log_ns=T0_NS + 5_000_000 + i * 100_000_000)
    with BagSource(b.write()) as src:
        ts = [f.t for f in src]
        assert src.stamp_stats.zero_stamps == 1
    assert ts == pytest.approx([0.0, 0.1, 0.2, 0.3])


# -- choosing the image topic ---------------------------------------------------------------------

def two_topic_bag(tmp_path, second_size):
    b = BagBuilder(tmp_path / "run", "mcap")
    for i in range(3):
        b.compressed("/theta/image/compressed", T0_NS + i * 10**8, png(panorama(i)), "png")
        b.raw("/front/image_raw", T0_NS + i * 10**8, panorama(i, second_size), "bgr8")
    b.string("/chatter", T0_NS, "hello")
    return b.write()


def test_the_single_panoramic_topic_is_chosen(tmp_path):
    with BagSource(two_topic_bag(tmp_path, (160, 120))) as src:
        assert src.topic.name == "/theta/image/compressed"
        assert next(src).image.shape == (128, 256, 3)


def test_several_panoramic_topics_need_a_choice_and_the_error_lists_them(tmp_path):
    path = two_topic_bag(tmp_path, (512, 256))
    with pytest.raises(InputError) as err:
        BagSource(path)
    msg = str(err.value)
    assert "\n" not in msg and "--image-topic" in msg
    assert "/theta/image/compressed (sensor_msgs/msg/CompressedImage, 256x128, 3 messages)" in msg
    assert "/front/image_raw (sensor_msgs/msg/Image, 512x256, 3 messages)" in msg
    with BagSource(path, image_topic="/front/image_raw") as src:
        assert next(src).image.shape == (256, 512, 3)


def test_the_only_image_topic_is_chosen_whatever_its_shape(tmp_path):
    b = BagBuilder(tmp_path / "run", "sqlite3")
    b.raw("/cam", T0_NS, panorama(0, (320, 180)), "bgr8")  # 16:9, a squeezed full sphere
    with BagSource(b.write()) as src:
        assert src.topic.size == (320, 180)


def test_a_named_topic_that_is_not_an_image_or_missing(tmp_path):
    path = two_topic_bag(tmp_path, (160, 120))
    with pytest.raises(InputError, match="/chatter is a std_msgs/msg/String topic, not an image"):
        BagSource(path, image_topic="/chatter")
    with pytest.raises(InputError, match="/nope is not in the bag"):
        BagSource(path, image_topic="/nope")


@pytest.mark.parametrize("fmt", FORMATS)
def test_no_image_topic(tmp_path, fmt):
    b = BagBuilder(bag_path(tmp_path, fmt), fmt)
    b.odometry("/odom", T0_NS, 0.0, 0.0, 0.0)
    with pytest.raises(InputError, match=r"has no image topic .*it has /odom \(nav_msgs/msg/Odometry\)"):
        BagSource(b.write())


# -- damaged input --------------------------------------------------------------------------------

@pytest.mark.parametrize("fmt", FORMATS)
def test_a_truncated_bag_is_one_clear_error(tmp_path, fmt):
    path, _, _ = image_bag(tmp_path, fmt, n=8)
    b = BagBuilder(path, fmt)
    f = b.storage_file()
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as err:
        BagSource(path)
    assert "truncated or damaged" in str(err.value) and "reindex" in str(err.value)
    assert "\n" not in str(err.value)


def test_undecodable_messages_are_skipped_and_counted(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    for i in range(6):
        data = b"\xff\xd8 not a jpeg" if i in (1, 4) else jpeg(panorama(i))
        b.compressed("/pano", T0_NS + i * 10**8, data)
    with BagSource(b.write()) as src:
        frames = read_all(src)
        d = src.describe()
    assert [f.index for f in frames] == [0, 2, 3, 5]  # indices stay the message positions
    assert src.skipped == 2 and d["skipped"] == 2
    assert d["last_decode_error"].startswith("message 4: compressed data (jpeg")


def test_a_bag_whose_images_never_decode(tmp_path):
    b = BagBuilder(tmp_path / "run", "mcap")
    for i in range(3):
        b.compressed("/pano", T0_NS + i * 10**8, b"garbage")
    with pytest.raises(InputError, match="none of the 3 messages on /pano decodes as an image"):
        BagSource(b.write())
    b = BagBuilder(tmp_path / "yuv", "mcap")
    b.raw("/pano", T0_NS, np.zeros((128, 256, 2), np.uint8), "yuv422")
    with pytest.raises(InputError, match="none of the 1 messages"):
        BagSource(b.write())


def test_decode_image_says_why():
    b = BagBuilder("unused", "mcap")
    msg = b.T["sensor_msgs/msg/Image"](header=b.header(0), height=4, width=4, encoding="yuv422", is_bigendian=0,
                                       step=8, data=np.zeros(32, np.uint8))
    with pytest.raises(ValueError, match="encoding 'yuv422' is not supported"):
        decode_image(msg)
    short = b.T["sensor_msgs/msg/Image"](header=b.header(0), height=4, width=4, encoding="rgb8", is_bigendian=0,
                                         step=12, data=np.zeros(20, np.uint8))
    with pytest.raises(ValueError, match="needs 48 bytes, has 20"):
        decode_image(short)


def test_not_a_bag(tmp_path):
    fake = tmp_path / "notes.mcap"
    fake.write_text("hello")
    with pytest.raises(InputError, match="is not a ROS bag: notes.mcap does not start like an MCAP file"):
        BagSource(fake)
    empty = tmp_path / "empty.bag"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="is an empty file"):
        BagSource(empty)
    with pytest.raises(InputError, match="not found"):
        BagSource(tmp_path / "missing.db3")
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"\x00" * 64)
    with pytest.raises(InputError, match="is not a ROS bag"):
        BagSource(video)


def test_is_bag_routes_paths(tmp_path):
    path, _, _ = image_bag(tmp_path, "mcap", n=1)
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "0001.png"), panorama(0))
    assert is_bag(path) and is_bag(tmp_path / "x.db3") and is_bag(tmp_path / "x.BAG") and is_bag(tmp_path / "a.mcap")
    assert not is_bag(frames) and not is_bag(tmp_path / "clip.mp4")
