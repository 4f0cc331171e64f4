"""The paper's target metrics (eq. 7-9) for one video, and their average over videos.

With one target (N_v = 1, as in the paper), over the F frames where the target is annotated with a
ground position, and T of them tracked (matching.py decides which):

    M1 = T / F                                   normalised tracked time (eq. 7), higher is better
    M2 = 1 / Frag                                tracking turnover (eq. 8), Frag = number of
                                                 distinct track ids that tracked the target;
                                                 M2 = 0 when the target is never tracked
    M3 = mean over tracked frames of             localisation error in metres (eq. 9), lower is
         sqrt((X - X_GT)^2 + (Y - Y_GT)^2)       better; None when nothing was tracked

Also: the error binned by ground-truth distance (paper Fig. 6-7), the tracked fraction per bin,
the detection range (farthest rho_GT at which the target was tracked), and the per-frame
tracked/lost sequence (paper Fig. 5).
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ..io.tracks_jsonl import TrackLog
from .ground_truth import GroundTruth
from .matching import MISSING_FRAME, Gate, TargetMatch, match_target


@dataclass(frozen=True)
class DistanceBin:
    lo_m: float
    hi_m: float
    annotated: int
    tracked: int
    mean_error_m: float | None

    def to_json(self) -> dict:
        return {
            "lo_m": self.lo_m,
            "hi_m": self.hi_m,
            "annotated": self.annotated,
            "tracked": self.tracked,
            "tracked_fraction": round(self.tracked / self.annotated, 4) if self.annotated else None,
            "mean_error_m": _r(self.mean_error_m),
        }


@dataclass
class VideoScore:
    """M1, M2, M3 and what they were computed from, for one video."""

    name: str
    annotated_frames: int
    tracked_frames: int
    track_ids: list[int]  # distinct ids that tracked the target, in order of first use
    m1: float
    m2: float
    m3: float | None
    sequence: list[TargetMatch]
    bins: list[DistanceBin]
    detection_range_m: float | None
    missing_frames: list[int]
    lost_reasons: dict[str, int] = field(default_factory=dict)

    @property
    def frag(self) -> int:
        return len(self.track_ids)

    def to_json(self, with_sequence: bool = True) -> dict:
        d = {
            "name": self.name,
            "M1": round(self.m1, 4),
            "M2": round(self.m2, 4),
            "M3": _r(self.m3),
            "frag": self.frag,
            "target_track_ids": self.track_ids,
            "annotated_frames": self.annotated_frames,
            "tracked_frames": self.tracked_frames,
            "detection_range_m": _r(self.detection_range_m),
            "missing_frames": {"count": len(self.missing_frames), "frames": self.missing_frames},
            "lost_reasons": self.lost_reasons,
            "error_by_distance": [b.to_json() for b in self.bins],
        }
        if with_sequence:
            d["sequence"] = [
                {
                    "frame": m.frame,
                    "status": m.status,
                    "track_id": m.track_id,
                    "error_m": _r(m.error_m),
                    "gt_distance_m": _r(m.gt_distance_m),
                }
                for m in self.sequence
            ]
        return d


def score_video(log: TrackLog, gt: GroundTruth, gate: Gate = Gate(), bin_m: float = 1.0, name: str = "") -> VideoScore:
    """Eq. 7-9 for one video; frames annotated but absent from the tracks file count as lost."""
    seq: list[TargetMatch] = []
    for f in gt.target_frames():
        people = gt.frames[f]
        target = next(p for p in people if p.is_target)
        others = [p for p in people if not p.is_target]
        seq.append(match_target(f, log.frames.get(f), target, others, gate))
    tracked = [m for m in seq if m.tracked]
    ids: list[int] = []
    for m in tracked:
        if m.track_id not in ids:
            ids.append(m.track_id)
    F, T = len(seq), len(tracked)
    m1 = T / F if F else 0.0
    m2 = 1.0 / len(ids) if ids else 0.0
    m3 = float(np.mean([m.error_m for m in tracked])) if tracked else None
    return VideoScore(
        name=name or log.path,
        annotated_frames=F,
        tracked_frames=T,
        track_ids=ids,
        m1=m1,
        m2=m2,
        m3=m3,
        sequence=seq,
        bins=distance_bins(seq, bin_m),
        detection_range_m=max((m.gt_distance_m for m in tracked), default=None),
        missing_frames=[m.frame for m in seq if m.status == MISSING_FRAME],
        lost_reasons=dict(Counter(m.status for m in seq if not m.tracked)),
    )


def distance_bins(seq: list[TargetMatch], bin_m: float = 1.0) -> list[DistanceBin]:
    """Bins [k·bin_m, (k+1)·bin_m) of rho_GT from 0 to the farthest annotated distance."""
    if not seq:
        return []
    top = max(m.gt_distance_m for m in seq)
    out = []
    for k in range(int(math.floor(top / bin_m)) + 1):
        lo, hi = k * bin_m, (k + 1) * bin_m
        inside = [m for m in seq if lo <= m.gt_distance_m < hi]
        errs = [m.error_m for m in inside if m.tracked]
        out.append(DistanceBin(lo, hi, len(inside), len(errs), float(np.mean(errs)) if errs else None))
    return out


def average_scores(scores: list[VideoScore]) -> dict:
    """Mean M1, M2 over videos; mean M3 over the videos where the target was tracked at all."""
    m3 = [s.m3 for s in scores if s.m3 is not None]
    ranges = [s.detection_range_m for s in scores if s.detection_range_m is not None]
    return {
        "videos": len(scores),
        "M1": _r(float(np.mean([s.m1 for s in scores]))) if scores else None,
        "M2": _r(float(np.mean([s.m2 for s in scores]))) if scores else None,
        "M3": _r(float(np.mean(m3))) if m3 else None,
        "M3_videos": len(m3),
        "detection_range_m": _r(max(ranges)) if ranges else None,
    }


def _r(x: float | None, nd: int = 4):
    return None if x is None or not math.isfinite(x) else round(float(x), nd)
