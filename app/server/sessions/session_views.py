"""Views over a session's processed frames for the live page: the seek bar's timeline and one
person's history. Pure functions of the frame results (and the session's ground truth).

timeline: the target's id over the processed frames as runs [first, last, id | null], and the
events the seek bar marks -- the target lost (id -> none), its ID changed (the target came back
as, or swapped to, another track), handed over by an operator (`target_handover` on the frame),
and the frames with an annotated keyframe of the ground-truth target.

history: for one track id, per frame it was in: range rho = sqrt(x^2 + y^2) and bearing
theta = atan2(y, x) (degrees, robot frame), and whether it was the target.
"""
from __future__ import annotations

import math

from panotrack.pipeline.io.annotations import AnnotationSet
from panotrack.pipeline.types import FrameResult


def target_events(results: list[FrameResult]) -> tuple[list[list], list[dict]]:
    """(runs, events) of the target id over `results` (in frame order)."""
    runs: list[list] = []
    events: list[dict] = []
    last_seen: int | None = None  # the last target id before a loss
    prev: int | None = None
    for r in results:
        tid = r.target_id
        if runs and runs[-1][2] == tid:
            runs[-1][1] = r.frame
        else:
            runs.append([r.frame, r.frame, tid])
        handover = r.extra.get("target_handover") if isinstance(r.extra, dict) else None
        if handover is not None:
            events.append({"frame": r.frame, "kind": "handover", "from": handover.get("from"), "to": handover.get("to")})
        elif tid is None and prev is not None:
            events.append({"frame": r.frame, "kind": "lost", "from": prev})
        elif tid is not None and last_seen is not None and tid != last_seen:
            events.append({"frame": r.frame, "kind": "id_change", "from": last_seen, "to": tid})
        if tid is not None:
            last_seen = tid
        prev = tid
    return runs, events


def annotated_keyframes(annotations: AnnotationSet | None) -> list[int]:
    """Frames with a keyframe of the annotated target (of anyone when no target is set)."""
    if annotations is None:
        return []
    target = annotations.target_track_id
    return sorted({a.image_id for a in annotations.annotations
                   if a.keyframe and not a.out_of_view and (target is None or a.track_id == target)})


def timeline(results: list[FrameResult], annotations: AnnotationSet | None, frame_count: int | None,
             fps: float | None) -> dict:
    runs, events = target_events(results)
    return {
        "frame_count": frame_count,
        "fps": fps,
        "processed": [results[0].frame, results[-1].frame] if results else None,
        "processed_count": len(results),
        "target_runs": runs,
        "events": events,
        "keyframes": annotated_keyframes(annotations),
    }


def track_history(results: list[FrameResult], track_id: int) -> dict:
    frames, t, rng, bearing, target = [], [], [], [], []
    for r in results:
        tr = next((x for x in r.tracks if x.id == track_id), None)
        if tr is None:
            continue
        frames.append(r.frame)
        t.append(round(float(r.t), 3))
        rng.append(round(math.hypot(tr.x, tr.y), 3))
        bearing.append(round(math.degrees(math.atan2(tr.y, tr.x)), 2))
        target.append(bool(tr.is_target))
    return {"track_id": track_id, "frames": frames, "t": t, "range": rng, "bearing": bearing, "target": target}
