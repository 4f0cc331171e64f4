"""The one place the per-frame pipeline is composed (the server, the bench and `panotrack track`
call it):

    frame --strategy.detect--> detections --ego-motion--> robot pose --tracker--> tracks
          --target / re-id--> target id --strategy.set_target--> (ROI crop of the next frame)

`TrackingPipeline.process(frame, index, t)` returns the FrameResult of the tracks JSONL contract
(DESIGN.md): positions in the robot frame at that instant, velocities in the robot's axes; the
ground-frame position, the robot pose and the target's confidence ride in `extra`, and each
track's position covariance in the robot's axes as `cov` [[σxx, σxy], [σxy, σyy]] (m²):
C_robot = Rᵀ C_ground R with R the robot's yaw. `timing_ms` holds the detection sub-stages (as
the strategy reports them) plus egomotion, track, reid, total.

`hand_over(track_id)` gives the target to another track (an operator's choice) before the next
frame, which then carries `target_handover` {"from", "to"}; `snapshot()` / `restore()` copy the
whole state between frames (the pose model is shared, never copied), so a session can go back
and track again from an earlier frame.
"""
from __future__ import annotations

import copy
import time
import typing
from dataclasses import dataclass, replace

import numpy as np

from .camera import EquirectCamera
from .config import CameraConfig, EgomotionConfig, EgomotionMode, PanotrackConfig, apply_params
from .errors import InputError
from .tracking.egomotion import VisualYawEstimator, band_signal
from .tracking.ground_frame import IDENTITY, Pose2D, rotate_to_robot, world_to_robot
from .tracking.odometry import OdometrySource
from .tracking.target import TargetManager, TargetStatus
from .tracking.tracker import Tracker, TrackState
from .types import DetectionResult, FrameResult, TrackOutput
from .wrap import circular_mean_u


@dataclass
class PreparedFrame:
    """`TrackingPipeline.prepare_frame`'s result: what it was made for (frame shape, ego-motion
    settings, strategy object) and what it holds (the band, the strategy's inputs)."""

    shape: tuple
    egomotion: EgomotionConfig
    band: np.ndarray | None
    strategy: object
    inputs: dict


