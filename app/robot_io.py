"""The robot side of the commands that read input or publish results (docs/robot.md):

- bag input flags (`--image-topic`, `--odom-topic`, `--odom-frame`, `--base-frame`) and the
  odometry they pick: an explicit `--odometry CSV` wins, else the bag's own (an Odometry topic
  or the tf chain odom -> base_link), else none;
- outputs: `--out-bag DIR [--bag-images]` (a rosbag2 MCAP written by pipeline.io.bag_recorder
  on its own thread) and `--rosbridge URL` (pipeline.io.rosbridge, never waits for the bridge).

Stamps: with a bag as input the output carries the input images' own header stamps (the
source's clock origin); otherwise frame time t counts from the wall clock at the start of the
run, so a live ROS graph sees current stamps.
"""
from __future__ import annotations

import argparse
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.sources import FrameSource
from panotrack.pipeline.types import FrameResult

DEFAULT_BAG_IMAGE_WIDTH = 960  # half a 1920x960 panorama: ~4-5 ms a frame to draw and encode, ~110 MB a minute at 30 fps


def add_bag_input_flags(p: argparse.ArgumentParser, odometry: bool = True) -> None:
    g = p.add_argument_group("ROS bag input (a rosbag2 folder, .mcap, .db3 or ROS 1 .bag)")
    g.add_argument("--image-topic", metavar="TOPIC", default=None,
                   help="the panorama's image topic (default: the one 2:1 image topic, or the only one)")
    if odometry:
        g.add_argument("--odom-topic", metavar="TOPIC", default=None,
                       help="nav_msgs/msg/Odometry topic, or /tf (default: the bag's one Odometry topic, else tf)")
        g.add_argument("--odom-frame", metavar="FRAME", default="odom", help="tf: the ground frame (default odom)")
        g.add_argument("--base-frame", metavar="FRAME", default="base_link", help="tf: the robot frame (default base_link)")


def add_robot_output_flags(p: argparse.ArgumentParser, bag: bool = True) -> None:
    g = p.add_argument_group("robot outputs (ROS 2 topics and messages, docs/robot.md)")
    if bag:
        g.add_argument("--out-bag", metavar="DIR", default=None,
                       help="also write a rosbag2 (MCAP storage) folder: people, target, markers, tf, people_msgs")
        g.add_argument("--bag-images", action="store_true", help="with --out-bag: also /panotrack/image, the frame with overlays")
        g.add_argument("--bag-image-width", type=int, default=DEFAULT_BAG_IMAGE_WIDTH, metavar="PX",
                       help=f"with --bag-images: scale the frame to this width (default {DEFAULT_BAG_IMAGE_WIDTH}; 0 = full size)")
    g.add_argument("--rosbridge", metavar="URL", default=None,
                   help="publish the same topics live to a rosbridge server, e.g. ws://robot:9090")


def open_input(args, path, decode_threads: int | None = None) -> FrameSource:
    """The input source with the --image-topic of args (an error for a non-bag input);
    decode_threads: a video's FFmpeg threads (sources.VideoSource)."""
    from panotrack.pipeline.io.sources import open_source

    return open_source(path, image_topic=getattr(args, "image_topic", None), decode_threads=decode_threads)


def check_bag_only_flags(args, source: FrameSource) -> None:
    if source.kind == "bag":
        return
    given = [f for f, default in (("odom_topic", None), ("odom_frame", "odom"), ("base_frame", "base_link"))
             if getattr(args, f, default) != default]
    if given:
        raise InputError(f"--{given[0].replace('_', '-')}: input {source.path} is not a ROS bag")


@dataclass
class InputOdometry:
    odometry: object | None  # an OdometrySource (pose_at), or None
    label: str | None  # where it came from, for the summary

    def to_json(self) -> dict:
        return {"odometry": self.label}


def csv_odometry(args) -> InputOdometry | None:
    """--odometry CSV, read (a bad file is an error before the input is opened), or None."""
    csv = getattr(args, "odometry", None)
    if not csv:
        return None
    from panotrack.pipeline.tracking.odometry import CsvOdometry

    return InputOdometry(CsvOdometry(csv), f"csv {csv}")


def input_odometry(args, source: FrameSource, csv: InputOdometry | None = None) -> InputOdometry:
    """`csv` (csv_odometry(args)) if given: it wins; else the bag's odometry, else none."""
    check_bag_only_flags(args, source)
    if csv is not None:
        return csv
    if source.kind != "bag":
        return InputOdometry(None, None)
    from panotrack.pipeline.io.bag_odometry import read_bag_odometry

    odo = read_bag_odometry(source.path, source.clock, odom_topic=getattr(args, "odom_topic", None),
                            odom_frame=getattr(args, "odom_frame", "odom"), base_frame=getattr(args, "base_frame", "base_link"))
    return InputOdometry(odo, None if odo is None else f"bag {odo.source}")


