"""Ground-truth annotation files (DESIGN.md contract): one JSON per video, COCO-keypoints style.

    {
      "format": "panotrack-annotations",
      "version": 3,                      # revision, bumped on every save (409 on a stale save)
      "video": "indoor_target.mp4",
      "camera": {"fov_h_deg": 360, "fov_v_deg": 180, "height_m": 1.2, "ankle_height_m": 0.1},
      "target_track_id": 1,
      "images": [{"id": 0, "frame": 0, "width": 1920, "height": 960, "t": 0.0}],
      "annotations": [{
          "id": 1, "image_id": 0, "track_id": 1, "is_target": true, "keyframe": true,
          "keypoints": [nu, nv, vis,  lau, lav, vis,  rau, rav, vis],   # neck, left/right ankle
          "num_keypoints": 3, "out_of_view": false,
          "position": [x, y], "neck_height": 1.45        # optional: exact 3D (rendered scenes)
      }],
      "categories": [{"id": 1, "name": "person", "keypoints": ["neck", "left_ankle", "right_ankle"],
                      "skeleton": [[1, 2], [1, 3]]}]
    }

Visibility follows COCO: 0 not labelled, 1 labelled but occluded, 2 visible. `image_id` equals
the 0-based frame index in the video. The 3D ground truth of the paper comes from the annotated
neck and ankles through the camera model (`ground_truth_person`).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..camera import EquirectCamera
from ..config import CameraConfig, check_section
from ..errors import InputError, read_user_text
from .atomic import atomic_write_json

FORMAT = "panotrack-annotations"
JOINTS = ("neck", "left_ankle", "right_ankle")
CATEGORIES = [{"id": 1, "name": "person", "keypoints": list(JOINTS), "skeleton": [[1, 2], [1, 3]]}]
NOT_LABELLED, OCCLUDED, VISIBLE = 0, 1, 2
# physical and practical bounds of a document's values (a value outside is a typo, never data)
MAX_ID = 2**53  # ids, versions: exact in every JSON reader (JavaScript's numbers included)
MAX_IMAGE_SIDE = 65536
MAX_POSITION_M = 1000.0
MAX_NECK_HEIGHT_M = 3.0


@dataclass
class PersonAnnotation:
    """One person in one frame. keypoints: (3, 3) [u, v, visibility] for neck, left, right ankle."""

    image_id: int
    track_id: int
    keypoints: np.ndarray
    is_target: bool = False
    keyframe: bool = True
    out_of_view: bool = False
    id: int = 0
    position: tuple[float, float] | None = None  # exact ground truth when known (rendered scenes)
    neck_height: float | None = None
    extra: dict = field(default_factory=dict)

    def joint(self, name: str) -> tuple[float, float] | None:
        """A labelled joint's pixel (visible or occluded), None if not labelled."""
        u, v, vis = self.keypoints[JOINTS.index(name)]
        return None if vis == NOT_LABELLED else (float(u), float(v))

    def to_json(self) -> dict:
        kp: list = []
        for u, v, vis in self.keypoints:
            kp += [round(float(u), 2), round(float(v), 2), int(vis)]
        d = {
            "id": int(self.id),
            "image_id": int(self.image_id),
            "track_id": int(self.track_id),
            "is_target": bool(self.is_target),
            "keyframe": bool(self.keyframe),
            "keypoints": kp,
            "num_keypoints": int(np.sum(self.keypoints[:, 2] > 0)),
            "out_of_view": bool(self.out_of_view),
        }
        if self.position is not None:
            d["position"] = [round(float(self.position[0]), 4), round(float(self.position[1]), 4)]
        if self.neck_height is not None:
            d["neck_height"] = round(float(self.neck_height), 4)
        d.update(self.extra)
        return d


@dataclass
class ImageInfo:
    id: int
    width: int
    height: int
    t: float | None = None
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = {"id": self.id, "frame": self.id, "width": self.width, "height": self.height}
        if self.t is not None:
            d["t"] = round(float(self.t), 4)
        d.update(self.extra)
        return d


