"""A camera recording as a robot would have made it: panorama images and odometry in a ROS bag.

`CameraBagWriter(path, fmt)` writes rosbag2 with MCAP or sqlite3 storage (`path` a folder) or a
ROS 1 bag (`path` a .bag file), through rosbags (CDR for ROS 2, the ROS 1 wire format),
atomically: in a temporary name beside the target, renamed by `close()`. Topics:

- the image topic: `sensor_msgs/msg/CompressedImage` (jpeg, png) or `sensor_msgs/msg/Image`
  (bgr8, rgb8, mono8), header frame `camera`;
- `/odom`: `nav_msgs/msg/Odometry`, odom -> base_link, the planar pose (x, y, yaw) as a z
  rotation quaternion (z = sin(yaw / 2), w = cos(yaw / 2));
- optionally `/tf`: the same pose as `tf2_msgs/msg/TFMessage` (ROS 2 only: rosbags' ROS 1
  store has no tf2_msgs).

Every message's header stamp is its time; the bag's receive time is the stamp plus
`receive_delay_ns` (a recorder sees a message a little after it was stamped).
`video_to_bag` turns a video file (and its odometry CSV) into such a bag: what
`panotrack scene NAME --bag FMT` and `panotrack bench-bag` use.
"""
from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from ..errors import InputError
from .background import ClosesOrAborts

BAG_FORMATS = ("mcap", "sqlite3", "rosbag1")
IMAGE_FORMATS = ("jpeg", "png", "bgr8", "rgb8", "mono8")
IMAGE_TOPIC = "/camera/image/compressed"
RAW_IMAGE_TOPIC = "/camera/image_raw"
ODOM_TOPIC = "/odom"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
RAW = "sensor_msgs/msg/Image"
ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
RECEIVE_DELAY_NS = 2_000_000


def bag_target(folder: str | os.PathLike, name: str, fmt: str) -> Path:
    """Where a bag called `name` goes in `folder`: a rosbag2 folder NAME_FMT, or NAME.bag (ROS 1)."""
    return Path(folder) / (f"{name}.bag" if fmt == "rosbag1" else f"{name}_{fmt}")