class TrackingPipeline:
    """Stateful per-video pipeline. `strategy` is a name ("full", "tiles", "roi") or an object with
    `detect(frame, camera) -> DetectionResult` and `set_target(pixel)` (e.g. a simulator); ROI also
    gets the target's predicted neck-to-ankle length (its crop's zoom) and, through
    `set_bystanders`, everyone else's predicted position (its looks).

    With ROI, frames before the target is chosen go through `TargetConfig.roi_bootstrap` (TILES by
    default) so that the target is chosen among everyone in view, not only the people the
    downscaled frame can see. `reconfigure` changes the strategy or any tunable value between
    frames and keeps the tracks."""

    def __init__(self, config: PanotrackConfig | None = None, estimator=None, strategy_name: str = "tiles",
                 camera_config: CameraConfig | None = None, odometry: OdometrySource | None = None, *,
                 strategy=None, model_path=None, egomotion: str | None = None):
        self.config = config or PanotrackConfig()
        if camera_config is not None:
            self.config = replace(self.config, camera=camera_config)
        self.model_path = model_path
        self.estimator = estimator
        strategy = strategy if strategy is not None else strategy_name
        if isinstance(strategy, str):
            self._build_strategy(strategy)
        else:
            self.strategy = strategy
            self.strategy_name = getattr(strategy, "name", "custom")
            self.bootstrap = None
        self.odometry = odometry
        mode = egomotion or self.config.egomotion.mode
        if mode not in typing.get_args(EgomotionMode):
            raise InputError(f"egomotion mode must be 'visual' or 'none', not {mode!r}")
        self.egomotion_mode = "odometry" if odometry is not None else mode
        self.camera: EquirectCamera | None = None
        self.tracker: Tracker | None = None
        self.target: TargetManager | None = None
        self.yaw: VisualYawEstimator | None = None
        self.pose: Pose2D = IDENTITY
        self.frames = 0
        self.odometry_misses = 0
        self._last_boxes: list = []
        self._protected: set[int] = set()  # the target's track: the tracker keeps it longer while unseen
        self._handover: dict | None = None  # the hand-over the next frame reports
        self._seen: dict[int, np.ndarray] = {}  # track id -> its projection at this frame's pose
        self._budget = None  # looks.LookBudget while detector.roi_budget_ms > 0
        # Called once per frame as soon as the model is done with it (run_video's reader thread
        # then decodes the next frame beside the tracking, not beside the model); None: nobody asks.
        self.model_done: typing.Callable[[], None] | None = None

    def prepare(self) -> None:
        """Compile the model for every input the strategy (and ROI's bootstrap) will use, before
        the first frame rather than on it (PoseEstimator.prepare)."""
        for strat in (self.strategy, self.bootstrap):
            if strat is not None and self.estimator is not None and hasattr(strat, "model_inputs"):
                self.estimator.prepare(strat.model_inputs())

    def _build_strategy(self, name: str) -> None:
        """The named strategy on the shared estimator, and ROI's bootstrap strategy."""
        from .detection.pose import PoseEstimator
        from .detection.strategies import make_strategy

        if self.estimator is None:
            self.estimator = PoseEstimator(self.model_path, self.config.detector)
        detector = self.config.detector
        self.strategy = make_strategy(name, self.estimator, detector)
        self.strategy_name = name
        boot = self.config.target.roi_bootstrap
        self.bootstrap = make_strategy(boot, self.estimator, detector) if name == "roi" and boot and boot != "roi" else None

    def reconfigure(self, strategy: str | None = None, **params) -> None:
        """Between frames: another strategy and/or new config values by name (`apply_params`),
        keeping the tracks and the target. A new detector config gets a new estimator; a new
        strategy (or detector config) gets new strategy objects, ROI's bootstrap included, and ROI's
        crop stays where it was; the tracker and the target manager take their new sections."""
        new = apply_params(self.config, params)
        detector_changed = new.detector != self.config.detector
        rebuild = (strategy is not None and strategy != self.strategy_name) or (
            self.estimator is not None and (detector_changed or new.target.roi_bootstrap != self.config.target.roi_bootstrap))
        if detector_changed and self.estimator is not None:
            from .detection.pose import PoseEstimator

            self.estimator = PoseEstimator(self.model_path, new.detector)
        self.config = new
        if rebuild:
            crop_at = getattr(self.strategy, "target", None)
            self._build_strategy(strategy or self.strategy_name)
            if crop_at is not None:
                self.strategy.set_target(crop_at)
        if self.tracker is not None:
            self.tracker.reconfigure(new.tracker)
        if self.target is not None:
            self.target.reconfigure(new.target)

    def hand_over(self, track_id: int | None) -> None:
        """The target is `track_id` from the next frame on (None: released; see
        tracking/target.py); InputError when no frame was tracked yet or that track is gone."""
        if self.target is None:
            raise InputError("no frame has been tracked yet: nobody to hand the target to")
        if track_id is not None and track_id not in {t.id for t in self.tracker.tracks}:
            raise InputError(f"track_id: {track_id} is not tracked (any more)")
        old = self.target.target_id
        self.target.hand_over(track_id)
        self._protected = {track_id} if track_id is not None else set()
        self._handover = {"from": old, "to": track_id}

    def snapshot(self) -> "TrackingPipeline":
        """A copy of the whole state between frames; the pose model (and odometry) are shared."""
        return copy.deepcopy(self, memo={id(self.estimator): self.estimator, id(self.odometry): self.odometry,
                                         id(self.model_done): self.model_done})

    def restore(self, snap: "TrackingPipeline") -> None:
        """Continue from a snapshot's state (the snapshot stays usable for another restore)."""
        self.__dict__.update(snap.snapshot().__dict__)

    # ------------------------------------------------------------------------------------------
    def _setup(self, width: int, height: int) -> None:
        cam = EquirectCamera.for_frame(width, height, self.config.camera)
        if self.camera is not None and (cam.width, cam.height) != (self.camera.width, self.camera.height):
            raise InputError(f"frame size changed from {self.camera.width}x{self.camera.height} to {width}x{height} mid-video")
        if self.camera is None:
            self.camera = cam
            self.tracker = Tracker(cam, self.config.tracker)
            self.target = TargetManager(cam, self.config.target)
            if self.egomotion_mode == "visual":
                self.yaw = VisualYawEstimator(self.config.egomotion)

    def prepare_frame(self, image: np.ndarray) -> "PreparedFrame":
        """What `process` will need of this frame alone, computed ahead: the ego-motion band and
        the strategy's frame-only model inputs (Strategy.prepare_frame). The pipelined frame loop
        calls it on its reader thread, beside the tracking of the frame before; `process` with it
        gives the same result as without it. It reads no state that `process` changes, except
        (as a hint only) whether ROI is still bootstrapping."""
        band, ego = None, self._egomotion_config()
        if self.egomotion_mode == "visual":
            band = band_signal(image, ego)
        booting = self.bootstrap is not None and (self.target is None or self.target.target_id is None)
        strat = self.bootstrap if booting else self.strategy
        inputs = strat.prepare_frame(image) if hasattr(strat, "prepare_frame") else {}
        return PreparedFrame(image.shape, ego, band, strat, inputs)

    def _egomotion_config(self):
        """The settings the yaw estimator runs with (it keeps those it was made with)."""
        return self.yaw.config if self.yaw is not None else self.config.egomotion

    def _robot_pose(self, frame: np.ndarray, t: float, boxes, band=None) -> Pose2D:
        if self.odometry is not None:
            pose = self.odometry.pose_at(t)
            if pose is None:
                self.odometry_misses += 1
                return self.pose
            return pose
        if self.yaw is not None:
            return self.yaw.update(frame, boxes, band=band)
        return IDENTITY

    def process(self, frame: np.ndarray, index: int, t: float, prepared: "PreparedFrame | None" = None) -> FrameResult:
        """One frame (module docstring); `prepared`: this frame's `prepare_frame`, used where it
        still fits (the same frame shape, strategy and ego-motion settings), else recomputed."""
        t_start = time.perf_counter()
        if not isinstance(frame, np.ndarray) or frame.ndim < 2:
            raise InputError(f"frame {index}: not an image array")
        self._setup(frame.shape[1], frame.shape[0])
        booting = self.bootstrap is not None and self.target.target_id is None
        strat = self.bootstrap if booting else self.strategy
        if prepared is not None and prepared.shape != frame.shape:
            prepared = None
        if prepared is not None and prepared.strategy is strat and prepared.inputs:
            det: DetectionResult = strat.detect(frame, self.camera, prepared.inputs)
        else:
            det = strat.detect(frame, self.camera)
        if self.model_done is not None:
            self.model_done()
        timing = {f"detect_{k}" if not k.startswith("detect") else k: float(v) for k, v in det.timing_ms.items()}
        timing["detect"] = (time.perf_counter() - t_start) * 1e3

        t0 = time.perf_counter()
        # people move; mask where they are now and where the tracks were
        boxes = [d.box for d in det.detections] + self._last_boxes
        band = prepared.band if prepared is not None and prepared.egomotion == self._egomotion_config() else None
        self.pose = self._robot_pose(frame, t, boxes, band)
        t1 = time.perf_counter()
        looked = None
        if det.full_reach_px is not None:
            # ROI looked at the whole frame only at 640x320: a far person outside its crops was
            # not looked at, and is predicted on, not missed
            from .detection.looks import looked_at

            W, reach, regions = self.camera.width, det.full_reach_px, list(det.regions)
            looked = lambda z: looked_at(z, regions, W, reach)  # noqa: E731
        tracks = self.tracker.step(det.detections, t, self.pose, protected=self._protected, looked=looked)
        t2 = time.perf_counter()
        status = self.target.update(tracks, frame, self.pose, t)
        self._protected = {status.target_id} if status.target_id is not None else set()
        t3 = time.perf_counter()
        # each track seen from the robot's pose once: the ROI steering and the outputs share it
        self._seen = dict(zip([tr.id for tr in tracks], self.tracker.project_all(tracks, self.pose)))
        pixel = self._target_pixel(tracks, status)
        if pixel is not None:
            # steer ROI to the re-identified target; with no target yet, the strategy keeps its own
            # choice (ROI: the first person detected, followed frame to frame)
            centre, extent = pixel
            if hasattr(self.strategy, "target_extent"):  # ROI sizes its crop by the target's length
                self.strategy.set_target(centre, extent)
            else:
                self.strategy.set_target(centre)
        if hasattr(self.strategy, "set_bystanders"):
            self.strategy.set_bystanders(self._bystanders(tracks, status))
        outputs = self._outputs(tracks, status)
        self._last_boxes = [o.box for o in outputs if o.box is not None]
        timing.update(egomotion=(t1 - t0) * 1e3, track=(t2 - t1) * 1e3, reid=(t3 - t2) * 1e3)
        timing["total"] = (time.perf_counter() - t_start) * 1e3
        self._budget_step(det, timing["total"])
        self.frames += 1
        extra = {"robot_pose": self.pose.to_list(), "bootstrap": bool(booting), **{k: v for k, v in status.to_json().items() if k != "target_id"}}
        if self._handover is not None:
            extra["target_handover"], self._handover = self._handover, None
        return FrameResult(
            frame=index, t=t, image_size=(self.camera.width, self.camera.height), strategy=self.strategy_name,
            target_id=status.target_id, tracks=outputs, timing_ms=timing, detections=det.detections,
            regions=list(det.regions), extra=extra,
        )

    # ------------------------------------------------------------------------------------------
    def _target_pixel(self, tracks: list[TrackState], status: TargetStatus):
        """(body centre of the target (between its neck and ankles), its neck-to-ankle length in
        px) for the ROI crop, or None."""
        if status.target_id is None:
            return None
        tr = next((t for t in tracks if t.id == status.target_id), None)
        if tr is None:
            return None
        return self._centre_extent(tr)

    def _projection(self, tr: TrackState) -> np.ndarray:
        """[neck_u, neck_v, ankle_u, ankle_v] of the track at the current pose (this frame's, once)."""
        z = self._seen.get(tr.id)
        return z if z is not None else self.tracker.project(tr, self.pose)

    def _centre_extent(self, tr: TrackState):
        nu, nv, au, av = self._projection(tr)
        u = circular_mean_u([nu, au], self.camera.width) if self.camera.wraps else 0.5 * (nu + au)
        return (float(u), float(0.5 * (nv + av))), float(av - nv)

    def _bystanders(self, tracks: list[TrackState], status: TargetStatus) -> list:
        """Every track but the target's, where ROI's looks may find it next frame."""
        from .detection.looks import LookHint

        out = []
        for tr in tracks:
            if tr.id == status.target_id:
                continue
            centre, extent = self._centre_extent(tr)
            if all(np.isfinite(centre)) and np.isfinite(extent):
                out.append(LookHint(tr.id, centre, extent, tr.confirmed))
        return out

    def _budget_step(self, det: DetectionResult, frame_ms: float) -> None:
        """With detector.roi_budget_ms > 0: ROI's looks for the next frame (looks.LookBudget)."""
        budget = self.config.detector.roi_budget_ms
        if budget <= 0 or not hasattr(self.strategy, "looks"):
            self._budget = None
            return
        from .detection.looks import LookBudget

        cfg = self.config.detector
        if self._budget is None or self._budget.budget_ms != budget:
            self._budget = LookBudget(budget, cfg.roi_looks_max, cfg.roi_looks)
        if det.strategy != self.strategy_name:
            return  # a bootstrap frame: nothing measured of ROI's own crops
        looks = int(det.timing_ms.get("looks", 0))
        crops = looks + (1 if self.strategy.target is not None else 0)
        self.strategy.looks = self._budget.observe(frame_ms, looks, det.timing_ms.get("crops", 0.0), crops)

    def _outputs(self, tracks: list[TrackState], status: TargetStatus) -> list[TrackOutput]:
        """The frame's TrackOutputs: every track's robot-frame position and velocity in one array
        computation (the same numbers as TrackState.robot_position / robot_velocity), the robot's
        rotation computed once."""
        if not tracks:
            return []
        X = np.array([tr.x for tr in tracks])
        xr, yr = world_to_robot(self.pose, X[:, 0], X[:, 1])
        vx, vy = rotate_to_robot(self.pose, X[:, 2], X[:, 3])
        c, s_ = np.cos(self.pose.yaw), np.sin(self.pose.yaw)
        rot = np.array([[c, -s_], [s_, c]])  # robot axes -> ground axes
        return [self._output(tr, status, pos, vel, rot)
                for tr, pos, vel in zip(tracks, zip(xr.tolist(), yr.tolist()), zip(vx.tolist(), vy.tolist()))]

    def _output(self, tr: TrackState, status: TargetStatus, position, velocity, rot: np.ndarray) -> TrackOutput:
        """One track's TrackOutput from its robot-frame position and velocity and the rotation
        robot axes -> ground axes (`_outputs` computes them for the whole frame)."""
        x, y = position
        vx, vy = velocity
        nu, nv, au, av = self._projection(tr)
        det = tr.detection if tr.misses == 0 else None
        is_target = status.target_id is not None and tr.id == status.target_id
        cov = rot.T @ tr.P[:2, :2] @ rot
        extra = {
            "world": [round(float(tr.x[0]), 4), round(float(tr.x[1]), 4)],
            "pos_var": round(float(tr.P[0, 0] + tr.P[1, 1]), 5),
            "cov": [[round(float(cov[0, 0]), 5), round(float(cov[0, 1]), 5)], [round(float(cov[1, 0]), 5), round(float(cov[1, 1]), 5)]],
            "misses": int(tr.misses),
            "age": int(tr.age),
        }
        if is_target:
            extra["target_confidence"] = round(float(status.confidence), 4)
        return TrackOutput(
            id=tr.id, confirmed=tr.confirmed, is_target=is_target, x=x, y=y, height=float(tr.x[4]), vx=vx, vy=vy,
            neck=(float(nu), float(nv)), ankle=(float(au), float(av)),
            box=None if det is None else det.box, keypoints=None if det is None else det.keypoints, extra=extra,
        )

    # ------------------------------------------------------------------------------------------
    def summary(self) -> dict:
        """Counters for the --json summary of `panotrack track`."""
        out = {
            "frames": self.frames,
            "tracks_created": self.tracker.stats.births if self.tracker else 0,
            "target_id_changes": self.target.changes if self.target else 0,
            "target_reid_refusals": self.target.reid_refusals if self.target else 0,
            "tracker": self.tracker.stats.to_json() if self.tracker else {},
            "egomotion": self.egomotion_mode,
        }
        if self.yaw is not None:
            out["visual_yaw"] = self.yaw.stats()
        if self.odometry is not None:
            out["odometry_skipped_rows"] = getattr(self.odometry, "skipped_rows", 0)
            out["odometry_out_of_range"] = self.odometry_misses
        return out
