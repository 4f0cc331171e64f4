"""Multi-person metrics with ground-plane matching: MOTA, IDF1 (motmetrics), HOTA (trackeval).

Computed when at least two people are annotated. Frames: every frame with an annotation; ground
truth objects: the people with a ground position there; hypotheses: the tracks of that frame
(confirmed only, by default). A (person, track) pair may match only inside the scorer's gate
(matching.Gate: bearing, and range relative to distance).

- motmetrics gets the Euclidean ground distance in metres, NaN outside the gate, so MOTP is a
  mean error in metres.
- trackeval's HOTA needs a similarity in [0, 1]: s = max(0, 1 − d / r(ρ_GT)) inside the gate,
  with r(ρ) = max(range_abs_m, range_rel · ρ) the gate's range tolerance, and 0 outside; HOTA
  averages over its thresholds α = 0.05 … 0.95 on s.

`people` applies eq. 7-9 in their general form, N_v = every annotated person, with "person i is
tracked in frame f" meaning motmetrics matched i to some track there (MATCH or SWITCH event):
M1 = mean_i T_i / F_i, M2 = mean_i 1 / Frag_i (distinct track ids matched to i), M3 = mean_i of
the mean matched distance. It measures detection and tracking of everyone, whoever the tracker
chose as its target.
"""
from __future__ import annotations

import contextlib
import io
import math

import numpy as np

from ..io.tracks_jsonl import TrackLog
from .ground_truth import GroundTruth
from .matching import Gate

MOT_METRICS = ["mota", "motp", "idf1", "idp", "idr", "num_switches", "num_false_positives", "num_misses",
               "num_objects", "num_matches", "num_fragmentations", "mostly_tracked", "mostly_lost"]


def frame_pairs(log: TrackLog, gt: GroundTruth, gate: Gate, confirmed_only: bool = True):
    """Per annotated frame: (frame, gt ids, gt xy, track ids, track xy, distance matrix with NaN)."""
    for f in sorted(gt.frames):
        people = gt.frames[f]
        fr = log.frames.get(f)
        tracks = [] if fr is None else [t for t in fr.tracks if t.confirmed or not confirmed_only]
        g_xy = np.array([[p.x, p.y] for p in people], dtype=float).reshape(-1, 2)
        t_xy = np.array([[t.x, t.y] for t in tracks], dtype=float).reshape(-1, 2)
        d = np.linalg.norm(g_xy[:, None, :] - t_xy[None, :, :], axis=2) if len(people) and len(tracks) else np.zeros((len(people), len(tracks)))
        if d.size:
            d = np.where(gate.mask(t_xy, g_xy), d, np.nan)
        yield f, [p.track_id for p in people], g_xy, [t.id for t in tracks], t_xy, d


def mot_metrics(log: TrackLog, gt: GroundTruth, gate: Gate = Gate(), confirmed_only: bool = True) -> dict:
    """MOTA, MOTP (m), IDF1 and counts from motmetrics, plus HOTA, DetA, AssA from trackeval."""
    import motmetrics as mm

    acc = mm.MOTAccumulator(auto_id=False)
    pairs = list(frame_pairs(log, gt, gate, confirmed_only))
    for f, gids, _, tids, _, d in pairs:
        acc.update(gids, tids, d, frameid=f)
    summary = mm.metrics.create().compute(acc, metrics=MOT_METRICS, name="video")
    out = {k: _clean(summary[k].iloc[0]) for k in MOT_METRICS}
    out.update(hota(pairs, gt, gate))
    out["all_people"] = people_metrics(acc.mot_events)
    out["people"] = len(gt.track_ids)
    out["frames"] = len(pairs)
    return out


def people_metrics(events) -> dict:
    """Eq. 7-9 averaged over every annotated person, from motmetrics' per-frame events."""
    per: dict[int, dict] = {}
    for oid, rows in events[events["Type"].isin(["MATCH", "SWITCH", "MISS"])].groupby("OId"):
        hit = rows[rows["Type"] != "MISS"]
        ids = hit["HId"].unique()
        per[int(oid)] = {
            "annotated_frames": int(len(rows)),
            "tracked_frames": int(len(hit)),
            "M1": len(hit) / len(rows),
            "M2": 1.0 / len(ids) if len(ids) else 0.0,
            "M3": float(hit["D"].mean()) if len(hit) else None,
        }
    m3 = [p["M3"] for p in per.values() if p["M3"] is not None]
    return {
        "M1": float(np.mean([p["M1"] for p in per.values()])) if per else None,
        "M2": float(np.mean([p["M2"] for p in per.values()])) if per else None,
        "M3": float(np.mean(m3)) if m3 else None,
        "per_person": per,
    }


def hota(pairs, gt: GroundTruth, gate: Gate) -> dict:
    """HOTA via trackeval on ground-plane similarities (see the module docstring)."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # trackeval prints about optional datasets on import
            from trackeval.metrics import HOTA
    except ImportError:
        return {"HOTA": None, "DetA": None, "AssA": None, "hota_note": "trackeval not installed (pip install --no-deps trackeval==1.3.0)"}
    g_index: dict[int, int] = {}
    t_index: dict[int, int] = {}
    data = {"gt_ids": [], "tracker_ids": [], "similarity_scores": []}
    n_gt = n_tr = 0
    for _, gids, g_xy, tids, _, d in pairs:
        data["gt_ids"].append(np.array([g_index.setdefault(i, len(g_index)) for i in gids], dtype=int))
        data["tracker_ids"].append(np.array([t_index.setdefault(i, len(t_index)) for i in tids], dtype=int))
        tol = gate.range_tolerance(np.hypot(g_xy[:, 0], g_xy[:, 1])) if len(gids) else np.zeros(0)
        sim = np.zeros((len(gids), len(tids)))
        if d.size:
            sim = np.nan_to_num(np.clip(1.0 - d / tol[:, None], 0.0, 1.0), nan=0.0)
        data["similarity_scores"].append(sim)
        n_gt += len(gids)
        n_tr += len(tids)
    data.update(num_gt_dets=n_gt, num_tracker_dets=n_tr, num_gt_ids=len(g_index), num_tracker_ids=len(t_index),
                num_timesteps=len(pairs))
    res = HOTA().eval_sequence(data)
    return {
        "HOTA": _clean(float(np.mean(res["HOTA"]))),
        "DetA": _clean(float(np.mean(res["DetA"]))),
        "AssA": _clean(float(np.mean(res["AssA"]))),
    }


def _clean(v):
    v = v.item() if hasattr(v, "item") else v
    if isinstance(v, float):
        return None if not math.isfinite(v) else v
    return v
