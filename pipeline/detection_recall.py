"""Recall of a strategy on panoramas built from photos (panorama_sample), for choosing sizes.

Reference people: what the pose model finds in each source photo at full size (score >= 0.8,
both shoulders and an ankle seen), carried into the panorama by the photo's placement. A reference
is recalled when a detection's neck lies within max(8 px, 0.5 * |neck - ankle|) of its neck
(wrapped pixel distance, eq. 6). This measures what a strategy loses by shrinking, cutting and
wrapping the frame, relative to the same model on the undistorted photo; it is not a ground truth
of who is in the photo.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .panorama_sample import Panorama, PhotoPlacement, load_asset, place_photos
from .pose import PoseEstimator
from .types import DetectionResult
from .wrap import pixel_distance

REFERENCE_MIN_SCORE = 0.8
REFERENCE_INPUT = (640, 640)


@dataclass(frozen=True)
class ReferencePerson:
    neck: tuple[float, float]
    ankle: tuple[float, float]
    photo: str
    hfov_deg: float

    @property
    def tolerance_px(self) -> float:
        return max(8.0, 0.5 * float(np.hypot(self.neck[0] - self.ankle[0], self.neck[1] - self.ankle[1])))


def reference_people(estimator: PoseEstimator, pano: Panorama) -> list[ReferencePerson]:
    seen: dict[str, list] = {}
    out: list[ReferencePerson] = []
    for placed in pano.photos:
        if placed.name not in seen:
            seen[placed.name] = estimator.infer([load_asset(placed.name)], REFERENCE_INPUT)[0]
        for s in seen[placed.name]:
            kp = s.keypoints
            if s.score < REFERENCE_MIN_SCORE or not np.all(kp[5:7, 2] > 0.5) or not np.any(kp[15:17, 2] > 0.5):
                continue
            ankles = kp[15:17][kp[15:17, 2] > 0.5, :2].mean(axis=0)
            nu, nv = placed.to_panorama(*kp[5:7, :2].mean(axis=0))
            au, av = placed.to_panorama(*ankles)
            out.append(ReferencePerson((float(nu), float(nv)), (float(au), float(av)), placed.name, placed.placement.hfov_deg))
    return out


def recalled(result: DetectionResult, refs: list[ReferencePerson]) -> list[bool]:
    W = result.image_size[0]
    necks = np.array([d.neck for d in result.detections if d.neck is not None], dtype=float).reshape(-1, 2)
    hits = []
    for r in refs:
        if necks.size == 0:
            hits.append(False)
            continue
        hits.append(bool(np.min(pixel_distance(necks, np.asarray(r.neck), W)) <= r.tolerance_px))
    return hits


def recall_panoramas(width: int = 1920, height: int = 960, hfovs=(14.0, 17.0, 20.0, 24.0, 28.0, 40.0, 55.0), offsets=(0.0, 60.0)) -> list[Panorama]:
    """bus.jpg three times per panorama, 120 deg apart, at one size each (hfov 14 deg: people
    about 45 px tall; 55 deg: about 180 px). Offset 60 deg centres the copies on the three tile overlaps and the seam."""
    bus = load_asset("bus.jpg")
    panos = []
    for hfov in hfovs:
        for off in offsets:
            items = [("bus.jpg", bus, PhotoPlacement(bearing_deg=off + k * 120.0, hfov_deg=hfov)) for k in range(3)]
            panos.append(place_photos(items, width, height, seed=int(hfov * 10 + off)))
    return panos
