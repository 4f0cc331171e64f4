"""The MPLT-style baseline (Yang et al.), as the paper ran it, for a side-by-side comparison.

Per frame:
1. the panorama is split into four non-overlapping 90° pinhole views (perspective.py; 480×960
   each from 1920×960, cv2.remap with BORDER_WRAP on precomputed maps);
2. the same pose model as the main pipeline runs on the four views in one batch, at the views'
   own resolution;
3. each person's ground position comes from the box centre and a constant person height through
   the pinhole model (perspective.person_from_box; the paper: "MPLT just uses the center of the
   detection ... assuming the height of a person is almost constant");
4. a linear constant-velocity Kalman filter per person, associated by motion + colour-histogram
   cost with the Hungarian algorithm (kalman_tracker.py);
5. the target is the first person confirmed; when its track dies, the first confirmed track
   whose appearance is within `reid_max_distance` of the target's becomes the target.

`process(frame, index, t)` returns the same FrameResult as the main pipeline (strategy "mplt"),
with keypoints, neck, ankle and box mapped back into panorama pixels.
"""
from __future__ import annotations

import time

import numpy as np

from ..camera import EquirectCamera
from ..config import CameraConfig, DetectorConfig, MPLTConfig
from ..detection.pose import PoseEstimator, check_image
from ..types import KP, FrameResult, TrackOutput
from ..wrap import circular_mean_u, du_wrap
from .kalman_tracker import GroundDetection, KalmanTracker, appearance_histogram, bhattacharyya
from .perspective import PanoramaSplitter, person_from_box

STRATEGY = "mplt"
# The neck sits at about 0.85 of the stature (anthropometric tables); MPLT has no neck height of
# its own, so the output's `height` follows from its constant person height.
NECK_FRACTION = 0.85


def _round32(n: int) -> int:
    return max(32, int(np.ceil(n / 32.0)) * 32)


class MPLTBaseline:
    def __init__(
        self,
        estimator: PoseEstimator | None = None,
        camera: CameraConfig = CameraConfig(),
        config: MPLTConfig = MPLTConfig(),
        detector: DetectorConfig = DetectorConfig(),
        model_path=None,
    ):
        self.estimator = estimator or PoseEstimator(model_path, detector)
        self.camera_config = camera
        self.config = config
        self.detector = detector
        self.tracker = KalmanTracker(config)
        self.splitter: PanoramaSplitter | None = None
        self.target_id: int | None = None
        self.target_hist: np.ndarray | None = None
        self._last_t: float | None = None

    def _setup(self, width: int, height: int) -> PanoramaSplitter:
        if self.splitter is None or (self.splitter.camera.width, self.splitter.camera.height) != (width, height):
            self.splitter = PanoramaSplitter(EquirectCamera.for_frame(width, height, self.camera_config), self.config.views)
        return self.splitter

    def detect(self, frame: np.ndarray, timing: dict[str, float]) -> list[GroundDetection]:
        """Views -> pose model -> pinhole ground positions, with panorama pixels for the output."""
        sp = self._setup(frame.shape[1], frame.shape[0])
        t0 = time.perf_counter()
        views = sp.split(frame)
        timing["remap"] = (time.perf_counter() - t0) * 1000.0
        v = sp.views[0]
        size = self.config.model_input or (_round32(v.width), _round32(v.height))
        skeletons = self.estimator.infer(views, size, timing, source=[f"view{k}" for k in range(len(views))])
        dets = []
        for k, (img, people) in enumerate(zip(views, skeletons)):
            for s in people:
                x, y = person_from_box(sp.views[k], s.box, self.config.person_height_m)
                if not (np.isfinite(x) and np.isfinite(y)):
                    continue
                hist = appearance_histogram(img, s.box, self.config.hist_bins)
                dets.append(GroundDetection(x, y, hist, self._panorama_pixels(sp, k, s)))
        return dets

    def _panorama_pixels(self, sp: PanoramaSplitter, k: int, s) -> dict:
        W = sp.camera.width
        ku, kv = sp.to_panorama(k, s.keypoints[:, 0], s.keypoints[:, 1])
        kp = np.stack([ku, kv, s.keypoints[:, 2]], axis=1)
        u0, v0, u1, v1 = s.box
        cu = np.array([u0, (u0 + u1) / 2, u1, u0, u1, u0, (u0 + u1) / 2, u1])
        cv = np.array([v0, v0, v0, (v0 + v1) / 2, (v0 + v1) / 2, v1, v1, v1])
        bu, bv = sp.to_panorama(k, cu, cv)
        centre = circular_mean_u(bu, W)
        du = du_wrap(bu, centre, W)
        lo = float(np.mod(centre + du.min(), W))
        box = (lo, float(bv.min()), lo + float(du.max() - du.min()), float(bv.max()))
        thr = self.detector.keypoint_threshold

        def mid(a: int, b: int):
            if kp[a, 2] < thr or kp[b, 2] < thr:
                return None
            return (circular_mean_u([kp[a, 0], kp[b, 0]], W), float((kp[a, 1] + kp[b, 1]) / 2))

        return {"keypoints": kp, "box": box, "neck": mid(KP["left_shoulder"], KP["right_shoulder"]),
                "ankle": mid(KP["left_ankle"], KP["right_ankle"])}

    def _choose_target(self, tracks) -> None:
        live = {t.id: t for t in tracks}
        if self.target_id in live:
            return
        self.target_id = None
        confirmed = [t for t in tracks if t.confirmed]
        if not confirmed:
            return
        if self.target_hist is None:  # the first person detected
            self.target_id = min(t.id for t in confirmed)
        else:
            best = min(confirmed, key=lambda t: bhattacharyya(t.hist, self.target_hist))
            if bhattacharyya(best.hist, self.target_hist) <= self.config.reid_max_distance:
                self.target_id = best.id

    def process(self, frame: np.ndarray, index: int, t: float) -> FrameResult:
        check_image(frame, f"frame {index}")
        t_start = time.perf_counter()
        timing: dict[str, float] = {}
        dets = self.detect(frame, timing)
        t1 = time.perf_counter()
        dt = 1.0 / 30.0 if self._last_t is None or t <= self._last_t else t - self._last_t
        self._last_t = t
        tracks = self.tracker.update(dets, dt)
        self._choose_target(tracks)
        if self.target_id is not None:
            self.target_hist = next(tr.hist for tr in tracks if tr.id == self.target_id).copy()
        outs = []
        for tr in tracks:
            x, y = tr.xy
            vx, vy = tr.velocity
            px = tr.last.extra if tr.last is not None else {}
            outs.append(TrackOutput(
                id=tr.id, confirmed=tr.confirmed, is_target=tr.id == self.target_id, x=x, y=y,
                height=NECK_FRACTION * self.config.person_height_m, vx=vx, vy=vy, neck=px.get("neck"), ankle=px.get("ankle"),
                box=px.get("box"), keypoints=px.get("keypoints"),
            ))
        t2 = time.perf_counter()
        timing["tracking"] = (t2 - t1) * 1000.0
        timing["total"] = (t2 - t_start) * 1000.0
        return FrameResult(index, t, (frame.shape[1], frame.shape[0]), STRATEGY, self.target_id, outs, timing)
