"""FrameResult -> ROS 2 messages (rosbags type-store dataclasses), shared by the bag writer and
the rosbridge publisher. docs/robot.md lists the topics and fields.

Frames: people, target and markers are in the robot frame `base_link` (x forward, y left, z up,
on the ground under the camera: the tracks JSONL frame); /tf carries `odom` -> `base_link` from
the robot pose (FrameResult.extra["robot_pose"], ground frame). Only confirmed tracks are sent.

- PoseArray: one pose per track at (x, y, 0), yaw = atan2(vy, vx) (identity below MIN_SPEED_MPS,
  where the heading of the velocity is noise).
- PointStamped: the target's ground position (x, y, 0); no message without a target.
- MarkerArray, per track (marker id = track id): a CYLINDER at the ground position, as tall as
  the person (stature = neck height / NECK_OVER_STATURE), the ID as TEXT_VIEW_FACING above it,
  the target in TARGET_RGBA; the skeleton as a LINE_LIST, each joint (u, v) lifted to 3D at the
  track's range rho with the camera model:

      (theta, phi) = bearing(u, v),   p = (rho cos theta, rho sin theta, h + rho tan phi)

  (the paper's neck-height relation, section 3.3, applied to every joint). A marker shown in the
  previous frame and not in this one (a track ended, a skeleton not seen) gets a DELETE.
- People (people_msgs): one Person per track, name = the track id, position and velocity,
  reliability = 1 / (1 + position variance in m^2), tags track_id and target.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import cv2
import numpy as np

from ..camera import EquirectCamera
from ..config import CameraConfig
from ..types import COCO_SKELETON, FrameResult, TrackOutput
from .people_msgs import PEOPLE

ROBOT_FRAME = "base_link"
GROUND_FRAME = "odom"
CAMERA_FRAME = "camera"
MIN_SPEED_MPS = 0.1
NECK_OVER_STATURE = 0.82  # shoulders' midpoint over stature (anthropometric tables 0.81-0.83), as the scene renderer
DEFAULT_STATURE_M = 1.7  # when a track's neck height is not a number
PERSON_RADIUS_M = 0.225
LINE_WIDTH_M = 0.03
TEXT_HEIGHT_M = 0.25
PERSON_RGBA = (0.2, 0.6, 1.0, 0.6)
TARGET_RGBA = (1.0, 0.45, 0.0, 0.9)
SKELETON_RGBA = (0.95, 0.95, 0.95, 1.0)
TEXT_RGBA = (1.0, 1.0, 1.0, 1.0)
JPEG_QUALITY = 80

Overlay = Callable[[np.ndarray, FrameResult], np.ndarray]


@dataclass(frozen=True)
class Topic:
    name: str
    msgtype: str


@dataclass(frozen=True)
class RosTopics:
    """Every topic panotrack publishes, in one place (names can be changed here)."""

    people: Topic = Topic("/panotrack/people", "geometry_msgs/msg/PoseArray")
    target: Topic = Topic("/panotrack/target", "geometry_msgs/msg/PointStamped")
    markers: Topic = Topic("/panotrack/markers", "visualization_msgs/msg/MarkerArray")
    image: Topic = Topic("/panotrack/image", "sensor_msgs/msg/CompressedImage")
    tf: Topic = Topic("/tf", "tf2_msgs/msg/TFMessage")
    # the topic social navigation layers subscribe to by default
    people_msgs: Topic = Topic("/people", PEOPLE)


@dataclass(frozen=True)
class RosOutputOptions:
    """What the bag writer and the rosbridge publisher send, and how.

    Stamps: time_origin_ns + round(t * 1e9) (a bag's `clock.origin_ns` gives back its stamps).
    images: also /panotrack/image, the frame through `overlay` (drawn on a copy) scaled down to
    at most `image_width`, as JPEG (a full 1920x960 frame costs ~7 ms and ~0.13 MB)."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    time_origin_ns: int = 0
    images: bool = False
    overlay: Overlay | None = None
    jpeg_quality: int = JPEG_QUALITY
    image_width: int | None = None
    topics: RosTopics = field(default_factory=RosTopics)
    tf: bool = True
    people_msgs: bool = True
    keypoint_threshold: float = 0.3

    def stamp_ns(self, result: FrameResult) -> int:
        return int(self.time_origin_ns) + round(float(result.t) * 1e9)


# -- message parts --------------------------------------------------------------------------------

def header(ts, stamp_ns: int, frame_id: str):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)


