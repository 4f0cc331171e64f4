"""Recall of a strategy on panoramas built from photos (panorama_sample), for choosing sizes.

Reference people: what the pose model finds in each source photo at full size (score >= 0.8,
both shoulders and an ankle seen), carried into the panorama by the photo's placement. A reference
is recalled when a detection's neck lies within max(6 px, 0.25 * |neck - ankle|) of its neck
(wrapped pixel distance, eq. 6), one detection per reference (greedy, nearest pairs first; the
two people standing side by side in bus.jpg are ~0.45 neck-ankle lengths apart). This measures what a strategy loses by shrinking, cutting and
wrapping the frame, relative to the same model on the undistorted photo; it is not a ground truth
of who is in the photo.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panotrack.pipeline.detection.pose import PoseEstimator
from panotrack.pipeline.scenes.photo_panoramas import Panorama, PhotoPlacement, load_asset, place_photos
from panotrack.pipeline.types import DetectionResult
from panotrack.pipeline.wrap import pixel_distance

REFERENCE_MIN_SCORE = 0.8
REFERENCE_INPUT = (640, 640)


@dataclass(frozen=True)
class ReferencePerson:
    neck: tuple[float, float]
    ankle: tuple[float, float]
    photo: str
    hfov_deg: float
    tolerance_px: float  # max(6, 0.25 * wrapped |neck - ankle|)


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
            length = float(pixel_distance((nu, nv), (au, av), pano.camera.width))
            out.append(ReferencePerson((float(nu), float(nv)), (float(au), float(av)), placed.name,
                                       placed.placement.hfov_deg, max(6.0, 0.25 * length)))
    return out


def recalled(result: DetectionResult, refs: list[ReferencePerson]) -> list[bool]:
    """Per reference: matched one-to-one to a detection's neck within its tolerance."""
    W = result.image_size[0]
    necks = np.array([d.neck for d in result.detections if d.neck is not None], dtype=float).reshape(-1, 2)
    hits = [False] * len(refs)
    if necks.size == 0 or not refs:
        return hits
    dist = np.stack([pixel_distance(necks, np.asarray(r.neck), W) for r in refs])  # [refs, detections]
    used: set[int] = set()
    for flat in np.argsort(dist, axis=None):
        i, j = np.unravel_index(flat, dist.shape)
        if hits[i] or j in used or dist[i, j] > refs[i].tolerance_px:
            continue
        hits[i] = True
        used.add(int(j))
    return hits


def recall_panoramas(
    width: int = 1920, height: int = 960, hfovs=(14.0, 17.0, 20.0, 24.0, 28.0, 40.0, 55.0), offsets=(0.0, 30.0), copies: int = 6
) -> list[Panorama]:
    """bus.jpg `copies` times per panorama, evenly spaced in bearing, at one size each (hfov 14 deg:
    people about 45 px tall; 55 deg: about 180 px). With 6 copies, offset 0 centres copies on the
    three TILES overlaps (60, -60 deg) and on the seam (180 deg); offset 30 puts them mid-tile."""
    bus = load_asset("bus.jpg")
    panos = []
    for hfov in hfovs:
        for off in offsets:
            items = [("bus.jpg", bus, PhotoPlacement(bearing_deg=off + k * 360.0 / copies, hfov_deg=hfov)) for k in range(copies)]
            panos.append(place_photos(items, width, height, seed=int(hfov * 10 + off)))
    return panos
