"""When does a reported track count as tracking an annotated person? (docs/scorer.md)

The rule, per annotated frame:

1. The tracker's target is the track flagged `is_target`, else the track whose id is the frame's
   `target_id`. No such track (or no line for the frame): the target is *lost*.
2. The gate. With the target's ground truth at bearing θ_GT and range ρ_GT, and the track at
   (θ, ρ), the track is on the target when both hold:

       |θ − θ_GT| (wrapped) ≤ gate_bearing_deg                       (default 10°)
       |ρ − ρ_GT|           ≤ max(gate_range_abs_m, gate_range_rel · ρ_GT)   (0.5 m, 0.25)

   Bearing is what a panoramic camera measures well at any range; range error grows with
   distance (one pixel of ankle error at 7 m is ~0.3 m), so its tolerance is relative to ρ_GT,
   with a floor near the robot. A fixed metric radius would call a far target lost while the
   tracker is on it.
3. Never the wrong person: if another annotated person in the frame is closer (Euclidean, on the
   ground) to the track than the target is, the track is on that person, and the target is
   lost in this frame even when the gate holds.

The same gate decides which (person, track) pairs may match in the MOT metrics.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..camera import wrap_deg
from ..config import ScorerConfig
from ..types import FrameResult, TrackOutput
from .ground_truth import GroundTruthPerson

# Why a frame is not tracked (the per-frame sequence says which).
TRACKED = "tracked"
MISSING_FRAME = "frame_missing"  # the tracks file has no line for an annotated frame
NO_TARGET = "no_target"  # the tracker reports no target in this frame
OUT_OF_GATE = "out_of_gate"  # the reported target is not where the target is
WRONG_PERSON = "wrong_person"  # the reported target is on another annotated person


@dataclass(frozen=True)
class Gate:
    bearing_deg: float = 10.0
    range_abs_m: float = 0.5
    range_rel: float = 0.25

    @classmethod
    def from_config(cls, c: ScorerConfig) -> "Gate":
        return cls(c.gate_bearing_deg, c.gate_range_abs_m, c.gate_range_rel)

    def range_tolerance(self, rho_gt):
        """max(range_abs_m, range_rel * rho_GT)."""
        return np.maximum(self.range_abs_m, self.range_rel * np.asarray(rho_gt, dtype=float))

    def contains(self, track_xy, gt_xy) -> bool:
        """Both gates hold for a track at track_xy and a person at gt_xy (metres, robot frame)."""
        return bool(self.mask(np.asarray([track_xy], float), np.asarray([gt_xy], float))[0, 0])

    def mask(self, tracks_xy: np.ndarray, gt_xy: np.ndarray) -> np.ndarray:
        """(n_gt, n_tracks) booleans: track j within the gate of person i."""
        tracks_xy = np.asarray(tracks_xy, dtype=float).reshape(-1, 2)
        gt_xy = np.asarray(gt_xy, dtype=float).reshape(-1, 2)
        th_t = np.degrees(np.arctan2(tracks_xy[:, 1], tracks_xy[:, 0]))
        th_g = np.degrees(np.arctan2(gt_xy[:, 1], gt_xy[:, 0]))
        rho_t = np.hypot(tracks_xy[:, 0], tracks_xy[:, 1])
        rho_g = np.hypot(gt_xy[:, 0], gt_xy[:, 1])
        dth = np.abs(wrap_deg(th_t[None, :] - th_g[:, None]))
        drho = np.abs(rho_t[None, :] - rho_g[:, None])
        return (dth <= self.bearing_deg) & (drho <= self.range_tolerance(rho_g)[:, None])


@dataclass(frozen=True)
class TargetMatch:
    """What the scorer makes of one annotated frame for the target."""

    frame: int
    status: str  # TRACKED or one of the reasons above
    track_id: int | None  # the reported target track (None when none)
    error_m: float | None  # ground error of the reported target track, when tracked
    gt_distance_m: float  # rho_GT of the target

    @property
    def tracked(self) -> bool:
        return self.status == TRACKED


def reported_target(fr: FrameResult) -> TrackOutput | None:
    """The track the tracker says is the target: `is_target`, else id == `target_id`."""
    for t in fr.tracks:
        if t.is_target:
            return t
    if fr.target_id is not None:
        for t in fr.tracks:
            if t.id == fr.target_id:
                return t
    return None


def match_target(
    frame: int,
    fr: FrameResult | None,
    target: GroundTruthPerson,
    others: list[GroundTruthPerson],
    gate: Gate,
) -> TargetMatch:
    """Apply the rule of this module's docstring to one annotated frame."""
    rho = target.distance
    if fr is None:
        return TargetMatch(frame, MISSING_FRAME, None, None, rho)
    tr = reported_target(fr)
    if tr is None:
        return TargetMatch(frame, NO_TARGET, None, None, rho)
    err = math.hypot(tr.x - target.x, tr.y - target.y)
    if not gate.contains((tr.x, tr.y), (target.x, target.y)):
        return TargetMatch(frame, OUT_OF_GATE, tr.id, None, rho)
    for p in others:
        if math.hypot(tr.x - p.x, tr.y - p.y) < err:
            return TargetMatch(frame, WRONG_PERSON, tr.id, None, rho)
    return TargetMatch(frame, TRACKED, tr.id, err, rho)
