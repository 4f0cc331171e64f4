"""Duplicate removal between crops (paper eq. 1), wrap-aware.

    S(B1, B2) = |B1 ∩ B2| / min(|B1|, |B2|)

on the torso box: the box around the seen shoulders, neck and hips. Dividing by the smaller box
makes a half-person cut by a tile border (a small box inside the whole one) score ~1. Two
skeletons from different crops with S >= threshold (paper: 0.9) are one person; the one with the
more complete skeleton (larger sum of joint scores, then higher box score) is kept.
"""
from __future__ import annotations

import numpy as np

from .types import KP, Box, Skeleton
from .wrap import box_intersection_area, circular_mean_u, du_wrap, normalize_box

TORSO_JOINTS = (KP["left_shoulder"], KP["right_shoulder"], KP["left_hip"], KP["right_hip"])


def points_box(us, vs, width: float) -> Box:
    """Smallest box around points on the cylinder: u measured from their circular mean."""
    us = np.asarray(us, dtype=float)
    vs = np.asarray(vs, dtype=float)
    c = circular_mean_u(us, width)
    d = du_wrap(us, c, width)
    return normalize_box((c + d.min(), vs.min(), c + d.max(), vs.max()), width)


def torso_box(skeleton: Skeleton, width: float, kp_threshold: float = 0.3) -> Box:
    """Box of the seen shoulders, neck (their midpoint, inside their box) and hips.

    Fewer than two torso joints seen -> the model's person box, so every skeleton has a box.
    """
    kp = skeleton.keypoints
    seen = [j for j in TORSO_JOINTS if kp[j, 2] > kp_threshold]
    if len(seen) < 2:
        return normalize_box(skeleton.box, width)
    return points_box(kp[seen, 0], kp[seen, 1], width)


def box_area(box: Box) -> float:
    return max(0.0, box[2] - box[0]) * max(0.0, box[3] - box[1])


def merge_score(b1: Box, b2: Box, width: float) -> float:
    """S = |B1 ∩ B2| / min(|B1|, |B2|) on the cylinder of circumference `width`; 0 for empty boxes."""
    smaller = min(box_area(normalize_box(b1, width)), box_area(normalize_box(b2, width)))
    if smaller <= 0.0:
        return 0.0
    return box_intersection_area(b1, b2, width) / smaller


def skeleton_quality(skeleton: Skeleton) -> tuple[float, float]:
    return (float(np.sum(skeleton.keypoints[:, 2])), float(skeleton.score))


def merge_duplicates(
    skeletons: list[Skeleton],
    width: float,
    threshold: float = 0.9,
    kp_threshold: float = 0.3,
    across_sources_only: bool = True,
) -> list[Skeleton]:
    """Keep one skeleton per person. Greedy, best first: a skeleton is dropped when its torso box
    scores S >= threshold with one already kept (from another crop, as in the paper: NMS has
    already separated people within one crop)."""
    order = sorted(skeletons, key=skeleton_quality, reverse=True)
    boxes = {id(s): torso_box(s, width, kp_threshold) for s in order}
    kept: list[Skeleton] = []
    for s in order:
        duplicate = any(
            (not across_sources_only or k.source != s.source)
            and merge_score(boxes[id(s)], boxes[id(k)], width) >= threshold
            for k in kept
        )
        if not duplicate:
            kept.append(s)
    return kept


def drop_cut_copies(
    skeletons: list[Skeleton],
    regions: dict[str, Box],
    width: float,
    strip_px: float,
    kp_threshold: float = 0.3,
) -> list[Skeleton]:
    """Remove the copy of a person that a crop's left or right border cuts, when another crop
    sees that person too.

    Why: a person in a TILES overlap sits whole in one tile and at the border of the other; the
    model still reports all torso joints of the cut copy, a few pixels off, so on a torso ~15 px
    wide S (eq. 1) drops to ~0.7 and both copies would survive. A skeleton from crop c whose torso
    centre lies within strip_px of c's left or right edge is dropped when a skeleton from another
    source, not itself in such a strip, has its torso centre within max(8 px, 0.6 * the wider torso)
    horizontally and overlaps it by half the shorter torso vertically. Alone, it is kept.
    `regions` maps a crop's source name to its box in frame pixels; sources without a region
    (the whole frame) have no border.
    """
    boxes = [torso_box(s, width, kp_threshold) for s in skeletons]
    centres = [((b[0] + b[2]) / 2.0) % width for b in boxes]

    def near_edge(i: int) -> bool:
        r = regions.get(skeletons[i].source)
        if r is None:
            return False
        left = float(du_wrap(centres[i], r[0], width))
        right = float(du_wrap(r[2], centres[i], width))
        return 0.0 <= left < strip_px or 0.0 <= right < strip_px

    edge = [near_edge(i) for i in range(len(skeletons))]
    keep = []
    for i, s in enumerate(skeletons):
        if edge[i] and any(_same_person(boxes[i], centres[i], boxes[j], centres[j], width)
                           for j in range(len(skeletons)) if not edge[j] and skeletons[j].source != s.source):
            continue
        keep.append(s)
    return keep


def _same_person(b1: Box, c1: float, b2: Box, c2: float, width: float) -> bool:
    du = abs(float(du_wrap(c1, c2, width)))
    if du > max(8.0, 0.6 * max(b1[2] - b1[0], b2[2] - b2[0])):
        return False
    overlap = min(b1[3], b2[3]) - max(b1[1], b2[1])
    return overlap >= 0.5 * min(b1[3] - b1[1], b2[3] - b2[1])
