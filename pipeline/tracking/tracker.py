"""Multi-person tracker: one UKF per person in the ground frame + GNN association (paper 3.4).

Per frame (`Tracker.step`):
  1. detections -> observations [neck_u, neck_v, ankle_u, ankle_v]; NaN, out-of-image keypoints
     and ankles at or above the horizon are dropped (counted);
  2. predict every track by dt = t - t_prev (dt < 0: the frame is skipped; dt > max_gap_s: every
     track is re-initialised; both counted);
  3. predicted measurement and S per track, gated cost, assignment (GNN or greedy);
  4. UKF correction of the matched tracks (the neck alone when the ankles are hidden); an
     unmatched track counts a miss only where the detector looked (`looked`, ROI's crops);
  5. birth from an unmatched observation with an ankle at least birth_min_px from every predicted
     ankle; a track is confirmed after more than confirm_after corrections; deleted when
     trace(P) >= delete_limit (or, still tentative, after tentative_max_misses misses in a row).
IDs are integers from 1, never reused.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

import numpy as np

from ..camera import EquirectCamera
from ..config import TrackerConfig, by_name, pixel_scale
from ..types import Detection
from ..wrap import pixel_distance
from .association import ASSIGNERS, DISTANCES, Observations, gated_costs
from .filters import FILTER_BACKENDS, FilterBackend
from .ground_frame import IDENTITY, Pose2D, robot_to_world, rotate_to_robot, world_to_robot
from .ukf import FilterpyPersonUKF, MeasurementPrediction, observe_states


@dataclass
class TrackState:
    """One person's track. x = [x, y, vx, vy, h_N] in the ground frame, P its covariance."""

    id: int
    x: np.ndarray
    P: np.ndarray
    born_t: float
    corrections: int = 0
    misses: int = 0  # frames in a row without a matched detection
    age: int = 0  # frames since birth
    confirmed: bool = False
    detection: Detection | None = None  # the detection matched in the latest frame
    z_pred: np.ndarray | None = None  # predicted measurement before the latest correction
    mahalanobis2: float | None = None  # d^2 of the latest correction
    filter: FilterpyPersonUKF | None = field(default=None, repr=False)  # only with backend="filterpy"

    def robot_position(self, pose: Pose2D) -> tuple[float, float]:
        xr, yr = world_to_robot(pose, self.x[0], self.x[1])
        return float(xr), float(yr)

    def robot_velocity(self, pose: Pose2D) -> tuple[float, float]:
        vx, vy = rotate_to_robot(pose, self.x[2], self.x[3])
        return float(vx), float(vy)


@dataclass
class TrackerStats:
    """Counters of everything the tracker skipped or repaired (the --json summary reports them)."""

    frames: int = 0
    skipped_frames_time_backwards: int = 0
    time_jumps_reinit: int = 0
    repeated_timestamps: int = 0
    rejected_keypoints: int = 0
    rejected_detections: int = 0
    births: int = 0
    deletions: int = 0
    unlooked_track_frames: int = 0  # unmatched tracks where the detector did not look (no miss)

    def to_json(self) -> dict:
        return dict(self.__dict__)


def ref_birth_blockers(near: list[int], j: int, d2: np.ndarray, n_pred: int, gate_mahalanobis2: float) -> list[int]:
    """Reference code: every track whose predicted ankle is within birth_min_px of observation j
    blocks its birth (indices k >= n_pred are tracks born earlier in this frame)."""
    return near


def gated_birth_blockers(near: list[int], j: int, d2: np.ndarray, n_pred: int, gate_mahalanobis2: float) -> list[int]:
    """Near in pixels is not enough: an observation outside a track's Mahalanobis gate is someone
    else (a person stepping out from behind another), not a duplicate of that track."""
    return [k for k in near if k >= n_pred or d2[k, j] <= gate_mahalanobis2]


BIRTH_RULES: Mapping[str, Callable[[list[int], int, np.ndarray, int, float], list[int]]] = {
    "ref": ref_birth_blockers, "gated": gated_birth_blockers}


