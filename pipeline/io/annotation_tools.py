"""Pure helpers for the annotation panel: interpolation between keyframes, prefill from tracker
output, and exports (COCO keypoints JSON, the paper-style CSV).

Interpolation (per track, between two consecutive keyframes a at frame f_a and b at f_b, for
every frame f_a < f < f_b, with s = (f - f_a) / (f_b - f_a)):

    u = (u_a + s * du_wrap(u_b, u_a)) mod W     (the short way round the cylinder)
    v = v_a + s * (v_b - v_a)
    visibility = min(vis_a, vis_b)              (occluded if either is; 0 if either is unlabelled)

A gap where either keyframe is out of view is not filled: the person left the image. Results
are marked keyframe=False; editing one in the panel makes it a keyframe.
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..types import KP
from ..wrap import du_wrap
from .annotations import (
    JOINTS,
    NOT_LABELLED,
    AnnotationSet,
    ImageInfo,
    PersonAnnotation,
    ground_truth_person,
)


def interpolate_pair(a: PersonAnnotation, b: PersonAnnotation, frame: int, width: float, wraps: bool = True) -> PersonAnnotation:
    """The annotation at `frame` strictly between keyframes a and b of the same track."""
    if not (a.image_id < frame < b.image_id):
        raise ValueError(f"frame {frame} is not between {a.image_id} and {b.image_id}")
    s = (frame - a.image_id) / (b.image_id - a.image_id)
    kp = np.zeros((3, 3), dtype=float)
    for j in range(len(JOINTS)):
        ua, va, visa = a.keypoints[j]
        ub, vb, visb = b.keypoints[j]
        if visa == NOT_LABELLED or visb == NOT_LABELLED:
            continue
        du = float(du_wrap(ub, ua, width)) if wraps else float(ub - ua)
        u = ua + s * du
        kp[j] = (float(np.mod(u, width)) if wraps else u, va + s * (vb - va), min(visa, visb))
    return PersonAnnotation(
        image_id=frame,
        track_id=a.track_id,
        keypoints=kp,
        is_target=a.is_target and b.is_target,
        keyframe=False,
        out_of_view=False,
    )


def interpolate_annotations(aset: AnnotationSet, track_ids: list[int] | None = None, max_gap: int | None = None) -> AnnotationSet:
    """A copy of `aset` with every gap between consecutive keyframes of each track filled.

    Earlier interpolated (keyframe=False) annotations of the selected tracks are dropped first,
    so running it again after a keyframe moved gives the new straight line, never a stale one.
    Gaps longer than `max_gap` frames (if given) and gaps next to an out-of-view keyframe stay
    empty. Image entries for new frames copy the size of the keyframe before them.
    """
    # new containers, shared entries: existing annotations are filtered or kept, never mutated
    out = replace(aset, images=dict(aset.images), annotations=list(aset.annotations), extra=dict(aset.extra))
    tracks = sorted({a.track_id for a in out.annotations}) if track_ids is None else list(track_ids)
    cam = out.camera
    wraps = cam.fov_h_deg >= 360.0
    next_id = max([a.id for a in out.annotations] + [0]) + 1
    for tid in tracks:
        out.annotations = [a for a in out.annotations if not (a.track_id == tid and not a.keyframe)]
        keys = sorted((a for a in out.annotations if a.track_id == tid), key=lambda a: a.image_id)
        for a, b in zip(keys, keys[1:]):
            gap = b.image_id - a.image_id
            if gap < 2 or a.out_of_view or b.out_of_view or (max_gap is not None and gap > max_gap):
                continue
            info = out.images[a.image_id]
            for f in range(a.image_id + 1, b.image_id):
                ann = interpolate_pair(a, b, f, info.width, wraps)
                ann.id = next_id
                next_id += 1
                out.annotations.append(ann)
                if f not in out.images:
                    t = None
                    tb = out.images[b.image_id].t
                    if info.t is not None and tb is not None:
                        t = info.t + (tb - info.t) * (f - a.image_id) / gap
                    out.images[f] = ImageInfo(f, info.width, info.height, t)
    out.annotations.sort(key=lambda a: (a.image_id, a.track_id))
    return out


# -- prefill from the tracker's output -------------------------------------------------------


def prefill_from_frame_result(frame: dict, keypoint_threshold: float = 0.3) -> list[PersonAnnotation]:
    """Proposed annotations (keyframe=False) from one line of a tracks JSONL (DESIGN.md schema).

    Neck: the track's `neck` pixel, else the shoulders' midpoint. Ankles: COCO keypoints 15/16
    above the threshold; when the track carries only the ankle midpoint, both ankles are put on
    it (the ground truth uses their midpoint, which is then exact).
    """
    out = []
    fid = int(frame["frame"])
    for tr in frame.get("tracks") or []:
        kps = tr.get("keypoints")
        kp = np.zeros((3, 3), dtype=float)

        def seen(i):
            if kps is None or len(kps) <= i:
                return None
            u, v, s = kps[i]
            return (float(u), float(v)) if s is not None and s >= keypoint_threshold else None

        neck = tr.get("neck")
        if neck is None:
            ls, rs = seen(KP["left_shoulder"]), seen(KP["right_shoulder"])
            if ls and rs:
                neck = ((ls[0] + rs[0]) / 2, (ls[1] + rs[1]) / 2)
        if neck is not None:
            kp[0] = (neck[0], neck[1], 2)
        la, ra = seen(KP["left_ankle"]), seen(KP["right_ankle"])
        if la is None and ra is None and tr.get("ankle") is not None:
            la = ra = tuple(tr["ankle"])
        if la is not None:
            kp[1] = (la[0], la[1], 2)
        if ra is not None:
            kp[2] = (ra[0], ra[1], 2)
        if not np.any(kp[:, 2] > 0):
            continue
        out.append(
            PersonAnnotation(
                image_id=fid,
                track_id=int(tr["id"]),
                keypoints=kp,
                is_target=bool(tr.get("is_target", False)),
                keyframe=False,
                extra={"source": "tracker", "confirmed": bool(tr.get("confirmed", True))},
            )
        )
    return out


# -- exports ---------------------------------------------------------------------------------


def to_coco(aset: AnnotationSet, image_name: str = "{stem}_{frame:06d}.jpg") -> dict:
    """Plain COCO-keypoints JSON (images / annotations / categories) for other tools.

    bbox is the tight box of the labelled joints, unwrapped around the neck: x may be near W
    and x + w past it for a person on the seam (COCO has no wrap). Out-of-view entries have no
    keypoints and are left out.
    """
    stem = Path(aset.video).stem or "video"
    images = [
        {"id": k, "file_name": image_name.format(stem=stem, frame=k), "width": im.width, "height": im.height, "frame_id": k}
        for k, im in sorted(aset.images.items())
    ]
    anns = []
    for a in aset.annotations:
        if a.out_of_view:
            continue
        w = aset.images[a.image_id].width
        pts = [(u, v) for u, v, vis in a.keypoints if vis > 0]
        if not pts:
            continue
        u0 = pts[0][0]
        us = [u0 + float(du_wrap(u, u0, w)) for u, _ in pts]
        vs = [v for _, v in pts]
        x, y = min(us), min(vs)
        bw, bh = max(us) - x, max(vs) - y
        if x < 0:
            x += w
        kp = []
        for u, v, vis in a.keypoints:
            kp += [round(float(u), 2), round(float(v), 2), int(vis)]
        anns.append({
            "id": int(a.id), "image_id": int(a.image_id), "category_id": 1, "keypoints": kp,
            "num_keypoints": int(np.sum(a.keypoints[:, 2] > 0)),
            "bbox": [round(x, 2), round(y, 2), round(bw, 2), round(bh, 2)], "area": round(bw * bh, 2), "iscrowd": 0,
            "track_id": int(a.track_id), "is_target": bool(a.is_target), "keyframe": bool(a.keyframe),
        })
    return {
        "info": {"description": f"panotrack annotations of {aset.video}", "version": str(aset.version)},
        "images": images,
        "annotations": anns,
        "categories": [{"id": 1, "name": "person", "supercategory": "person", "keypoints": list(JOINTS), "skeleton": [[1, 2], [1, 3]]}],
    }


CSV_COLUMNS = (
    "frame", "track_id", "is_target", "keyframe", "out_of_view",
    "neck_u", "neck_v", "left_ankle_u", "left_ankle_v", "right_ankle_u", "right_ankle_v",
    "x", "y", "neck_height",
)


def to_csv(aset: AnnotationSet, target_only: bool = False) -> str:
    """The paper-style table: one row per annotated person and frame.

    Joint columns are empty when not labelled; x, y (m, robot frame) and neck_height come from
    the annotated neck and ankles through the camera model (`ground_truth_person`), empty when
    no ankle is labelled or the person is out of view.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    anns = aset.target_annotations() if target_only else sorted(aset.annotations, key=lambda a: (a.image_id, a.track_id))
    for a in anns:
        cam = aset.camera_model(a.image_id)
        gt = ground_truth_person(a, cam)
        row = [a.image_id, a.track_id, int(bool(a.is_target or a.track_id == aset.target_track_id)), int(a.keyframe), int(a.out_of_view)]
        for j in JOINTS:
            p = a.joint(j)
            row += ["", ""] if p is None else [f"{p[0]:.2f}", f"{p[1]:.2f}"]
        if gt is None:
            row += ["", "", ""]
        else:
            row += [f"{gt[0]:.4f}", f"{gt[1]:.4f}", "" if gt[2] is None or not math.isfinite(gt[2]) else f"{gt[2]:.4f}"]
        w.writerow(row)
    return buf.getvalue()

