"""Duplicate removal between crops (paper eq. 1), wrap-aware.

    S(B1, B2) = |B1 ∩ B2| / min(|B1|, |B2|)

on the torso box: the box around the seen shoulders, neck and hips. Dividing by the smaller box
makes a half-person cut by a tile border (a small box inside the whole one) score ~1. Two
skeletons from different crops with S >= threshold (paper: 0.9) are one person; the one with the
more complete skeleton (larger sum of joint scores, then higher box score) is kept.
"""
from __future__ import annotations

import numpy as np

from ..types import KP, Box, Skeleton
from ..wrap import box_intersection_area, circular_mean_u, du_wrap, du_wrap_scalar, normalize_box

CUT_INSIDE = 0.7  # a copy cut above or below is part of a person whose box holds 70 % of its box
TORSO_JOINTS = (KP["left_shoulder"], KP["right_shoulder"], KP["left_hip"], KP["right_hip"])


def points_box(us, vs, width: float) -> Box:
    """Smallest box around points on the cylinder: u measured from their circular mean."""
    us = np.asarray(us, dtype=float)
    vs = np.asarray(vs, dtype=float)
    c = circular_mean_u(us, width)
    d = du_wrap(us, c, width).tolist()
    return normalize_box((c + min(d), float(vs.min()), c + max(d), float(vs.max())), width)


def torso_box(skeleton: Skeleton, width: float, kp_threshold: float = 0.3) -> Box:
    """Box of the seen shoulders, neck (their midpoint, inside their box) and hips.

    Fewer than two torso joints seen -> the model's person box, so every skeleton has a box.
    """
    kp = skeleton.keypoints
    seen = [j for j in TORSO_JOINTS if kp[j, 2] > kp_threshold]
    if len(seen) < 2:
        return normalize_box(skeleton.box, width)
    return points_box(kp[seen, 0], kp[seen, 1], width)


def torso_boxes(skeletons: list[Skeleton], width: float, kp_threshold: float = 0.3,
                cache: dict[int, Box] | None = None) -> list[Box]:
    """`torso_box` of each skeleton; `cache` (id(skeleton) -> box, filled here) lets the two
    merge steps of one frame share them (a frame's skeletons are not changed in between)."""
    if cache is None:
        return [torso_box(s, width, kp_threshold) for s in skeletons]
    out = []
    for s in skeletons:
        box = cache.get(id(s))
        if box is None:
            box = cache[id(s)] = torso_box(s, width, kp_threshold)
        out.append(box)
    return out


def box_area(box: Box) -> float:
    return max(0.0, box[2] - box[0]) * max(0.0, box[3] - box[1])


def merge_score(b1: Box, b2: Box, width: float) -> float:
    """S = |B1 ∩ B2| / min(|B1|, |B2|) on the cylinder of circumference `width`; 0 for empty boxes."""
    smaller = min(box_area(normalize_box(b1, width)), box_area(normalize_box(b2, width)))
    if smaller <= 0.0:
        return 0.0
    return box_intersection_area(b1, b2, width) / smaller


def skeleton_quality(skeleton: Skeleton) -> tuple[float, float]:
    return (float(skeleton.keypoints[:, 2].sum()), float(skeleton.score))


def merge_duplicates(
    skeletons: list[Skeleton],
    width: float,
    threshold: float = 0.9,
    kp_threshold: float = 0.3,
    across_sources_only: bool = True,
    torso: dict[int, Box] | None = None,
) -> list[Skeleton]:
    """Keep one skeleton per person. Greedy, best first: a skeleton is dropped when its torso box
    scores S >= threshold with one already kept (from another crop, as in the paper: NMS has
    already separated people within one crop). `torso`: torso_boxes' cache."""
    order = sorted(skeletons, key=skeleton_quality, reverse=True)
    boxes = dict(zip(map(id, order), torso_boxes(order, width, kp_threshold, torso)))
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
    height: float | None = None,
    touch_px: float = 0.0,
    torso: dict[int, Box] | None = None,
) -> list[Skeleton]:
    """Remove the copy of a person that a crop's border cuts, when another crop sees that person too.

    Why: a person in a TILES overlap sits whole in one tile and at the border of the other; the
    model still reports all torso joints of the cut copy, a few pixels off, so on a torso ~15 px
    wide S (eq. 1) drops to ~0.7 and both copies would survive. A skeleton from crop c whose torso
    centre lies within strip_px of c's left or right edge is dropped when a skeleton from another
    source, not itself in such a strip, has its torso centre within max(8 px, 0.6 * the wider torso)
    horizontally and overlaps it by half the shorter torso vertically. Alone, it is kept.
    `regions` maps a crop's source name to its box in frame pixels; sources without a region
    (the whole frame) have no border.

    Top and bottom (with `height` and touch_px > 0): a copy whose person box reaches within
    touch_px of a crop's top or bottom edge, where that edge lies inside the frame, is cut there
    too. Why: the 192-px ROI crop cannot hold a person closer than ~2 m; the model then reports
    the part inside the crop with ankles on its bottom edge, a copy that eq. 1 keeps (its torso
    box is a sliver: only the hips are inside the crop) and that the tracker took for a second
    person 0.2 m farther.
    It yields when CUT_INSIDE of its person box lies within an uncut copy's person box.
    `torso`: torso_boxes' cache.
    """
    boxes = torso_boxes(skeletons, width, kp_threshold, torso)
    centres = [((b[0] + b[2]) / 2.0) % width for b in boxes]

    def near_edge(i: int) -> bool:
        r = regions.get(skeletons[i].source)
        if r is None:
            return False
        left = du_wrap_scalar(centres[i], r[0], width)
        right = du_wrap_scalar(r[2], centres[i], width)
        return 0.0 <= left < strip_px or 0.0 <= right < strip_px

    def cut_above_or_below(i: int) -> bool:
        r = regions.get(skeletons[i].source)
        if r is None or height is None or touch_px <= 0:
            return False
        b = skeletons[i].box
        return (r[1] > 0 and b[1] <= r[1] + touch_px) or (r[3] < height and b[3] >= r[3] - touch_px)

    side = [near_edge(i) for i in range(len(skeletons))]
    end = [cut_above_or_below(i) for i in range(len(skeletons))]

    def yields_to(i: int, j: int) -> bool:
        # Side cuts: the torso test, and the side rule alone decides between two side cuts (TILES:
        # a close person is cut below in both tiles of an overlap). A copy cut above or below
        # yields only to an uncut one, when its person box lies within that one's: its torso may
        # be a sliver (only the hips inside the crop, placed lower than the whole copy's hips).
        if side[i] and not side[j] and _same_person(boxes[i], centres[i], boxes[j], centres[j], width):
            return True
        if end[i] and not end[j] and not side[j]:
            b = normalize_box(skeletons[i].box, width)
            area = box_area(b)
            return area > 0 and box_intersection_area(b, skeletons[j].box, width) >= CUT_INSIDE * area
        return False

    keep = []
    for i, s in enumerate(skeletons):
        if (side[i] or end[i]) and any(yields_to(i, j) for j in range(len(skeletons)) if skeletons[j].source != s.source):
            continue
        keep.append(s)
    return keep


def _same_person(b1: Box, c1: float, b2: Box, c2: float, width: float) -> bool:
    du = abs(du_wrap_scalar(c1, c2, width))
    if du > max(8.0, 0.6 * max(b1[2] - b1[0], b2[2] - b2[0])):
        return False
    overlap = min(b1[3], b2[3]) - max(b1[1], b2[1])
    return overlap >= 0.5 * min(b1[3] - b1[1], b2[3] - b2[1])