class CameraBagWriter(ClosesOrAborts):
    def __init__(self, path: str | os.PathLike, fmt: str = "mcap", *, image_format: str = "jpeg",
                 image_topic: str | None = None, jpeg_quality: int = 90, odom_topic: str = ODOM_TOPIC,
                 tf: bool = False, receive_delay_ns: int = RECEIVE_DELAY_NS):
        if fmt not in BAG_FORMATS:
            raise InputError(f"bag format must be one of {', '.join(BAG_FORMATS)}, not {fmt!r}")
        if image_format not in IMAGE_FORMATS:
            raise InputError(f"image format must be one of {', '.join(IMAGE_FORMATS)}, not {image_format!r}")
        self.path = Path(path).expanduser()
        if self.path.exists():
            raise InputError(f"output bag {self.path} exists already; give a new name")
        self.fmt, self.image_format, self.quality = fmt, image_format, int(jpeg_quality)
        self.ros1 = fmt == "rosbag1"
        self.tf = bool(tf) and not self.ros1
        self.delay = int(receive_delay_ns)
        compressed = image_format in ("jpeg", "png")
        self.image_topic = image_topic or (IMAGE_TOPIC if compressed else RAW_IMAGE_TOPIC)
        self.image_type = COMPRESSED if compressed else RAW
        self.odom_topic = odom_topic
        self.ts = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        self.T = self.ts.types
        self.counts = {"images": 0, "odometry": 0, "tf": 0}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
        inner = self._tmp / self.path.name
        try:
            self._writer = Writer1(inner) if self.ros1 else Writer2(
                inner, version=9, storage_plugin=StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3)
            self._writer.open()
            self._conns = {self.image_topic: self._writer.add_connection(self.image_topic, self.image_type, typestore=self.ts),
                           odom_topic: self._writer.add_connection(odom_topic, ODOMETRY, typestore=self.ts)}
            if self.tf:
                self._conns["/tf"] = self._writer.add_connection("/tf", TF, typestore=self.ts)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise

    # -- message parts ------------------------------------------------------------------------
    def _header(self, stamp_ns: int, frame_id: str):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
        return self.T["std_msgs/msg/Header"](**({"seq": 0} if self.ros1 else {}), stamp=stamp, frame_id=frame_id)

    def _quaternion(self, yaw: float):
        return self.T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))

    def _write(self, topic: str, msgtype: str, msg, stamp_ns: int) -> None:
        data = self.ts.serialize_ros1(msg, msgtype) if self.ros1 else self.ts.serialize_cdr(msg, msgtype)
        self._writer.write(self._conns[topic], stamp_ns + self.delay, data)

    # -- topics -------------------------------------------------------------------------------
    def image(self, stamp_ns: int, bgr: np.ndarray) -> None:
        """One panorama (H x W x 3 BGR uint8) stamped stamp_ns."""
        head = self._header(stamp_ns, "camera")
        if self.image_type == COMPRESSED:
            params = [cv2.IMWRITE_JPEG_QUALITY, self.quality] if self.image_format == "jpeg" else []
            ok, buf = cv2.imencode(".jpg" if self.image_format == "jpeg" else ".png", bgr, params)
            if not ok:
                raise InputError("a frame could not be encoded for the bag")
            msg = self.T[COMPRESSED](header=head, format=self.image_format, data=buf.ravel())
        else:
            img = {"bgr8": bgr, "rgb8": bgr[..., ::-1], "mono8": cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)}[self.image_format]
            img = np.ascontiguousarray(img)
            h, w = img.shape[:2]
            msg = self.T[RAW](header=head, height=h, width=w, encoding=self.image_format, is_bigendian=0,
                              step=img.strides[0], data=img.ravel())
        self._write(self.image_topic, self.image_type, msg, stamp_ns)
        self.counts["images"] += 1

    def odometry(self, stamp_ns: int, x: float, y: float, yaw: float) -> None:
        """The robot's planar pose in odom at stamp_ns (on /odom, and on /tf when asked)."""
        T = self.T
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
                                           orientation=self._quaternion(float(yaw)))
        zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        cov = np.zeros(36)
        msg = T[ODOMETRY](header=self._header(stamp_ns, "odom"), child_frame_id="base_link",
                          pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                          twist=T["geometry_msgs/msg/TwistWithCovariance"](
                              twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=cov))
        self._write(self.odom_topic, ODOMETRY, msg, stamp_ns)
        self.counts["odometry"] += 1
        if self.tf:
            tr = T["geometry_msgs/msg/TransformStamped"](
                header=self._header(stamp_ns, "odom"), child_frame_id="base_link",
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
                    rotation=self._quaternion(float(yaw))))
            self._write("/tf", TF, T[TF](transforms=[tr]), stamp_ns)
            self.counts["tf"] += 1

    # -- finishing ------------------------------------------------------------------------------
    def close(self) -> Path:
        try:
            self._writer.close()
            os.replace(self._tmp / self.path.name, self.path)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        try:
            self._writer.close()
        except Exception:  # the temporary folder goes below, whatever state the writer is in
            pass
        shutil.rmtree(self._tmp, ignore_errors=True)


def video_to_bag(video: str | os.PathLike, out: str | os.PathLike, fmt: str = "mcap", *,
                 poses=None, origin_ns: int = 1_700_000_000_000_000_000, max_frames: int | None = None,
                 **writer_options) -> dict:
    """Every frame of `video` as an image message stamped origin_ns + t, and, when `poses` is
    given (t -> (x, y, yaw) or None, e.g. an odometry CSV's pose_at), the robot pose at each frame
    on /odom; at most `max_frames` frames. -> a summary (path, counts)."""
    from .sources import open_source

    with open_source(video) as src, CameraBagWriter(out, fmt, **writer_options) as bag:
        for frame in src:
            stamp = origin_ns + round(frame.t * 1e9)
            bag.image(stamp, frame.image)
            pose = poses(frame.t) if poses is not None else None
            if pose is not None:
                bag.odometry(stamp, *pose)
            if max_frames is not None and bag.counts["images"] >= max_frames:
                break
    return {"path": str(bag.path), "format": fmt, "image_topic": bag.image_topic, **bag.counts}