class Tracker:
    """`step(detections, t, robot_pose)` -> the live tracks (tentative and confirmed)."""

    def __init__(self, camera: EquirectCamera, config: TrackerConfig = TrackerConfig()):
        self.camera = camera
        self.period = float(camera.width) if camera.wraps else None
        self.tracks: list[TrackState] = []
        self.stats = TrackerStats()
        self.last_t: float | None = None
        self.last_pose: Pose2D = IDENTITY
        self._next_id = 1
        self._d2 = np.zeros((0, 0))
        self.reconfigure(config)

    def reconfigure(self, config: TrackerConfig) -> None:
        """New tunables (between frames): the tracks are kept. The config's names are resolved
        here, once, into the objects the step uses; ValueError for an unknown name."""
        self._assign = by_name(ASSIGNERS, config.association, "tracker association")
        self._distance = by_name(DISTANCES, config.distance, "tracker distance")
        self._birth_blockers = by_name(BIRTH_RULES, config.birth_rule, "tracker birth_rule")
        self.filters: FilterBackend = by_name(FILTER_BACKENDS, config.backend, "tracker backend")(self.camera, config)
        self.config = config
        self.px = pixel_scale(self.camera.width)
        for tr in self.tracks:
            self.filters.start(tr)

    def project(self, track: TrackState, pose: Pose2D) -> np.ndarray:
        """The track's state seen from `pose`: [neck_u, neck_v, ankle_u, ankle_v] in pixels."""
        return observe_states(self.camera, pose, track.x[None])[0]

    def project_all(self, tracks: list[TrackState], pose: Pose2D) -> np.ndarray:
        """`project` of every track in one camera-model call: (len(tracks), 4)."""
        if not tracks:
            return np.zeros((0, 4))
        return observe_states(self.camera, pose, np.array([tr.x for tr in tracks]))

    # -- observations -------------------------------------------------------------------------
    def observations(self, detections: list[Detection]) -> tuple[Observations, list[Detection]]:
        """Valid observations and the detections they came from; the rest are counted and dropped."""
        W, H = self.camera.width, self.camera.height
        rows, kept = [], []
        for det in detections:
            neck = self._valid_pixel(det.neck, W, H)
            ankle = self._valid_pixel(det.ankle, W, H)
            if ankle is not None and ankle[1] <= H / 2.0:
                # a foot at or above the horizon has no ground position: a bad keypoint
                ankle = None
                self.stats.rejected_keypoints += 1
            if neck is None and ankle is None:
                self.stats.rejected_detections += 1
                continue
            rows.append([*(neck or (np.nan, np.nan)), *(ankle or (np.nan, np.nan))])
            kept.append(det)
        z = np.array(rows, dtype=float).reshape(-1, 4)
        return Observations(z), kept

    def _valid_pixel(self, p, W: int, H: int):
        if p is None:
            return None
        u, v = float(p[0]), float(p[1])
        # (NaN fails every comparison, so it is rejected here too)
        if not (0.0 <= v <= H) or not (-1.0 <= u <= W + 1.0):
            self.stats.rejected_keypoints += 1
            return None
        return (u % W if self.camera.wraps else u, v)

    # -- the step -------------------------------------------------------------------------------
    def step(self, detections: list[Detection], t: float, robot_pose: Pose2D | None = None,
             protected: Iterable[int] = (),
             looked: Callable[[np.ndarray], np.ndarray] | None = None) -> list[TrackState]:
        """One frame at time t (s). `protected`: ids of tracks to keep longer while unseen (the
        target, which ROI keeps looking for): they die at delete_trace x protected_delete_factor.
        `looked`: predicted measurements [n, 4] -> bool [n], whether the detector analysed that
        spot this frame; an unmatched track it did not look at is predicted on without a miss
        (None: the detector looked everywhere)."""
        pose = IDENTITY if robot_pose is None else robot_pose
        self.stats.frames += 1
        if not np.isfinite(t):
            self.stats.skipped_frames_time_backwards += 1
            return self.tracks
        if self.last_t is not None and t < self.last_t:
            self.stats.skipped_frames_time_backwards += 1
            return self.tracks
        dt = 0.0 if self.last_t is None else t - self.last_t
        if dt == 0.0 and self.last_t is not None:
            self.stats.repeated_timestamps += 1
        if dt > self.config.max_gap_s and self.tracks:
            # nobody's position is known after a long gap: honest re-initialisation, not a guess
            self.stats.time_jumps_reinit += 1
            self.stats.deletions += len(self.tracks)
            self.tracks = []
        self.last_t = t
        self.last_pose = pose

        obs, dets = self.observations(detections)
        for tr in self.tracks:
            tr.detection = None
            tr.age += 1
        pred = self._predict(dt, pose)
        matches = self._associate(pred, obs)
        matched_tracks = {i for i, _ in matches}
        self.filters.correct(self.tracks, pred, matches, obs, pose)
        for i, j in matches:
            self._mark_corrected(self.tracks[i], pred.z[i], dets[j])
        seen = np.ones(len(self.tracks), dtype=bool) if looked is None or not self.tracks else np.asarray(looked(pred.z), dtype=bool)
        for i, tr in enumerate(self.tracks):
            if i not in matched_tracks:
                tr.z_pred = pred.z[i]
                if seen[i]:
                    tr.misses += 1
                else:
                    self.stats.unlooked_track_frames += 1
        self._births(pred, obs, dets, {j for _, j in matches}, t, pose)
        self._deletions(set(protected))
        return self.tracks

    def _predict(self, dt: float, pose: Pose2D) -> MeasurementPrediction:
        if not self.tracks:
            return MeasurementPrediction(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 5, 4)))
        return self.filters.predict(self.tracks, dt, pose)

    def _associate(self, pred: MeasurementPrediction, obs: Observations) -> list[tuple[int, int]]:
        self._d2 = np.full((len(self.tracks), len(obs)), np.inf)
        if len(self.tracks) == 0 or len(obs) == 0:
            return []
        gate_px, gate_m2 = self.config.gate_px * self.px, self.config.gate_mahalanobis2
        cost, allowed, self._d2 = gated_costs(pred, obs, self.period, distance=self._distance,
                                              gate_px=gate_px, gate_mahalanobis2=gate_m2)
        return self._assign(cost, allowed, self._distance.gate_cost(pred, gate_px, gate_m2))

    def _mark_corrected(self, tr: TrackState, z_pred: np.ndarray, det: Detection) -> None:
        tr.z_pred = z_pred
        tr.detection = det
        tr.corrections += 1
        tr.misses = 0
        if tr.corrections > self.config.confirm_after:
            tr.confirmed = True

    def _births(self, pred: MeasurementPrediction, obs: Observations, dets: list[Detection], used: set[int],
                t: float, pose: Pose2D) -> None:
        cfg = self.config
        min_px = cfg.birth_min_px * self.px
        n_pred = pred.z.shape[0]
        ankles = [pred.z[i, 2:4] for i in range(n_pred)]
        for j in range(len(obs)):
            if j in used or not obs.has_ankle[j]:
                continue
            a = obs.z[j, 2:4]
            near = [k for k, b in enumerate(ankles) if pixel_distance(a, b, self.period) < min_px]
            if self._birth_blockers(near, j, self._d2, n_pred, cfg.gate_mahalanobis2):
                continue
            x0 = self._initial_state(obs.z[j], pose)
            if x0 is None:
                continue
            P0 = np.diag([cfg.init_pos_var, cfg.init_pos_var, cfg.init_vel_var, cfg.init_vel_var, cfg.init_neck_var])
            tr = TrackState(self._next_id, x0, P0, born_t=t, detection=dets[j])
            tr.z_pred = self.project(tr, pose)
            self.filters.start(tr)
            self._next_id += 1
            self.tracks.append(tr)
            self.stats.births += 1
            ankles.append(a)

    def _initial_state(self, zrow: np.ndarray, pose: Pose2D) -> np.ndarray | None:
        xr, yr = self.camera.ground_position(zrow[2], zrow[3])
        if not (np.isfinite(xr) and np.isfinite(yr)):
            return None
        h = float(self.camera.neck_height(np.hypot(xr, yr), zrow[1])) if np.isfinite(zrow[0]) else np.nan
        if not np.isfinite(h) or not (0.3 <= h <= 2.5):
            h = self.config.default_person_height_m
        wx, wy = robot_to_world(pose, xr, yr)
        return np.array([float(wx), float(wy), 0.0, 0.0, h])

    def _deletions(self, protected: set[int]) -> None:
        cfg = self.config
        keep = []
        for tr in self.tracks:
            limit = delete_limit(cfg, self._range(tr)) * (cfg.protected_delete_factor if tr.id in protected else 1.0)
            dead = float(tr.P.trace()) >= limit or not np.isfinite(tr.x).all()
            if not tr.confirmed and tr.misses >= cfg.tentative_max_misses:
                dead = True
            if dead:
                self.stats.deletions += 1
            else:
                keep.append(tr)
        self.tracks = keep

    def _range(self, tr: TrackState) -> float:
        """The track's ground distance from the robot (m)."""
        return float(np.hypot(tr.x[0] - self.last_pose.x, tr.x[1] - self.last_pose.y))


def delete_limit(cfg: TrackerConfig, rho: float) -> float:
    """trace(P) at which a track at range rho (m) is deleted:

        delete_trace x max(1, rho / delete_ref_range_m)^2     (delete_ref_range_m = 0: delete_trace)

    The reference code's fixed 3 m^2 comes with a fixed pixel noise (R = 100 px^2); one pixel is
    a ground error growing as rho across and as rho^2 along the line of sight, so a fixed limit in
    m^2 deletes a person 12 m away right after each look (ankle v noise 10 px ~ 4 m of range)."""
    if cfg.delete_ref_range_m <= 0 or not np.isfinite(rho):
        return cfg.delete_trace
    return cfg.delete_trace * max(1.0, rho / cfg.delete_ref_range_m) ** 2
