"""The check frames of `--backend auto` (pipeline/detection/backend_choice.py): rendered scenes of
the suite with people near, far, in a crowd and on the seam, so that the accuracy check sees the
cases the strategies exist for. Rendered here because pipeline/detection never imports the scenes.
"""
from __future__ import annotations

import numpy as np

# (scene, frame): five people around the robot; people crossing the seam; a far target with a
# near bystander; the default indoor scene
CHECK_FRAMES = (("crowd_five", 30), ("seam_crossings", 60), ("far_target", 90), ("indoor_demo", 120))


def rendered(frames) -> list[np.ndarray]:
    """The panoramas of (scene, frame) pairs (a frame past a scene's end: its last one)."""
    from panotrack.pipeline.scenes.render import SceneRenderer
    from panotrack.pipeline.scenes.suite import get_scene

    out, renderers = [], {}
    for name, frame in frames:
        if name not in renderers:
            renderers[name] = SceneRenderer(get_scene(name))
        r = renderers[name]
        out.append(r.render(min(frame, r.scene.n_frames - 1))[0])
    return out


def check_frames() -> list[np.ndarray]:
    return rendered(CHECK_FRAMES)


# int8 calibration (pipeline/detection/quantise.py): other frames than the check frames, so the
# accuracy check judges the quantised model on frames it was not calibrated on. Indoor and
# outdoor, near and far, a crowd, the seam, a driving robot; two moments of each scene.
CALIBRATION_SCENES = ("crowd_five", "seam_crossings", "far_target", "indoor_demo", "hall_far", "plaza_far",
                      "robot_driving", "occlusion_pass")
CALIBRATION_MOMENTS = (15, 150)


def calibration_frames() -> list[np.ndarray]:
    return rendered([(name, frame) for name in CALIBRATION_SCENES for frame in CALIBRATION_MOMENTS])
