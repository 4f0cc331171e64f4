"""Ground-truth positions per annotated frame, from an annotation file.

`keypoints` (default, as the paper): annotated neck and ankles through the camera model
(`ground_truth_person`). `exact`: the `position` a rendered scene stores, falling back to the
keypoints where an annotation has none. People out of view, or with no labelled ankle, have no
ground position and are left out (counted in `unusable`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InputError
from ..io.annotations import AnnotationSet, ground_truth_person

GT_SOURCES = ("keypoints", "exact")


@dataclass(frozen=True)
class GroundTruthPerson:
    track_id: int
    x: float
    y: float
    is_target: bool

    @property
    def distance(self) -> float:
        return math.hypot(self.x, self.y)


@dataclass
class GroundTruth:
    """frames: frame -> people with a ground position, for every frame with an annotation."""

    frames: dict[int, list[GroundTruthPerson]]
    target_track_id: int | None
    source: str
    unusable: int = 0  # annotations without a computable position (out of view, no ankle)
    exact_fallbacks: int = 0  # exact asked, no `position` stored: keypoints used
    track_ids: list[int] = field(default_factory=list)

    def target(self, frame: int) -> GroundTruthPerson | None:
        for p in self.frames.get(frame, ()):
            if p.is_target:
                return p
        return None

    def target_frames(self) -> list[int]:
        """The frames where the target is annotated with a position: F_i of eq. 7."""
        return [f for f in sorted(self.frames) if self.target(f) is not None]


def build_ground_truth(ann: AnnotationSet, source: str = "keypoints", where: str = "annotations") -> GroundTruth:
    if source not in GT_SOURCES:
        raise InputError(f"gt source must be one of {', '.join(GT_SOURCES)}, not {source!r}")
    target_ids = {a.track_id for a in ann.annotations if a.is_target}
    if ann.target_track_id is not None:
        target_ids.add(ann.target_track_id)
    if len(target_ids) > 1:
        raise InputError(
            f"{where}: more than one target track ({sorted(target_ids)}): fields 'is_target' and 'target_track_id' disagree"
        )
    target = next(iter(target_ids), None)
    frames: dict[int, list[GroundTruthPerson]] = {}
    unusable = fallbacks = 0
    for a in ann.annotations:
        frames.setdefault(a.image_id, [])
        pos = None
        if source == "exact" and not a.out_of_view:
            if a.position is not None:
                pos = a.position
            else:
                fallbacks += 1
        if pos is None:
            gt = ground_truth_person(a, ann.camera_model(a.image_id))
            pos = None if gt is None else (gt[0], gt[1])
        if pos is None:
            unusable += 1
            continue
        if any(p.track_id == a.track_id for p in frames[a.image_id]):
            raise InputError(f"{where}: track_id {a.track_id} is annotated twice in image {a.image_id}")
        frames[a.image_id].append(GroundTruthPerson(a.track_id, float(pos[0]), float(pos[1]), a.track_id == target))
    ids = sorted({a.track_id for a in ann.annotations})
    return GroundTruth(frames, target, source, unusable, fallbacks, ids)
