"""Writing a rendered scene: DIR/NAME.mp4, DIR/NAME.json (ground truth), DIR/NAME.odometry.csv.

The mp4 is written under a temporary name and renamed when complete (atomic.AtomicOutput): a
crash or Ctrl-C never leaves a half-written video under the final name. The annotation file
(pipeline.io.annotations) has every frame and every person: neck, left ankle, right ankle pixels
(visibility 2, or 1 when the person is mostly hidden behind a nearer one), the exact `position`
and `neck_height`, and the target marked by `is_target` and `target_track_id`.
"""
from __future__ import annotations

import io
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from ..config import CameraConfig
from ..errors import InputError, PanotrackError
from ..io.annotations import OCCLUDED, VISIBLE, AnnotationSet, ImageInfo, PersonAnnotation, save_annotations
from ..io.atomic import AtomicOutput, atomic_write_text
from .script import PersonTruth, Scene

FOURCC = "mp4v"
RENDER_VERSION = 4  # bump when the rendering changes: cached scenes (cache.py) are rendered again (4: cut-out joints located on the cut-out, people.CACHE_VERSION 5)


@dataclass
class RenderResult:
    video: Path
    annotations: Path
    odometry: Path | None
    frames: int
    seconds: float
    timing_ms: dict[str, float] = field(default_factory=dict)  # mean per frame, per stage
    setup_s: float = 0.0  # environment, textures, cut-outs (built once per render)

    def to_json(self) -> dict:
        return {
            "video": str(self.video),
            "annotations": str(self.annotations),
            "odometry": None if self.odometry is None else str(self.odometry),
            "frames": self.frames,
            "render_s": round(self.seconds, 3),
            "setup_s": round(self.setup_s, 3),
            "ms_per_frame": {k: round(v, 2) for k, v in self.timing_ms.items()},
        }


def check_output_dir(out_dir: str | os.PathLike) -> Path:
    """Create the folder if needed and prove it writable; InputError naming it otherwise."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"output folder {out} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".panotrack-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise InputError(f"output folder {out} is not writable ({exc.strerror or exc})") from None
    return out


def annotation_set(scene: Scene, video_name: str, truths: list[list[PersonTruth]]) -> AnnotationSet:
    """The scene's ground truth in the project's annotation format."""
    cam = CameraConfig(height_m=scene.camera_height_m, ankle_height_m=scene.ankle_height_m)
    images = {i: ImageInfo(i, scene.width, scene.height, scene.time_of(i)) for i in range(len(truths))}
    anns = []
    for i, frame in enumerate(truths):
        for p in frame:
            vis = VISIBLE if p.visible else OCCLUDED
            kp = np.array([[*p.neck_px, vis], [*p.left_ankle_px, vis], [*p.right_ankle_px, vis]], dtype=float)
            anns.append(
                PersonAnnotation(
                    image_id=i,
                    track_id=p.id,
                    keypoints=kp,
                    is_target=p.is_target,
                    keyframe=True,
                    id=len(anns) + 1,
                    position=(p.x, p.y),
                    neck_height=p.neck_height,
                    extra={"occluded": round(p.occluded, 3), "world": [round(p.world_x, 4), round(p.world_y, 4)]}
                    | ({"view": p.view, "facing": p.facing} if p.view != "front" else {})
                    | ({"posture": p.posture} if p.posture != "standing" else {}),
                )
            )
    return AnnotationSet(
        video=video_name,
        camera=cam,
        images=images,
        annotations=anns,
        target_track_id=scene.target_id,
        extra={
            "scene": {
                "name": scene.name,
                "description": scene.description,
                "seed": scene.seed,
                "environment": scene.environment,
                "fps": scene.fps,
                "duration_s": scene.duration_s,
                "robot_moves": scene.robot.moves,
                "render_version": RENDER_VERSION,
                "people": [
                    {"track_id": p.id, "is_target": p.is_target, "height_m": round(p.height_m, 4), "appearance": p.appearance}
                    | ({"view": p.view} if p.view != "front" else {})
                    | ({"posture": p.posture} if p.posture != "standing" else {})
                    for p in scene.people
                ],
            }
        },
    )


def odometry_csv(scene: Scene) -> str:
    """t,x,y,yaw (s, m, m, rad) of the robot in the world, one line per frame."""
    buf = io.StringIO()
    buf.write("t,x,y,yaw\n")
    for i in range(scene.n_frames):
        x, y, yaw = scene.robot_pose_at(i)
        buf.write(f"{scene.time_of(i):.4f},{x:.6f},{y:.6f},{yaw:.6f}\n")
    return buf.getvalue()


def render_scene(
    scene: Scene,
    out_dir: str | os.PathLike,
    cache: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    cutouts=None,
) -> RenderResult:
    """Render every frame to DIR/NAME.mp4 and write the ground truth next to it."""
    from .render import SceneRenderer

    out = check_output_dir(out_dir)
    t_start = time.perf_counter()
    renderer = SceneRenderer(scene, cutouts=cutouts, cache=cache)
    t_setup = time.perf_counter() - t_start
    video = out / f"{scene.name}.mp4"
    totals = {"background": 0.0, "people": 0.0, "encode": 0.0}
    truths: list[list[PersonTruth]] = []
    with AtomicOutput(video) as target:
        writer = cv2.VideoWriter(str(target.tmp), cv2.VideoWriter_fourcc(*FOURCC), float(scene.fps), (scene.width, scene.height))
        if not writer.isOpened():
            raise PanotrackError(f"OpenCV cannot open an {FOURCC} video writer for {target.tmp}")
        try:
            for i in range(scene.n_frames):
                t0 = time.perf_counter()
                truth = scene.truth_at(i)
                bg, depth = renderer.background.render(scene.robot_pose_at(i))
                img = bg.copy()
                t1 = time.perf_counter()
                renderer.people.draw_all(img, depth, [(renderer.prepared_for(p), p) for p in truth])
                t2 = time.perf_counter()
                writer.write(img)
                t3 = time.perf_counter()
                totals["background"] += t1 - t0
                totals["people"] += t2 - t1
                totals["encode"] += t3 - t2
                truths.append(truth)
                if progress is not None:
                    progress(i + 1, scene.n_frames)
        finally:
            writer.release()
        if not target.tmp.is_file() or target.tmp.stat().st_size == 0:
            raise PanotrackError(f"OpenCV wrote no video to {target.tmp}")
        target.commit()
    ann_path = save_annotations(out / f"{scene.name}.json", annotation_set(scene, video.name, truths))
    odo = None
    if scene.robot.moves:
        odo = atomic_write_text(out / f"{scene.name}.odometry.csv", odometry_csv(scene))
    seconds = time.perf_counter() - t_start
    n = scene.n_frames
    timing = {k: 1000.0 * v / n for k, v in totals.items()}
    timing["total"] = 1000.0 * seconds / n
    return RenderResult(video, ann_path, odo, n, seconds, timing, t_setup)