@dataclass
class AnnotationSet:
    """All ground truth of one video."""

    video: str
    camera: CameraConfig = field(default_factory=CameraConfig)
    images: dict[int, ImageInfo] = field(default_factory=dict)
    annotations: list[PersonAnnotation] = field(default_factory=list)
    target_track_id: int | None = None
    version: int = 0
    extra: dict = field(default_factory=dict)

    def for_frame(self, frame: int) -> list[PersonAnnotation]:
        return [a for a in self.annotations if a.image_id == frame]

    def target_annotations(self) -> list[PersonAnnotation]:
        """The target's annotations, in frame order."""
        tid = self.target_track_id
        out = [a for a in self.annotations if a.is_target or (tid is not None and a.track_id == tid)]
        return sorted(out, key=lambda a: a.image_id)

    def camera_model(self, frame: int | None = None) -> EquirectCamera:
        if not self.images:
            raise InputError(f"annotations for {self.video!r} have no images")
        info = self.images[frame] if frame is not None and frame in self.images else next(iter(self.images.values()))
        c = self.camera
        return EquirectCamera(info.width, info.height, c.fov_h_deg, c.fov_v_deg, c.height_m, c.ankle_height_m)

    def to_json(self) -> dict:
        d = {
            "format": FORMAT,
            "version": int(self.version),
            "video": self.video,
            "camera": {
                "fov_h_deg": self.camera.fov_h_deg,
                "fov_v_deg": self.camera.fov_v_deg,
                "height_m": self.camera.height_m,
                "ankle_height_m": self.camera.ankle_height_m,
            },
            "target_track_id": self.target_track_id,
            "images": [self.images[k].to_json() for k in sorted(self.images)],
            "annotations": [a.to_json() for a in self.annotations],
            "categories": CATEGORIES,
        }
        d.update(self.extra)
        return d


def ground_truth_person(ann: PersonAnnotation, camera: EquirectCamera) -> tuple[float, float, float | None] | None:
    """(x, y, neck height) from the annotated neck and ankles through the camera model (paper).

    Ankle midpoint of both labelled ankles, or the one labelled ankle. None when no ankle is
    labelled or the person is out of view (no ground position can be computed).
    """
    if ann.out_of_view:
        return None
    ankles = [p for p in (ann.joint("left_ankle"), ann.joint("right_ankle")) if p is not None]
    if not ankles:
        return None
    if len(ankles) == 2:
        from ..wrap import circular_mean_u

        u = circular_mean_u([ankles[0][0], ankles[1][0]], camera.width) if camera.wraps else (ankles[0][0] + ankles[1][0]) / 2
        v = (ankles[0][1] + ankles[1][1]) / 2
    else:
        u, v = ankles[0]
    x, y = camera.ground_position(u, v)
    if not (np.isfinite(x) and np.isfinite(y)):
        return None
    neck = ann.joint("neck")
    h = float(camera.neck_height(math.hypot(float(x), float(y)), neck[1])) if neck is not None else None
    return float(x), float(y), h


# -- reading and writing ---------------------------------------------------------------------


def load_annotations(path: str | Path) -> AnnotationSet:
    """Read and validate an annotation file; InputError names the file and the field."""
    path = Path(path)
    text = read_user_text(path, "annotation file")
    if not text.strip():
        raise InputError(f"{path}: annotation file is empty")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    return parse_annotations(data, str(path))