def point(ts, x: float, y: float, z: float = 0.0):
    return ts.types["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z))


def yaw_quaternion(ts, yaw: float):
    return ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def heading(track: TrackOutput) -> float:
    """Yaw of the track's velocity in the robot frame; 0 when it stands (slower than MIN_SPEED_MPS)."""
    return math.atan2(track.vy, track.vx) if math.hypot(track.vx, track.vy) >= MIN_SPEED_MPS else 0.0


def stature(track: TrackOutput) -> float:
    h = float(track.height)
    return h / NECK_OVER_STATURE if math.isfinite(h) and h > 0 else DEFAULT_STATURE_M


def confirmed(result: FrameResult) -> list[TrackOutput]:
    return [t for t in result.tracks if t.confirmed]


def _rgba(ts, rgba):
    return ts.types["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


# -- one message per topic ------------------------------------------------------------------------

def people_poses(ts, result: FrameResult, stamp_ns: int):
    T = ts.types
    poses = [T["geometry_msgs/msg/Pose"](position=point(ts, t.x, t.y), orientation=yaw_quaternion(ts, heading(t)))
             for t in confirmed(result)]
    return T["geometry_msgs/msg/PoseArray"](header=header(ts, stamp_ns, ROBOT_FRAME), poses=poses)


def target_point(ts, result: FrameResult, stamp_ns: int):
    """The target's ground position, or None when there is no target in this frame."""
    target = next((t for t in result.tracks if t.is_target), None)
    if target is None:
        return None
    return ts.types["geometry_msgs/msg/PointStamped"](header=header(ts, stamp_ns, ROBOT_FRAME), point=point(ts, target.x, target.y))


def odom_transform(ts, result: FrameResult, stamp_ns: int):
    """odom -> base_link from extra["robot_pose"] [x, y, yaw], or None without a pose."""
    pose = result.extra.get("robot_pose")
    if pose is None:
        return None
    T = ts.types
    x, y, yaw = (float(v) for v in pose)
    tr = T["geometry_msgs/msg/TransformStamped"](
        header=header(ts, stamp_ns, GROUND_FRAME), child_frame_id=ROBOT_FRAME,
        transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                                                   rotation=yaw_quaternion(ts, yaw)))
    return T["tf2_msgs/msg/TFMessage"](transforms=[tr])


def people_msg(ts, result: FrameResult, stamp_ns: int):
    """people_msgs/msg/People (the type store must have people_msgs registered)."""
    T = ts.types
    people = []
    for t in confirmed(result):
        var = float(t.extra.get("pos_var", 0.0))
        people.append(T["people_msgs/msg/Person"](
            name=str(t.id), position=point(ts, t.x, t.y), velocity=point(ts, t.vx, t.vy),
            reliability=1.0 / (1.0 + max(var, 0.0)) if math.isfinite(var) else 0.0,
            tagnames=["track_id", "target"], tags=[str(t.id), "true" if t.is_target else "false"]))
    return T[PEOPLE](header=header(ts, stamp_ns, ROBOT_FRAME), people=people)


def encode_jpeg(image: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the frame as JPEG")
    return buf.tobytes()


def frame_jpeg(image: np.ndarray, result: FrameResult, options: RosOutputOptions) -> bytes:
    """The frame with the overlay drawn (on a copy), no wider than options.image_width, as JPEG."""
    img = options.overlay(image.copy(), result) if options.overlay is not None else image
    width = options.image_width
    if width is not None and img.shape[1] > width:
        img = cv2.resize(img, (int(width), max(1, round(img.shape[0] * width / img.shape[1]))), interpolation=cv2.INTER_AREA)
    return encode_jpeg(img, options.jpeg_quality)


def compressed_image(ts, jpeg: bytes, stamp_ns: int):
    return ts.types["sensor_msgs/msg/CompressedImage"](header=header(ts, stamp_ns, CAMERA_FRAME), format="jpeg",
                                                       data=np.frombuffer(jpeg, np.uint8))


# -- markers --------------------------------------------------------------------------------------

def lift_keypoints(camera: EquirectCamera, keypoints: np.ndarray, rho: float) -> np.ndarray:
    """(17, 3) [u, v, score] -> (17, 3) points (m, robot frame) at range rho (module docstring)."""
    theta, phi = camera.pixel_to_bearing(keypoints[:, 0], keypoints[:, 1])
    t, p = np.radians(theta), np.radians(phi)
    return np.stack([rho * np.cos(t), rho * np.sin(t), camera.height_m + rho * np.tan(p)], axis=1)


def skeleton_segments(camera: EquirectCamera, track: TrackOutput, keypoint_threshold: float) -> list[tuple]:
    """The limbs whose two joints are seen, as pairs of 3D points; [] without keypoints."""
    if track.keypoints is None:
        return []
    kp = np.asarray(track.keypoints, dtype=float)
    pts = lift_keypoints(camera, kp, math.hypot(track.x, track.y))
    seen = kp[:, 2] >= keypoint_threshold
    return [(tuple(pts[a]), tuple(pts[b])) for a, b in COCO_SKELETON if seen[a] and seen[b] and np.isfinite(pts[[a, b]]).all()]


def _marker(ts, stamp_ns: int, ns: str, mid: int, mtype: int, action: int, **fields):
    T = ts.types
    M = T["visualization_msgs/msg/Marker"]
    vec = T["geometry_msgs/msg/Vector3"]
    kw = dict(
        header=header(ts, stamp_ns, ROBOT_FRAME), ns=ns, id=int(mid), type=mtype, action=action,
        pose=T["geometry_msgs/msg/Pose"](position=point(ts, 0, 0), orientation=yaw_quaternion(ts, 0.0)),
        scale=vec(x=1.0, y=1.0, z=1.0), color=_rgba(ts, (0.0, 0.0, 0.0, 0.0)),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False, points=[], colors=[],
        texture_resource="", texture=T["sensor_msgs/msg/CompressedImage"](header=header(ts, 0, ""), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="", mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )
    kw.update(fields)
    return M(**kw)


def track_markers(ts, result: FrameResult, stamp_ns: int, camera: EquirectCamera, shown_before: frozenset = frozenset(),
                  keypoint_threshold: float = 0.3):
    """-> (MarkerArray, the (namespace, id) pairs now shown); DELETE for those of `shown_before` gone."""
    T = ts.types
    M = T["visualization_msgs/msg/Marker"]
    vec = T["geometry_msgs/msg/Vector3"]
    markers, shown = [], set()
    for t in confirmed(result):
        h = stature(t)
        colour = TARGET_RGBA if t.is_target else PERSON_RGBA
        pose = T["geometry_msgs/msg/Pose"](position=point(ts, t.x, t.y, h / 2.0), orientation=yaw_quaternion(ts, 0.0))
        markers.append(_marker(ts, stamp_ns, "person", t.id, M.CYLINDER, M.ADD, pose=pose,
                               scale=vec(x=2 * PERSON_RADIUS_M, y=2 * PERSON_RADIUS_M, z=h), color=_rgba(ts, colour)))
        label = T["geometry_msgs/msg/Pose"](position=point(ts, t.x, t.y, h + TEXT_HEIGHT_M), orientation=yaw_quaternion(ts, 0.0))
        markers.append(_marker(ts, stamp_ns, "label", t.id, M.TEXT_VIEW_FACING, M.ADD, pose=label,
                               scale=vec(x=0.0, y=0.0, z=TEXT_HEIGHT_M), color=_rgba(ts, TEXT_RGBA),
                               text=f"{t.id} target" if t.is_target else str(t.id)))
        shown |= {("person", t.id), ("label", t.id)}
        segments = skeleton_segments(camera, t, keypoint_threshold)
        if segments:
            pts = [point(ts, *p) for seg in segments for p in seg]
            markers.append(_marker(ts, stamp_ns, "skeleton", t.id, M.LINE_LIST, M.ADD, points=pts,
                                   scale=vec(x=LINE_WIDTH_M, y=0.0, z=0.0),
                                   color=_rgba(ts, TARGET_RGBA if t.is_target else SKELETON_RGBA)))
            shown.add(("skeleton", t.id))
    for ns, mid in sorted(shown_before - shown):
        markers.append(_marker(ts, stamp_ns, ns, mid, M.CYLINDER, M.DELETE))
    return T["visualization_msgs/msg/MarkerArray"](markers=markers), frozenset(shown)


# -- a frame's worth ------------------------------------------------------------------------------

class FrameMessages:
    """FrameResult -> (stamp, [(Topic, message)]) for one frame, in RosTopics order. Remembers the
    markers it showed (to delete them later) and the camera for the frame size; nothing else."""

    def __init__(self, typestore, options: RosOutputOptions = RosOutputOptions()):
        self.ts = typestore
        self.options = options
        self._camera: EquirectCamera | None = None
        self._shown: frozenset = frozenset()

    def enabled(self) -> list[Topic]:
        """The topics this encoder can produce."""
        o, t = self.options, self.options.topics
        return [t.people, t.target, t.markers] + [t.image] * o.images + [t.tf] * o.tf + [t.people_msgs] * o.people_msgs

    def camera(self, size: tuple[int, int]) -> EquirectCamera:
        if self._camera is None or (self._camera.width, self._camera.height) != tuple(size):
            self._camera = EquirectCamera.for_frame(int(size[0]), int(size[1]), self.options.camera)
        return self._camera

    def frame(self, result: FrameResult, image: np.ndarray | None = None) -> tuple[int, list[tuple[Topic, object]]]:
        """The frame's stamp and messages; the image is used only with options.images."""
        o = self.options
        stamp = o.stamp_ns(result)
        jpeg = frame_jpeg(image, result, o) if o.images and image is not None else None
        return stamp, self.messages(result, stamp, jpeg)

    def messages(self, result: FrameResult, stamp_ns: int, jpeg: bytes | None = None) -> list[tuple[Topic, object]]:
        ts, o, t = self.ts, self.options, self.options.topics
        markers, self._shown = track_markers(ts, result, stamp_ns, self.camera(result.image_size), self._shown,
                                             o.keypoint_threshold)
        out = [(t.people, people_poses(ts, result, stamp_ns)), (t.target, target_point(ts, result, stamp_ns)),
               (t.markers, markers)]
        if jpeg is not None:
            out.append((t.image, compressed_image(ts, jpeg, stamp_ns)))
        if o.tf:
            out.append((t.tf, odom_transform(ts, result, stamp_ns)))
        if o.people_msgs:
            out.append((t.people_msgs, people_msg(ts, result, stamp_ns)))
        return [(topic, msg) for topic, msg in out if msg is not None]
