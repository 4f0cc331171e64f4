"""Hand-made annotation and tracks files for the scorer tests."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.io.annotations import AnnotationSet, ImageInfo, PersonAnnotation, save_annotations

CAM = EquirectCamera(1920, 960)
NECK_H = 1.45


def person(frame: int, track_id: int, x: float, y: float, target: bool = False, exact: bool = True,
           cam: EquirectCamera = CAM, out_of_view: bool = False) -> PersonAnnotation:
    """An annotation whose neck and both ankles are the exact projections of a person at (x, y)."""
    nu, nv, au, av = (float(c) for c in cam.observe(x, y, NECK_H))
    kp = np.array([[nu, nv, 2], [au, av, 2], [au, av, 2]], dtype=float)
    return PersonAnnotation(frame, track_id, kp, is_target=target, out_of_view=out_of_view,
                            position=(x, y) if exact else None, neck_height=NECK_H if exact else None)


def write_annotations(path: Path, people: list[PersonAnnotation], frames, target: int | None = 1,
                      size=(1920, 960)) -> Path:
    ann = AnnotationSet(video="case.mp4", images={f: ImageInfo(f, size[0], size[1], f / 10) for f in frames},
                        annotations=people, target_track_id=target)
    return save_annotations(path, ann)


def track(tid: int, x: float, y: float, target: bool = False, confirmed: bool = True) -> dict:
    return {"id": tid, "confirmed": confirmed, "is_target": target, "x": x, "y": y, "height": NECK_H,
            "vx": 0.0, "vy": 0.0, "neck": None, "ankle": None, "box": None, "keypoints": None}


def frame_line(frame: int, tracks: list[dict], size=(1920, 960), strategy: str = "roi") -> dict:
    tid = next((t["id"] for t in tracks if t["is_target"]), None)
    return {"frame": frame, "t": frame / 10, "image_size": list(size), "strategy": strategy,
            "target_id": tid, "tracks": tracks, "timing_ms": {"total": 10.0}}


def write_tracks(path: Path, lines: list[dict]) -> Path:
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    return path
