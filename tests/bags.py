"""Real bags for the tests, written with rosbags itself (ROS 2 MCAP, ROS 2 sqlite3, ROS 1).

`BagBuilder(path, fmt)` collects messages and writes them in receive-time order on close; every
message is a typestore dataclass serialised by rosbags (CDR for ROS 2, ROS 1 wire format).
"""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

FORMATS = ("mcap", "sqlite3", "rosbag1")
T0_NS = 1_700_000_000_123_456_789  # a realistic epoch stamp, with nanoseconds


def panorama(i: int, size=(256, 128)) -> np.ndarray:
    """A synthetic 2:1 frame that differs from frame to frame."""
    w, h = size
    img = np.zeros((h, w, 3), np.uint8)
    img[..., 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
    img[..., 1] = np.linspace(0, 255, h, dtype=np.uint8)[:, None]
    img[..., 2] = (i * 37) % 256
    cv2.putText(img, str(i), (8, h // 2), cv2.FONT_HERSHEY_SIMPLEX, 1.0, (255, 255, 255), 2)
    return img


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


class BagBuilder:
    """Messages for one bag; `path` is the bag folder (rosbag2) or the .bag file (ROS 1)."""

    def __init__(self, path: Path, fmt: str):
        assert fmt in FORMATS
        self.path = Path(path)
        self.fmt = fmt
        self.ts = get_typestore(Stores.ROS1_NOETIC if fmt == "rosbag1" else Stores.ROS2_HUMBLE)
        if fmt == "rosbag1":
            # rosbags' Noetic store has no tf2_msgs; its definition is one line
            self.ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
        self.T = self.ts.types
        self._topics: dict[str, str] = {}
        self._msgs: list[tuple[int, int, str, object]] = []  # (log_ns, order, topic, msg)

    # -- message parts ----------------------------------------------------------------------------
    def header(self, stamp_ns: int, frame_id: str = ""):
        stamp = self.T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
        kw = {"seq": 0} if self.fmt == "rosbag1" else {}
        return self.T["std_msgs/msg/Header"](**kw, stamp=stamp, frame_id=frame_id)

    def pose(self, x: float, y: float, yaw: float, z: float = 0.0):
        T = self.T
        qx, qy, qz, qw = quaternion_from_yaw(yaw)
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))

    def add(self, topic: str, msgtype: str, msg, log_ns: int) -> None:
        assert self._topics.setdefault(topic, msgtype) == msgtype
        self._msgs.append((log_ns, len(self._msgs), topic, msg))

    # -- topics ---------------------------------------------------------------------------------
    def compressed(self, topic: str, stamp_ns: int, data: bytes, fmt: str = "jpeg", log_ns: int | None = None) -> None:
        msg = self.T["sensor_msgs/msg/CompressedImage"](header=self.header(stamp_ns, "camera"), format=fmt,
                                                         data=np.frombuffer(data, np.uint8))
        self.add(topic, "sensor_msgs/msg/CompressedImage", msg, stamp_ns if log_ns is None else log_ns)

    def raw(self, topic: str, stamp_ns: int, img: np.ndarray, encoding: str, pad: int = 0, log_ns: int | None = None) -> None:
        """An Image message; `pad` bytes of junk at the end of every row (step > width * channels)."""
        h, w = img.shape[:2]
        rows = img.reshape(h, -1)
        if pad:
            rows = np.hstack([rows, np.full((h, pad), 77, np.uint8)])
        msg = self.T["sensor_msgs/msg/Image"](header=self.header(stamp_ns, "camera"), height=h, width=w, encoding=encoding,
                                              is_bigendian=0, step=rows.shape[1], data=rows.ravel().copy())
        self.add(topic, "sensor_msgs/msg/Image", msg, stamp_ns if log_ns is None else log_ns)

    def odometry(self, topic: str, stamp_ns: int, x: float, y: float, yaw: float, frame="odom", child="base_link") -> None:
        T = self.T
        cov = np.zeros(36)
        msg = T["nav_msgs/msg/Odometry"](
            header=self.header(stamp_ns, frame), child_frame_id=child,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(x, y, yaw), covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                covariance=cov))
        self.add(topic, "nav_msgs/msg/Odometry", msg, stamp_ns)

    def tf(self, stamp_ns: int, transforms: list[tuple[str, str, float, float, float]], topic: str = "/tf", z: float = 0.0) -> None:
        """One TFMessage: transforms as (parent, child, x, y, yaw)."""
        T = self.T
        items = []
        for parent, child, x, y, yaw in transforms:
            qx, qy, qz, qw = quaternion_from_yaw(yaw)
            items.append(T["geometry_msgs/msg/TransformStamped"](
                header=self.header(stamp_ns, parent), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                                                           rotation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))))
        self.add(topic, "tf2_msgs/msg/TFMessage", T["tf2_msgs/msg/TFMessage"](transforms=items), stamp_ns)

    def string(self, topic: str, stamp_ns: int, text: str) -> None:
        self.add(topic, "std_msgs/msg/String", self.T["std_msgs/msg/String"](data=text), stamp_ns)

    # -- writing --------------------------------------------------------------------------------
    def write(self) -> Path:
        ros1 = self.fmt == "rosbag1"
        writer = Writer1(self.path) if ros1 else Writer2(
            self.path, version=9, storage_plugin=StoragePlugin.MCAP if self.fmt == "mcap" else StoragePlugin.SQLITE3)
        with writer:
            conns = {t: writer.add_connection(t, typ, typestore=self.ts) for t, typ in self._topics.items()}
            for log_ns, _, topic, msg in sorted(self._msgs, key=lambda m: (m[0], m[1])):
                typ = self._topics[topic]
                data = self.ts.serialize_ros1(msg, typ) if ros1 else self.ts.serialize_cdr(msg, typ)
                writer.write(conns[topic], log_ns, data)
        return self.path

    def storage_file(self) -> Path:
        """The file holding the messages (the .mcap / .db3 inside a rosbag2 folder, or the .bag)."""
        if self.fmt == "rosbag1":
            return self.path
        return next(p for p in self.path.iterdir() if p.suffix in (".mcap", ".db3"))


def bag_path(tmp_path: Path, fmt: str, name: str = "run") -> Path:
    return tmp_path / (f"{name}.bag" if fmt == "rosbag1" else name)


def png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def jpeg(img: np.ndarray, quality: int = 90) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


def image_bag(tmp_path: Path, fmt: str, n: int = 12, fps: float = 10.0, topic: str = "/camera/image/compressed",
              name: str = "run") -> tuple[Path, list[int], list[np.ndarray]]:
    """A bag with n PNG panoramas stamped T0_NS + i / fps; -> (path, stamps, images)."""
    b = BagBuilder(bag_path(tmp_path, fmt, name), fmt)
    stamps = [T0_NS + round(i * 1e9 / fps) for i in range(n)]
    images = [panorama(i) for i in range(n)]
    for s, img in zip(stamps, images):
        # receive times a few ms after the stamps, as a recorder sees them
        b.compressed(topic, s, png(img), "png", log_ns=s + 3_000_000)
    return b.write(), stamps, images
