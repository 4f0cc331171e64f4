"""Hand-made skeletons for merge / detection tests (no model)."""
from __future__ import annotations

import numpy as np

from panotrack.pipeline.types import KP, Skeleton


def skeleton(joints: dict[str, tuple[float, float]], source: str = "tile0", score: float = 0.9, box=None, width: float = 1920) -> Skeleton:
    """Joints given by name are seen (score 0.9); the others are unseen (score 0.01) at the first joint."""
    kp = np.zeros((17, 3))
    first = next(iter(joints.values()))
    kp[:, 0], kp[:, 1], kp[:, 2] = first[0], first[1], 0.01
    for name, (u, v) in joints.items():
        kp[KP[name]] = (u % width, v, 0.9)
    if box is None:
        us = np.array([p[0] for p in joints.values()])
        vs = np.array([p[1] for p in joints.values()])
        box = (float(us.min()) - 10, float(vs.min()) - 30, float(us.max()) + 10, float(vs.max()) + 10)
    return Skeleton(keypoints=kp, box=box, score=score, source=source)


def torso(cu: float, cv: float = 450, half_w: float = 15, source: str = "tile0", width: float = 1920, **extra) -> Skeleton:
    """A standing person with shoulders and hips around column cu (may wrap)."""
    joints = {
        "left_shoulder": (cu - half_w, cv),
        "right_shoulder": (cu + half_w, cv),
        "left_hip": (cu - half_w * 0.8, cv + 60),
        "right_hip": (cu + half_w * 0.8, cv + 60),
        "left_ankle": (cu - 8, cv + 180),
        "right_ankle": (cu + 8, cv + 180),
        "nose": (cu, cv - 25),
    }
    joints.update(extra)
    return skeleton(joints, source=source, width=width, box=(cu - 30, cv - 45, cu + 30, cv + 190))