def parse_annotations(data, where: str = "annotations") -> AnnotationSet:
    """Validate a decoded annotation document (also used for API bodies)."""
    if not isinstance(data, dict):
        raise InputError(f"{where}: top level must be a JSON object")
    for key in ("images", "annotations"):
        if key not in data:
            raise InputError(f"{where}: missing field '{key}'")
        if not isinstance(data[key], list):
            raise InputError(f"{where}: field '{key}' must be a list")
    cam = data.get("camera") or {}
    if not isinstance(cam, dict):
        raise InputError(f"{where}: field 'camera' must be an object")
    defaults = CameraConfig()
    camera = check_section(CameraConfig(**{k: _number(cam, k, f"{where}: camera", getattr(defaults, k))
                                           for k in ("fov_h_deg", "fov_v_deg", "height_m", "ankle_height_m")}),
                           f"{where}: camera: ")

    images: dict[int, ImageInfo] = {}
    for i, im in enumerate(data["images"]):
        f = f"{where}: images[{i}]"
        if not isinstance(im, dict):
            raise InputError(f"{f} must be an object")
        iid = _int(im, "id", f)
        w, h = _int(im, "width", f), _int(im, "height", f)
        if iid < 0 or w <= 0 or h <= 0:
            raise InputError(f"{f}: id must be >= 0 and width/height > 0")
        if w > MAX_IMAGE_SIDE or h > MAX_IMAGE_SIDE:
            raise InputError(f"{f}: width/height must be at most {MAX_IMAGE_SIDE}")
        t = _number(im, "t", f, None)
        extra = {k: v for k, v in im.items() if k not in ("id", "frame", "width", "height", "t")}
        images[iid] = ImageInfo(iid, w, h, t, extra)

    anns: list[PersonAnnotation] = []
    known = {"id", "image_id", "track_id", "is_target", "keyframe", "keypoints", "num_keypoints", "out_of_view", "position", "neck_height"}
    for i, a in enumerate(data["annotations"]):
        f = f"{where}: annotations[{i}]"
        if not isinstance(a, dict):
            raise InputError(f"{f} must be an object")
        image_id = _int(a, "image_id", f)
        if image_id not in images:
            raise InputError(f"{f}: image_id {image_id} is not in 'images'")
        info = images[image_id]
        kp = a.get("keypoints")
        if not isinstance(kp, list) or len(kp) != 9 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in kp):
            raise InputError(f"{f}: 'keypoints' must be 9 numbers (neck, left ankle, right ankle as u, v, visibility)")
        arr = np.array(kp, dtype=float).reshape(3, 3)
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{f}: 'keypoints' must be finite numbers")
        for j, (u, v, vis) in enumerate(arr):
            if vis not in (0, 1, 2):
                raise InputError(f"{f}: visibility of {JOINTS[j]} must be 0, 1 or 2")
            if vis > 0 and not (0 <= u < info.width * 2 and 0 <= v <= info.height):
                raise InputError(f"{f}: {JOINTS[j]} ({u}, {v}) is outside the {info.width}x{info.height} image")
        if arr[0, 0] >= info.width or arr[1, 0] >= info.width or arr[2, 0] >= info.width:
            arr[:, 0] = np.mod(arr[:, 0], info.width)
        pos = a.get("position")
        if pos is not None and (not isinstance(pos, list) or len(pos) != 2 or not all(_finite(x) for x in pos)
                                or not all(abs(x) <= MAX_POSITION_M for x in pos)):
            raise InputError(f"{f}: 'position' must be [x, y], finite numbers of metres within ±{MAX_POSITION_M:g}")
        neck = _number(a, "neck_height", f, None)
        if neck is not None and not 0 <= neck <= MAX_NECK_HEIGHT_M:
            raise InputError(f"{f}: 'neck_height' must be in [0, {MAX_NECK_HEIGHT_M:g}] m, not {neck!r}")
        track_id = _int(a, "track_id", f)
        if not 0 <= track_id <= MAX_ID:
            raise InputError(f"{f}: 'track_id' must be an integer in [0, {MAX_ID}], not {track_id}")
        anns.append(
            PersonAnnotation(
                image_id=image_id,
                track_id=track_id,
                keypoints=arr,
                is_target=bool(a.get("is_target", False)),
                keyframe=bool(a.get("keyframe", True)),
                out_of_view=bool(a.get("out_of_view", False)),
                id=_int(a, "id", f) if "id" in a else i + 1,
                position=None if pos is None else (float(pos[0]), float(pos[1])),
                neck_height=neck,
                extra={k: v for k, v in a.items() if k not in known},
            )
        )
    tid = data.get("target_track_id")
    if tid is not None and (not isinstance(tid, int) or isinstance(tid, bool) or not 0 <= tid <= MAX_ID):
        raise InputError(f"{where}: 'target_track_id' must be an integer in [0, {MAX_ID}] or null")
    version = data.get("version", 0)
    if not isinstance(version, int) or isinstance(version, bool) or not 0 <= version <= MAX_ID:
        raise InputError(f"{where}: 'version' must be a non-negative integer")
    extra = {k: v for k, v in data.items() if k not in ("format", "version", "video", "camera", "target_track_id", "images", "annotations", "categories")}
    return AnnotationSet(
        video=str(data.get("video", "")),
        camera=camera,
        images=images,
        annotations=anns,
        target_track_id=tid,
        version=version,
        extra=extra,
    )


def save_annotations(path: str | Path, annotations: AnnotationSet) -> Path:
    """Write atomically (temp file + rename): readers see the old file or the new one."""
    return atomic_write_json(path, annotations.to_json())


def _int(obj: dict, key: str, where: str) -> int:
    if key not in obj:
        raise InputError(f"{where}: missing field '{key}'")
    v = obj[key]
    if not _finite(v) or (isinstance(v, float) and not v.is_integer()) or abs(v) > MAX_ID:
        raise InputError(f"{where}: field '{key}' must be an integer (at most {MAX_ID})")
    return int(v)


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _number(obj: dict, key: str, where: str, default):
    """obj[key] as a finite float (default when absent or null); InputError naming the field."""
    v = obj.get(key)
    if v is None:
        return default
    if not _finite(v):
        raise InputError(f"{where}: field '{key}' must be a finite number, not {v!r}")
    return float(v)


def dumps_strict(obj, **kw) -> str:
    """json.dumps that refuses NaN and Infinity (never written: no JSON reader but Python's takes them)."""
    return json.dumps(obj, allow_nan=False, **kw)
