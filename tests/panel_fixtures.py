"""Shared set-up for the annotation panel's tests: a tiny video, the app, a tracks file.

The video is synthetic (cv2.VideoWriter): a textured background with the frame number, so a
decoded frame can be told apart from its neighbours. The tracks file holds one target walking
away from the camera, its pixels from the camera model, so prefill and score have known answers.
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from panotrack.pipeline.camera import EquirectCamera

W, H, FRAMES, FPS = 640, 320, 30, 10.0
NECK_HEIGHT = 1.4


def make_video(path: Path, width: int = W, height: int = H, frames: int = FRAMES, fps: float = FPS) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    assert w.isOpened(), "cv2.VideoWriter cannot write mp4v here"
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.stack([(xx * 255 // width), (yy * 255 // height), ((xx // 40 + yy // 40) % 2) * 90 + 60], axis=-1).astype(np.uint8)
    for i in range(frames):
        f = base.copy()
        cv2.putText(f, f"{i}", (20 + 5 * i, 60), cv2.FONT_HERSHEY_SIMPLEX, 1.5, (255, 255, 255), 3)
        w.write(f)
    w.release()
    return path


def target_position(frame: int) -> tuple[float, float]:
    """The tracked target walks away along +x, slightly to the left."""
    return 2.0 + 0.05 * frame, 0.5


def target_pixels(frame: int, width: int = W, height: int = H):
    cam = EquirectCamera(width, height)
    x, y = target_position(frame)
    nu, nv, au, av = (float(c) for c in cam.observe(x, y, NECK_HEIGHT))
    return (nu, nv), (au, av)


def track_line(frame: int, width: int = W, height: int = H, with_target: bool = True) -> dict:
    tracks = []
    if with_target:
        (nu, nv), (au, av) = target_pixels(frame, width, height)
        x, y = target_position(frame)
        kps = [[0.0, 0.0, 0.0] for _ in range(17)]
        kps[5], kps[6] = [nu + 6, nv, 0.9], [nu - 6, nv, 0.9]  # shoulders
        kps[15], kps[16] = [au + 4, av, 0.9], [au - 4, av, 0.9]  # ankles
        tracks.append({
            "id": 7, "confirmed": True, "is_target": True, "x": x, "y": y, "height": NECK_HEIGHT,
            "vx": 0.5, "vy": 0.0, "neck": [nu, nv], "ankle": [au, av], "box": [au - 20, nv - 20, au + 20, av + 5], "keypoints": kps,
        })
    return {"frame": frame, "t": frame / FPS, "image_size": [width, height], "strategy": "tiles",
            "target_id": 7 if with_target else None, "tracks": tracks, "timing_ms": {"total": 10.0}}


def write_tracks(path: Path, frames, lost=()) -> Path:
    """Tracks JSONL with the target in every frame of `frames` except those in `lost`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        for f in frames:
            fh.write(json.dumps(track_line(f, with_target=f not in lost)) + "\n")
    return path


def settings_for(tmp: Path, **kw):
    from panotrack.app.server.settings import Settings

    data = tmp / "data"
    data.mkdir(parents=True, exist_ok=True)
    return Settings(data_dirs=(data,), annotations_dir=tmp / "annotations", enable_viser=False, open_default_session=False, **kw)


def doc_with(annotations: list[dict], frames: list[int] | None = None, version: int = 0, width: int = W, height: int = H, **extra) -> dict:
    frames = sorted({a["image_id"] for a in annotations} | set(frames or []))
    d = {"version": version, "images": [{"id": f, "width": width, "height": height} for f in frames], "annotations": annotations}
    d.update(extra)
    return d


def person(frame: int, track: int = 1, kp=(320, 100, 2, 316, 250, 2, 324, 250, 2), **kw) -> dict:
    return {"image_id": frame, "track_id": track, "keypoints": list(kp), **kw}
