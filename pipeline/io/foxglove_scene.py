"""FrameResult -> Foxglove schema messages (foxglove-sdk's typed classes), for the live server.

The same scene as the ROS 2 markers (ros_messages.py), in Foxglove's own schemas:

- foxglove.SceneUpdate in `base_link` (x forward, y left, z up, on the ground under the camera):
  one entity per confirmed track, `person/ID`: a cylinder at the ground position as tall as the
  person (stature = neck height / NECK_OVER_STATURE), the target in TARGET_RGBA; the ID as a
  billboard text above it; the skeleton as a line list, each joint lifted to 3D at the track's
  range (ros_messages.skeleton_segments, the paper's neck-height relation of section 3.3 applied
  to every joint). One `robot` entity: a box with an arrow along +x (forward). Every update
  first deletes all entities, so a track that ended disappears without bookkeeping.
- foxglove.FrameTransforms: `odom` -> `base_link` from the robot pose the tracker used
  (extra["robot_pose"]; none without odometry or ego-motion) and the static `base_link` ->
  `camera` (the camera height up).
- foxglove.CompressedImage: the panorama as JPEG, scaled to `image_width`, frame `camera`.
- foxglove.ImageAnnotations on that image's pixels: per confirmed track the skeleton (line list,
  limbs across the seam left out), a circle on the neck and the ID text.
"""
from __future__ import annotations

import math

import cv2
import numpy as np
from foxglove.messages import (ArrowPrimitive, CircleAnnotation, Color, CompressedImage, CubePrimitive,
                               CylinderPrimitive, FrameTransform, FrameTransforms, ImageAnnotations, LinePrimitive,
                               LinePrimitiveLineType, Point2, Point3, PointsAnnotation, PointsAnnotationType, Pose,
                               Quaternion, SceneEntity, SceneEntityDeletion, SceneEntityDeletionType, SceneUpdate,
                               TextAnnotation, TextPrimitive, Timestamp, Vector3)

from ..camera import EquirectCamera
from ..types import COCO_SKELETON, FrameResult
from .ros_messages import (CAMERA_FRAME, GROUND_FRAME, LINE_WIDTH_M, PERSON_RADIUS_M, PERSON_RGBA, ROBOT_FRAME,
                           SKELETON_RGBA, TARGET_RGBA, TEXT_HEIGHT_M, confirmed, stature, skeleton_segments)

ROBOT_SIZE_M = (0.5, 0.4, 0.3)
ROBOT_RGBA = (0.55, 0.55, 0.6, 0.9)
KEYPOINT_THRESHOLD = 0.3


def timestamp(stamp_ns: int) -> Timestamp:
    return Timestamp(int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000))


def _color(rgba) -> Color:
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _yaw(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=float(x), y=float(y), z=float(z)), orientation=_yaw(yaw))


def robot_entity(ts: Timestamp) -> SceneEntity:
    sx, sy, sz = ROBOT_SIZE_M
    return SceneEntity(
        timestamp=ts, frame_id=ROBOT_FRAME, id="robot",
        cubes=[CubePrimitive(pose=_pose(0.0, 0.0, sz / 2), size=Vector3(x=sx, y=sy, z=sz), color=_color(ROBOT_RGBA))],
        arrows=[ArrowPrimitive(pose=_pose(0.0, 0.0, sz + 0.05), shaft_length=0.5, shaft_diameter=0.05, head_length=0.15,
                               head_diameter=0.12, color=_color(TARGET_RGBA))])


def scene_update(result: FrameResult, stamp_ns: int, camera: EquirectCamera,
                 keypoint_threshold: float = KEYPOINT_THRESHOLD) -> SceneUpdate:
    ts = timestamp(stamp_ns)
    entities = [robot_entity(ts)]
    for t in confirmed(result):
        h = stature(t)
        colour = _color(TARGET_RGBA if t.is_target else PERSON_RGBA)
        lines = []
        segments = skeleton_segments(camera, t, keypoint_threshold)
        if segments:
            pts = [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for seg in segments for p in seg]
            lines.append(LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=LINE_WIDTH_M, points=pts,
                                       color=_color(TARGET_RGBA if t.is_target else SKELETON_RGBA), pose=_pose(0, 0, 0)))
        entities.append(SceneEntity(
            timestamp=ts, frame_id=ROBOT_FRAME, id=f"person/{t.id}",
            cylinders=[CylinderPrimitive(pose=_pose(t.x, t.y, h / 2.0), size=Vector3(x=2 * PERSON_RADIUS_M, y=2 * PERSON_RADIUS_M, z=h),
                                         bottom_scale=1.0, top_scale=1.0, color=colour)],
            texts=[TextPrimitive(pose=_pose(t.x, t.y, h + TEXT_HEIGHT_M), billboard=True, font_size=TEXT_HEIGHT_M,
                                 color=_color((1.0, 1.0, 1.0, 1.0)), text=f"{t.id} target" if t.is_target else str(t.id))],
            lines=lines))
    return SceneUpdate(deletions=[SceneEntityDeletion(timestamp=ts, type=SceneEntityDeletionType.All)], entities=entities)


