"""The target: which track is the person the robot guides, and how sure we are.

Choice (TargetConfig.rule): "first" -- the first track corrected choose_after_corrections
times (paper: the first person detected; among the tracks born within FIRST_WINDOW_S of it, the
one most nearly ahead); "closest_ahead" -- the closest confirmed track within ahead_max_range_m and
+-ahead_max_bearing_deg of forward (MonoPTrack).

Re-identification: while the target track is matched, its body-crop features train an
appearance model (reid.AppearanceModel; it learns only from crops that still look like it once
trained). Every other track matched in the same frame (and not on the target's own spot,
TargetConfig.same_spot_m: that is the target tracked twice) is, by that fact, someone else: its
features go to a per-track model of "other people", and it can never inherit the target. When the
target is lost (its track deleted, or no detection for lost_after_misses frames), a track inherits
the target only if the mean f of its last few crops' features satisfies

    s_target(f) >= reid_accept   and   s_target(f) >= max(s_other_k(f), s_own(f)) + reid_margin

where k runs over the other known people and s_own is the track's own "other person" model
(frozen while the target is lost; only for tracks seen beside the target). A stranger who does
not look like the target is refused; so is anyone closer to a known other person, and a track
seen beside the target that still looks like itself (a look-alike) -- but a track that the
tracker swapped onto the target (it no longer looks like its old self) can inherit it. Before the model is trained, a lost target is chosen again by the rule among
tracks never seen together with it. Confidence: the appearance similarity of the latest crop (1.0
while untrained), times 0.9^misses while the track coasts; 0 when lost.

Hand-over (an operator's "follow this one", `hand_over`): the target moves to the chosen track and
the appearance model starts again, learning the new person from their own crops; what was
learnt of the previous target is kept as one of the "other people" (they are someone else now).
Handing over to nobody releases the target: no rule chooses one and no re-id hands one back until
the next hand-over (state "released").
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ..camera import EquirectCamera
from ..config import TargetConfig, by_name
from .ground_frame import IDENTITY, Pose2D
from .reid import AppearanceModel, appearance_features, body_crop
from .tracker import TrackState

EVIDENCE_FRAMES = 3  # crops a candidate needs before it may inherit the target
COAST_DECAY = 0.9
FIRST_WINDOW_S = 0.5
# Until this long after the first track's birth the "first" choice is provisional: a rival born
# in FIRST_WINDOW_S that is more nearly ahead but confirmed later (a far person, seen less often)
# still takes the target, and the switch is not a change of target.
FIRST_SETTLE_S = 1.0
MAX_OTHERS = 20
OTHERS_EVERY = 4  # other people's looks change slowly: learn them every 4th frame (crop features cost ~0.1 ms)


@dataclass
class TargetStatus:
    target_id: int | None
    confidence: float
    state: str  # "none" (not chosen yet), "tracking", "coasting", "lost", "released" (by an operator)
    similarity: float | None = None
    changes: int = 0  # times the target moved to a different track id
    reacquired: bool = False  # this frame the target was given to another track by re-id

    def to_json(self) -> dict:
        return {
            "target_id": self.target_id,
            "target_confidence": round(float(self.confidence), 4),
            "target_state": self.state,
            "target_similarity": None if self.similarity is None else round(float(self.similarity), 4),
        }


@dataclass
class _TrackLook:
    model: AppearanceModel
    recent: deque = field(default_factory=lambda: deque(maxlen=EVIDENCE_FRAMES))  # features of recent crops


class TargetManager:
    def __init__(self, camera: EquirectCamera, config: TargetConfig = TargetConfig()):
        self.camera = camera
        self.reconfigure(config)
        self.target_id: int | None = None
        self.model = AppearanceModel(config.reid_train_samples, config.reid_learning_rate)
        self.others: dict[int, _TrackLook] = {}  # tracks seen in the same frame as the target
        self.candidates: dict[int, _TrackLook] = {}  # tracks not (yet) known to be someone else
        self.changes = 0
        self.reid_checks = 0
        self.reid_refusals = 0
        self._ever = False
        self._last_sim: float | None = None
        self._frame = 0
        self._settle_until: float | None = None  # end of the provisional "first" choice (track time)
        self.handovers = 0
        self._released = False  # an operator released the target: nobody is chosen until a hand-over

    def reconfigure(self, config: TargetConfig) -> None:
        """New tunables (between frames): the target and what was learnt about it are kept."""
        self._rule = by_name(TARGET_RULES, config.rule, "target rule")
        self.config = config

    def hand_over(self, track_id: int | None) -> None:
        """Make `track_id` the target at once (None: release it); see the module docstring."""
        old = self.target_id
        if old is not None and old != track_id and self.model.samples:
            self.others[old] = _TrackLook(self.model)  # the old target is someone else from now on
        self.model = AppearanceModel(self.config.reid_train_samples, self.config.reid_learning_rate)
        self.target_id = track_id
        self._released = track_id is None
        self._ever = True
        self._settle_until = None
        self._last_sim = None
        self.handovers += 1
        if track_id is not None:
            self.others.pop(track_id, None)
            self.candidates.pop(track_id, None)

    # ------------------------------------------------------------------------------------------
    def update(
        self, tracks: list[TrackState], image: np.ndarray | None, pose: Pose2D = IDENTITY, t: float | None = None
    ) -> TargetStatus:
        """One frame: choose / keep / re-identify the target. t (s) enables the provisional start window."""
        alive = {t.id: t for t in tracks}
        self._frame += 1
        target = alive.get(self.target_id) if self.target_id is not None else None
        searching = self.target_id is not None and (target is None or target.misses >= self.config.lost_after_misses)
        feats = self._features(tracks, image, every_frame=searching)
        reacquired = False
        if self._released:
            return TargetStatus(None, 0.0, "released", changes=self.changes)
        if self.target_id is None and not self._ever:
            choice = self._choose(tracks, pose, exclude=set())
            if choice is not None:
                self._set_target(choice.id)
                target = choice
                if t is not None and self._rule.provisional:
                    self._settle_until = min(tr.born_t for tr in tracks) + FIRST_SETTLE_S
        elif self._settle_until is not None:
            if t is None or t > self._settle_until or self.changes:
                self._settle_until = None
            else:
                choice = self._choose(tracks, pose, exclude=set())
                if choice is not None and choice.id != self.target_id:
                    self._restart_with(choice.id)
                    target = choice
        target_seen = target is not None and target.misses == 0
        if target_seen:
            # everyone matched together with the target is someone else -- except a track on the
            # target's own spot: that is the target tracked twice (a split detection), and
            # calling it "someone else who looks like the target" would block every re-id later
            beside = {tr.id for tr in tracks if tr.id != target.id and tr.misses == 0
                      and math.hypot(tr.x[0] - target.x[0], tr.x[1] - target.x[1]) >= self.config.same_spot_m}
            for tid in feats:
                if tid in beside:
                    look = self.others.setdefault(tid, self.candidates.pop(tid, None) or self._new_look())
                    look.model.update(feats[tid])
            f = feats.get(target.id)
            if f is not None:
                self._last_sim = self.model.score(f) if self.model.trained else None
                if not self.model.trained or self._last_sim >= self.config.reid_update_min:
                    self.model.update(f)
        lost = self.target_id is not None and (target is None or target.misses >= self.config.lost_after_misses)
        if (lost or (self.target_id is None and self._ever)) and tracks:
            new = self._reidentify(tracks, feats, pose)
            if new is not None and new.id != self.target_id:
                self._set_target(new.id)
                target, lost, reacquired = new, False, True
        # candidates die with their tracks; other people's looks are remembered (the person may
        # come back under a new track while the target is lost), the most recent MAX_OTHERS
        for tid in [k for k in self.candidates if k not in alive]:
            del self.candidates[tid]
        while len(self.others) > MAX_OTHERS:
            del self.others[next(iter(self.others))]
        return self._status(target, lost, reacquired)

    # ------------------------------------------------------------------------------------------
    def _new_look(self) -> _TrackLook:
        return _TrackLook(AppearanceModel(self.config.reid_train_samples, self.config.reid_learning_rate))

    def _features(self, tracks: list[TrackState], image, every_frame: bool) -> dict[int, np.ndarray]:
        """Crop features of the matched tracks: the target's every frame; the others' every
        OTHERS_EVERY frames (in turn), except while searching for a lost target (every frame)."""
        out = {}
        if image is None:
            return out
        for t in tracks:
            det = t.detection
            if det is None or t.misses:
                continue
            if not every_frame and t.id != self.target_id and (self._frame + t.id) % OTHERS_EVERY:
                continue
            crop = body_crop(image, det.neck, det.ankle, self.config, self.camera.wraps)
            if crop is not None and crop.size:
                out[t.id] = appearance_features(crop)
        return out

    def _restart_with(self, tid: int) -> None:
        """Replace a provisional first choice: nothing learnt about the old one carries over."""
        self.target_id = tid
        self.model = AppearanceModel(self.config.reid_train_samples, self.config.reid_learning_rate)
        self.others.clear()
        self.candidates.clear()

    def _set_target(self, tid: int) -> None:
        if self.target_id is not None and tid != self.target_id:
            self.changes += 1
        self.target_id = tid
        self._ever = True
        self.others.pop(tid, None)
        self.candidates.pop(tid, None)

    def _choose(self, tracks: list[TrackState], pose: Pose2D, exclude: set[int]) -> TrackState | None:
        return self._rule.choose(tracks, pose, exclude, self.config)

    def _reidentify(self, tracks: list[TrackState], feats: dict[int, np.ndarray], pose: Pose2D) -> TrackState | None:
        if not self.model.trained:
            return self._choose(tracks, pose, exclude=set(self.others) | {self.target_id})
        best, best_s = None, -1.0
        for t in tracks:
            if t.id == self.target_id or t.id not in feats:
                continue
            known = t.id in self.others
            look = self.others[t.id] if known else self.candidates.setdefault(t.id, self._new_look())
            look.recent.append(feats[t.id])
            if not known:
                look.model.update(feats[t.id])
            if len(look.recent) < EVIDENCE_FRAMES:
                continue
            self.reid_checks += 1
            f = np.mean(look.recent, axis=0)
            s_t = self.model.score(f)
            # a track seen beside the target may inherit it only if it no longer looks like the
            # person it was (its model is frozen while the target is lost): the tracker swapped
            s_own = look.model.score(f) if known else -1.0
            s_o = max((o.model.score(f) for k, o in self.others.items() if k != t.id), default=-1.0)
            if s_t >= self.config.reid_accept and s_t >= max(s_o, s_own) + self.config.reid_margin:
                if s_t > best_s:
                    best, best_s = t, s_t
            else:
                self.reid_refusals += 1
        if best is not None:
            self._last_sim = best_s
        return best

    def _status(self, target: TrackState | None, lost: bool, reacquired: bool) -> TargetStatus:
        if self.target_id is None:
            return TargetStatus(None, 0.0, "none", changes=self.changes)
        if lost or target is None:
            # the system no longer claims to know where the target is: no target in the output
            # (the old id is kept inside, and comes back if its track is matched again)
            return TargetStatus(None, 0.0, "lost", changes=self.changes)
        sim = self._last_sim if self.model.trained else None
        base = 1.0 if sim is None else float(np.clip(sim, 0.0, 1.0))
        conf = base * COAST_DECAY**target.misses
        return TargetStatus(self.target_id, conf, "tracking" if target.misses == 0 else "coasting", sim,
                            self.changes, reacquired)


# -- who becomes the target (TargetConfig.rule) ----------------------------------------------


def _ready(tracks: list[TrackState], exclude: set[int], config: TargetConfig) -> list[TrackState]:
    """Tracks that may be chosen: confirmed, or corrected choose_after_corrections times."""
    k = config.choose_after_corrections
    return [t for t in tracks if (t.confirmed or t.corrections >= k) and t.id not in exclude]


def choose_first(tracks: list[TrackState], pose: Pose2D, exclude: set[int], config: TargetConfig) -> TrackState | None:
    """The paper's "first person detected". People in view from the start are born a frame or two
    apart (a missed detection), so all tracks born within FIRST_WINDOW_S of the first ready one
    compete, and the one most nearly ahead wins (once it is ready)."""
    pool = _ready(tracks, exclude, config)
    if not pool:
        return None
    t_first = min(t.born_t for t in pool)
    rivals = [t for t in tracks if t.id not in exclude and t.born_t <= t_first + FIRST_WINDOW_S and t.corrections >= 2]
    best = min(rivals, key=lambda t: (abs(math.atan2(*t.robot_position(pose)[::-1])), t.id))
    return best if (best.confirmed or best.corrections >= config.choose_after_corrections) else None


def choose_closest_ahead(tracks: list[TrackState], pose: Pose2D, exclude: set[int], config: TargetConfig) -> TrackState | None:
    """MonoPTrack's rule: the closest ready track within ahead_max_range_m and
    +-ahead_max_bearing_deg of forward."""
    ahead = []
    for t in _ready(tracks, exclude, config):
        x, y = t.robot_position(pose)
        rng, bearing = math.hypot(x, y), math.degrees(math.atan2(y, x))
        if rng <= config.ahead_max_range_m and abs(bearing) <= config.ahead_max_bearing_deg:
            ahead.append((rng, t.id, t))
    return min(ahead)[2] if ahead else None


@dataclass(frozen=True)
class TargetRule:
    """`choose(tracks, pose, exclude, config)` -> the track to make the target, or None; with
    `provisional`, the first choice may still move to a rival until FIRST_SETTLE_S after the
    first track's birth."""

    choose: Callable[[list[TrackState], Pose2D, set[int], TargetConfig], TrackState | None]
    provisional: bool


TARGET_RULES: Mapping[str, TargetRule] = {
    "first": TargetRule(choose_first, provisional=True),
    "closest_ahead": TargetRule(choose_closest_ahead, provisional=False),
}