def time_origin_ns(source: FrameSource | None) -> int:
    """Stamp of t = 0: the bag's own clock, else now (module docstring)."""
    clock = getattr(source, "clock", None)
    return int(clock.origin_ns) if clock is not None else time.time_ns()


def input_summary(source: FrameSource) -> dict:
    """What the JSON summary says about the input's clock (bags: header stamps or receive time, stamp stats)."""
    d = source.describe()
    if source.kind != "bag":
        return {"input_kind": source.kind, "clock": "frame index / fps"}
    return {"input_kind": "bag", "storage": d["storage"], "image_topic": d["image_topic"], "clock": d["clock"],
            "time_origin_ns": d["time_origin_ns"], "stamps": d["stamps"], "last_decode_error": d["last_decode_error"]}


@dataclass
class RobotOutputs:
    """The outputs a run asked for; `send(result, image)` per frame, `close()` at the end."""

    recorder: object | None = None  # pipeline.io.bag_recorder.BagRecorder
    rosbridge: object | None = None  # pipeline.io.rosbridge.RosbridgePublisher
    wants_images: bool = False
    _closed: bool = field(default=False, repr=False)

    def send(self, result: FrameResult, image: np.ndarray | None) -> None:
        if self.recorder is not None:
            self.recorder.write(result, image)
        if self.rosbridge is not None:
            self.rosbridge.publish(result, None)

    def close(self, ok: bool = True) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            if self.recorder is not None:
                self.recorder.close() if ok else self.recorder.abort()
        finally:
            if self.rosbridge is not None:
                self.rosbridge.close()

    def summary(self) -> dict:
        out = {}
        if self.recorder is not None:
            out["out_bag"] = self.recorder.summary()
        if self.rosbridge is not None:
            out["rosbridge"] = self.rosbridge.stats()
        return out


def overlay_jpeg(width: int | None, quality: int):
    """(image, result) -> JPEG of the frame with the server's overlays, `width` px wide (None: full)."""
    from panotrack.app.server.sessions.panorama_jpeg import render_overlay

    def encode(image: np.ndarray, result: FrameResult) -> bytes:
        return render_overlay(image, result, width or image.shape[1], quality=quality)

    return encode


def robot_outputs(args, source: FrameSource | None, tf: bool = True) -> RobotOutputs:
    """The outputs named by args (none: an empty RobotOutputs); the bag target is checked first.
    tf: publish odom -> base_link (only when the run has odometry or ego-motion)."""
    from panotrack.pipeline.io.ros_messages import JPEG_QUALITY, RosOutputOptions

    out_bag = getattr(args, "out_bag", None)
    if getattr(args, "bag_images", False) and not out_bag:
        raise InputError("--bag-images needs --out-bag DIR")
    width = getattr(args, "bag_image_width", DEFAULT_BAG_IMAGE_WIDTH)
    if width is not None and width < 0:
        raise InputError(f"--bag-image-width must be >= 0 (0 = full size), not {width}")
    origin = time_origin_ns(source)
    outputs = RobotOutputs()
    if out_bag:
        from panotrack.pipeline.io.bag_recorder import BagRecorder

        images = bool(getattr(args, "bag_images", False))
        options = RosOutputOptions(time_origin_ns=origin, images=images, image_width=width or None, tf=tf)
        outputs.recorder = BagRecorder(out_bag, options, encode_image=overlay_jpeg(width or None, JPEG_QUALITY))
        outputs.wants_images = images
    url = getattr(args, "rosbridge", None)
    if url:
        from panotrack.pipeline.io.rosbridge import RosbridgePublisher

        try:
            outputs.rosbridge = RosbridgePublisher(url, RosOutputOptions(time_origin_ns=origin, tf=tf))
        except BaseException:
            outputs.close(ok=False)
            raise
    return outputs


class ImageKeeper:
    """The images of frames read but not yet answered by the pipeline, by frame index: `wrap`
    the source, `pop(index)` when its result comes (a frame loop may read ahead of its results)."""

    def __init__(self, source, keep: bool):
        self._source, self._keep = source, keep
        self._images: dict[int, np.ndarray] = {}
        self._lock = threading.Lock()  # a pipelined loop reads frames on another thread

    def __iter__(self):
        for frame in self._source:
            if self._keep:
                with self._lock:
                    self._images[frame.index] = frame.image
            yield frame

    def pop(self, index: int) -> np.ndarray | None:
        if not self._keep:
            return None
        with self._lock:
            image = self._images.pop(index, None)
            for old in [i for i in self._images if i < index]:  # frames the loop passed over
                del self._images[old]
        return image
