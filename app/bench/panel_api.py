"""The harness of `panotrack bench-panel`: how fast the annotation panel's API answers (docs/panel.md).

On a synthetic 1920x960 video in a temp folder, through the real app in-process (no network):
a frame as JPEG (next frame, random seek, cached), a save of a realistic document (the target
and two more people every 10 frames over N frames, plus the interpolated frames), and an
interpolation of that document, each as the median ms of `repeat` requests.
"""
from __future__ import annotations

import random
import statistics
import tempfile
import time
from pathlib import Path


def _video(path: Path, w: int, h: int, n: int) -> None:
    import cv2
    import numpy as np

    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (w, h))
    rng = np.random.default_rng(0)
    base = rng.integers(0, 255, (h // 8, w // 8, 3), dtype=np.uint8)
    base = cv2.resize(base, (w, h), interpolation=cv2.INTER_LINEAR)
    for i in range(n):
        f = np.roll(base, 4 * i, axis=1)
        cv2.putText(f, str(i), (40, 120), cv2.FONT_HERSHEY_SIMPLEX, 3, (255, 255, 255), 5)
        out.write(f)
    out.release()


def _ms(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return round(statistics.median(times), 2)


def bench_panel(width: int, height: int, frames: int, repeat: int) -> dict:
    """Median ms of each panel request on a synthetic width x height video of `frames` frames."""
    from fastapi.testclient import TestClient

    from panotrack.app.server.main import create_app
    from panotrack.app.server.settings import Settings

    W, H, N = width, height, frames
    rng = random.Random(1)
    with tempfile.TemporaryDirectory(prefix="panotrack-bench-panel-") as tmp:
        data = Path(tmp) / "data"
        data.mkdir()
        _video(data / "bench.mp4", W, H, N)
        settings = Settings(data_dirs=(data,), annotations_dir=Path(tmp) / "annotations", enable_viser=False, open_default_session=False)
        with TestClient(create_app(settings), base_url="http://127.0.0.1") as c:
            url = "/api/videos/bench.mp4/frames/{}.jpg"
            c.get(url.format(0))
            nxt = iter(range(1, N))
            seq = _ms(lambda: c.get(url.format(next(nxt))), min(repeat, N - 2))
            seek = _ms(lambda: c.get(url.format(rng.randrange(N))), repeat)
            cached = _ms(lambda: c.get(url.format(5)), repeat)
            size = len(c.get(url.format(5)).content)

            anns = []
            for f in range(0, N, 10):
                for t in (1, 2, 3):
                    u = (300 * t + 3 * f) % W
                    anns.append({"image_id": f, "track_id": t, "is_target": t == 1,
                                 "keypoints": [u, H * 0.4, 2, u - 8, H * 0.7, 2, u + 8, H * 0.7, 2]})
            doc = {"version": 0, "target_track_id": 1, "images": [{"id": f, "width": W, "height": H} for f in range(0, N, 10)], "annotations": anns}
            full = c.post("/api/annotations/bench.mp4/interpolate", json=doc).json()
            interp = _ms(lambda: c.post("/api/annotations/bench.mp4/interpolate", json=doc), repeat)
            state = {"v": 0}

            def save():
                body = dict(full, version=state["v"])
                body["annotations"][0]["keypoints"][0] = (state["v"] * 7) % W  # a real change each time
                r = c.put("/api/annotations/bench.mp4", json=body)
                state["v"] = r.json()["version"]

            put = _ms(save, repeat)
    return {
        "video": f"{W}x{H}, {N} frames (synthetic mp4v)",
        "frame_jpeg_next_ms": seq,
        "frame_jpeg_seek_ms": seek,
        "frame_jpeg_cached_ms": cached,
        "frame_jpeg_bytes": size,
        "document_annotations": len(full["annotations"]),
        "save_ms": put,
        "interpolate_ms": interp,
    }