def frame_transforms(result: FrameResult, stamp_ns: int, camera_height_m: float) -> FrameTransforms:
    ts = timestamp(stamp_ns)
    out = [FrameTransform(timestamp=ts, parent_frame_id=ROBOT_FRAME, child_frame_id=CAMERA_FRAME,
                          translation=Vector3(x=0.0, y=0.0, z=float(camera_height_m)), rotation=_yaw(0.0))]
    pose = result.extra.get("robot_pose")
    if pose is not None:
        x, y, yaw = (float(v) for v in pose)
        out.append(FrameTransform(timestamp=ts, parent_frame_id=GROUND_FRAME, child_frame_id=ROBOT_FRAME,
                                  translation=Vector3(x=x, y=y, z=0.0), rotation=_yaw(yaw)))
    return FrameTransforms(transforms=out)


def scaled(image: np.ndarray, width: int | None) -> np.ndarray:
    """The frame no wider than `width` (halving with a box filter first: fast and clean)."""
    if width is None or image.shape[1] <= width:
        return image
    while image.shape[1] >= 2 * width:
        image = cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2), interpolation=cv2.INTER_AREA)
    if image.shape[1] != width:
        image = cv2.resize(image, (int(width), max(1, round(image.shape[0] * width / image.shape[1]))), interpolation=cv2.INTER_LINEAR)
    return image


def compressed_image(image: np.ndarray, stamp_ns: int, quality: int = 75) -> CompressedImage:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the frame as JPEG")
    return CompressedImage(timestamp=timestamp(stamp_ns), frame_id=CAMERA_FRAME, data=buf.tobytes(), format="jpeg")


def image_annotations(result: FrameResult, stamp_ns: int, shown_width: int,
                      keypoint_threshold: float = KEYPOINT_THRESHOLD) -> ImageAnnotations:
    """2D overlays for the image as shown (`shown_width` px wide; the result's pixels are scaled)."""
    ts = timestamp(stamp_ns)
    W = float(result.image_size[0])
    s = shown_width / W if W > 0 else 1.0
    points, circles, texts = [], [], []
    for t in confirmed(result):
        colour = _color(TARGET_RGBA if t.is_target else PERSON_RGBA)
        if t.keypoints is not None:
            kp = np.asarray(t.keypoints, float)
            limbs = [(a, b) for a, b in COCO_SKELETON if kp[a, 2] >= keypoint_threshold and kp[b, 2] >= keypoint_threshold
                     and abs(kp[a, 0] - kp[b, 0]) < W / 2]
            if limbs:
                pts = [Point2(x=float(kp[i, 0] * s), y=float(kp[i, 1] * s)) for a, b in limbs for i in (a, b)]
                points.append(PointsAnnotation(timestamp=ts, type=PointsAnnotationType.LineList, points=pts,
                                               outline_color=colour, thickness=2.0))
        if t.neck is not None:
            u, v = float(t.neck[0] * s), float(t.neck[1] * s)
            circles.append(CircleAnnotation(timestamp=ts, position=Point2(x=u, y=v), diameter=8.0, thickness=2.0,
                                            outline_color=colour, fill_color=colour))
            texts.append(TextAnnotation(timestamp=ts, position=Point2(x=u + 6.0, y=max(12.0, v - 8.0)),
                                        text=f"#{t.id}" + (" target" if t.is_target else ""), font_size=14.0,
                                        text_color=_color((1.0, 1.0, 1.0, 1.0)), background_color=_color((0.0, 0.0, 0.0, 0.6))))
    return ImageAnnotations(circles=circles, points=points, texts=texts)
