"""FrameResults from the real pipeline on simulated detections (no model, no rendering)."""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from panotrack.pipeline.config import PanotrackConfig
from panotrack.pipeline.runner import TrackingPipeline
from panotrack.pipeline.scenes.observation_sim import simulate
from panotrack.pipeline.scenes.suite import get_scene
from panotrack.pipeline.tracking.odometry import LiveOdometry
from panotrack.app.bench.tracker_sim import SimStrategy
from panotrack.pipeline.types import FrameResult


@lru_cache(maxsize=4)
def simulated_results(scene_name: str = "robot_turning", n: int = 120) -> tuple[FrameResult, ...]:
    """n frames of a suite scene through TrackingPipeline with the scene's odometry."""
    scene = get_scene(scene_name)
    frames = simulate(scene, seed=0, frames=range(n))
    odo = LiveOdometry()
    for f in frames:
        odo.push(f.t, *f.robot_pose)
    pipe = TrackingPipeline(PanotrackConfig(), strategy=SimStrategy(frames), odometry=odo)
    blank = np.zeros((scene.height, scene.width, 3), np.uint8)
    return tuple(pipe.process(blank, f.frame, f.t) for f in frames)
