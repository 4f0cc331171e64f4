"""The check frames of `--backend auto` (pipeline/detection/backend_choice.py): rendered scenes of
the suite with people near, far, in a crowd and on the seam, so that the accuracy check sees the
cases the strategies exist for. Rendered here because pipeline/detection never imports the scenes.
"""
from __future__ import annotations

import numpy as np

# (scene, frame): five people around the robot; people crossing the seam; a far target with a
# near bystander; the default indoor scene
CHECK_FRAMES = (("crowd_five", 30), ("seam_crossings", 60), ("far_target", 90), ("indoor_demo", 120))


def check_frames() -> list[np.ndarray]:
    from pipeline.scenes.render import SceneRenderer
    from pipeline.scenes.suite import get_scene

    out = []
    for name, frame in CHECK_FRAMES:
        scene = get_scene(name)
        img, _ = SceneRenderer(scene).render(min(frame, scene.n_frames - 1))
        out.append(img)
    return out


# int8 calibration (pipeline/detection/quantise.py): other frames than the check frames, so the
# accuracy check judges the quantised model on frames it was not calibrated on. Indoor and
# outdoor, near and far, a crowd, the seam, a driving robot; two moments of each scene.
CALIBRATION_SCENES = ("crowd_five", "seam_crossings", "far_target", "indoor_demo", "hall_far", "plaza_far",
                      "robot_driving", "occlusion_pass")
CALIBRATION_MOMENTS = (15, 150)


def calibration_frames() -> list[np.ndarray]:
    from pipeline.scenes.render import SceneRenderer
    from pipeline.scenes.suite import get_scene

    out = []
    for name in CALIBRATION_SCENES:
        scene = get_scene(name)
        renderer = SceneRenderer(scene)
        for frame in CALIBRATION_MOMENTS:
            out.append(renderer.render(min(frame, scene.n_frames - 1))[0])
    return out
