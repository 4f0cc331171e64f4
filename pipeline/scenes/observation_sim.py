"""Observation-level simulator: a scene's trajectories as noisy COCO-17 detections, no rendering.

Each visible person becomes one skeleton built from a 3D body: every joint is a point at a
height (a fraction of the stature, the neck at NECK_FRACTION) and a sideways offset l from the
body axis. Like the ground-truth ankles (script.py), a sideways joint sits on the circle of the
person's range rho at bearing theta - asin(l / rho) (l > 0 is the person's left, the camera's
right, since people face the camera), so the two shoulders' pixel midpoint is exactly the
projection of the neck (x, y, h_N) and the ankles' midpoint that of (x, y, k). Joints are projected
with the camera model, then:

- pixel noise: N(0, noise_px^2) on u and v of every joint (u taken modulo W);
- a person more than script.OCCLUDED_ABOVE hidden behind nearer people is not detected; any
  other is missed with probability p_miss;
- with probability p_ankles_hidden both ankles (and knees) get a low score (below the
  keypoint threshold): the detection has no ankle and no ground position;
- with probability p_false per frame one false positive: a person-shaped skeleton at a random
  bearing and range (2-8 m), lower confidence;
- the Detection fields come from pipeline.detection.describe, as for the real detector;
- the box spans the joints (plus margins) around the neck's column: a person on the seam is
  one detection whose box has u1 > W.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..camera import EquirectCamera
from ..config import DetectorConfig
from ..detection.describe import describe
from ..types import KP, Detection, Skeleton
from .script import NECK_FRACTION, PersonTruth, Scene, wrap_col

# (joint, height as a fraction of stature, sideways offset m; + = the person's left)
BODY_JOINTS = (
    ("nose", 0.935, 0.0),
    ("left_eye", 0.945, 0.03),
    ("right_eye", 0.945, -0.03),
    ("left_ear", 0.935, 0.07),
    ("right_ear", 0.935, -0.07),
    ("left_shoulder", NECK_FRACTION, 0.19),
    ("right_shoulder", NECK_FRACTION, -0.19),
    ("left_elbow", 0.63, 0.22),
    ("right_elbow", 0.63, -0.22),
    ("left_wrist", 0.485, 0.22),
    ("right_wrist", 0.485, -0.22),
    ("left_hip", 0.53, 0.10),
    ("right_hip", 0.53, -0.10),
    ("left_knee", 0.285, 0.10),
    ("right_knee", 0.285, -0.10),
    ("left_ankle", None, 0.10),  # None: at the ankle height k
    ("right_ankle", None, -0.10),
)
LOW_SCORE = 0.05  # a hidden joint's score: below any sensible keypoint threshold


@dataclass
class SimFrame:
    """One simulated frame: what a detector would report, and the exact truth."""

    frame: int
    t: float
    detections: list[Detection]
    truth: list[PersonTruth]
    robot_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world (x m, y m, yaw rad)
    false_positives: int = 0
    missed_ids: list[int] = field(default_factory=list)


_FRAC = np.array([np.nan if f is None else f for _, f, _ in BODY_JOINTS])
_SIDE = np.array([side for _, _, side in BODY_JOINTS])


def body_pixels(camera: EquirectCamera, x: float, y: float, stature: float) -> np.ndarray:
    """(17, 2) exact joint pixels of a person standing at (x, y) robot frame, facing the camera."""
    rho = max(math.hypot(x, y), 1e-6)
    theta = math.atan2(y, x)
    z = np.where(np.isnan(_FRAC), camera.ankle_height_m, _FRAC * stature)
    b = theta - np.arcsin(np.clip(_SIDE / rho, -1.0, 1.0))
    u, v = camera.project(rho * np.cos(b), rho * np.sin(b), z)
    return np.column_stack([u, v])


def _skeleton(px: np.ndarray, scores: np.ndarray, camera: EquirectCamera, score: float, rng, noise_px: float) -> Skeleton:
    W, H = camera.width, camera.height
    px = px + rng.normal(0.0, noise_px, size=px.shape) if noise_px > 0 else px.copy()
    # unwrap the columns around one joint so a seam-straddling body is contiguous for its box
    ref = px[KP["left_shoulder"], 0]
    du = np.mod(px[:, 0] - ref + W / 2.0, W) - W / 2.0
    cols = ref + du
    v = np.clip(px[:, 1], 0.0, H - 1e-6)
    tall = max(v.max() - v.min(), 4.0)
    u0, u1 = cols.min() - 0.12 * tall, cols.max() + 0.12 * tall
    v0, v1 = max(0.0, v.min() - 0.12 * tall), min(float(H), v.max() + 0.04 * tall)
    shift = math.floor(u0 / W) * W
    kp = np.column_stack([wrap_col(cols, W), v, scores])
    box = (float(u0 - shift), float(v0), float(u1 - shift), float(v1))
    return Skeleton(keypoints=kp, box=box, score=float(score), source="sim")


def simulate(
    scene: Scene,
    seed: int = 0,
    noise_px: float = 2.0,
    p_miss: float = 0.05,
    p_false: float = 0.02,
    p_ankles_hidden: float = 0.1,
    occlusion: bool = True,
    frames: range | None = None,
    keypoint_threshold: float = DetectorConfig().keypoint_threshold,
) -> list[SimFrame]:
    """Noisy detections for every frame of the scene (or `frames`); deterministic from `seed`."""
    rng = np.random.default_rng(seed)
    cam = scene.camera()
    out: list[SimFrame] = []
    for f in frames if frames is not None else range(scene.n_frames):
        truth = scene.truth_at(f)
        dets: list[Detection] = []
        missed: list[int] = []
        for p in truth:
            if (occlusion and not p.visible) or p.distance < 0.3 or rng.random() < p_miss:
                missed.append(p.id)
                continue
            scores = rng.uniform(0.7, 0.99, size=17)
            if rng.random() < p_ankles_hidden:
                for j in ("left_ankle", "right_ankle", "left_knee", "right_knee"):
                    scores[KP[j]] = LOW_SCORE
            # a seated person: the standing body scaled so its neck is at the seated neck height (the
            # joints' pixels, not the posture, are what the tracker sees)
            sk = _skeleton(body_pixels(cam, p.x, p.y, p.height_m if p.posture == "standing" else p.neck_height / NECK_FRACTION), scores, cam, rng.uniform(0.6, 0.95), rng, noise_px)
            dets.append(describe(sk, cam, keypoint_threshold))
        n_false = 0
        if rng.random() < p_false:
            b, r = rng.uniform(-math.pi, math.pi), rng.uniform(2.0, 8.0)
            px = body_pixels(cam, r * math.cos(b), r * math.sin(b), rng.uniform(1.5, 1.9))
            sk = _skeleton(px, rng.uniform(0.35, 0.8, size=17), cam, rng.uniform(0.3, 0.5), rng, noise_px * 2)
            dets.append(describe(sk, cam, keypoint_threshold))
            n_false = 1
        order = rng.permutation(len(dets))  # a detector's output order says nothing about identity
        out.append(
            SimFrame(
                frame=f,
                t=scene.time_of(f),
                detections=[dets[i] for i in order],
                truth=truth,
                robot_pose=scene.robot_pose_at(f),
                false_positives=n_false,
                missed_ids=missed,
            )
        )
    return out
