"""Bag read/write costs against MP4 (docs/robot.md, "Measured"). Run under the CPU lock:

    flock /tmp/panotrack-cpu.lock .venv/bin/python -m app.bench.bag_io [--frames 150]

The same frames (the project's sample panorama, 1920x960, turning 6 px a frame) as an mp4v MP4
read by cv2.VideoCapture (VideoSource) and as JPEG CompressedImage messages in a rosbag2 MCAP,
a rosbag2 sqlite3 and a ROS 1 bag read by BagSource; ms per frame is the median of `--repeats`
full passes. Then BagWriter.write per frame on pipeline results (simulated detections, robot
turning) without and with /panotrack/image, and the output bag's size per minute at 30 fps.
With `--track STRATEGY`, frames/s of the whole pipeline (the real pose model) reading the MP4
and the MCAP bag, alternating, `--repeats` times each.
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "pipeline" / "io"))
from bags import T0_NS, BagBuilder, bag_path, jpeg  # noqa: E402  (the tests' bag writer)
from results import simulated_results  # noqa: E402

from pipeline.io.bag_source import BagSource  # noqa: E402
from pipeline.io.bag_writer import BagWriter  # noqa: E402
from pipeline.io.ros_messages import RosOutputOptions  # noqa: E402
from pipeline.scenes.photo_panoramas import default_sample  # noqa: E402
from pipeline.io.sources import open_source  # noqa: E402


def per_frame_ms(open_fn, repeats: int) -> float:
    runs = []
    for _ in range(repeats):
        src = open_fn()
        t0 = time.perf_counter()
        n = sum(1 for _ in src)
        runs.append((time.perf_counter() - t0) * 1e3 / n)
        src.close()
    return statistics.median(runs)


def track_fps(open_fn, strategy: str, limit: int) -> float:
    from pipeline.config import PanotrackConfig
    from pipeline.detection.pose import PoseEstimator
    from pipeline.runner import TrackingPipeline

    config = PanotrackConfig()
    pipe = TrackingPipeline(config, PoseEstimator(None, config.detector), strategy, egomotion="none")
    src = open_fn()
    t0, n = time.perf_counter(), 0
    for f in src:
        pipe.process(f.image, f.index, f.t)
        n += 1
        if n == limit:
            break
    src.close()
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quality", type=int, default=90, help="JPEG quality of the input bag's images")
    ap.add_argument("--track", choices=("full", "tiles", "roi"), help="also time the pipeline on MP4 and bag")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-bag-"))
    try:
        base = default_sample().image
        frames = [np.roll(base, 6 * k, axis=1) for k in range(args.frames)]
        mp4 = tmp / "turn.mp4"
        vw = cv2.VideoWriter(str(mp4), cv2.VideoWriter_fourcc(*"mp4v"), 30, (base.shape[1], base.shape[0]))
        for f in frames:
            vw.write(f)
        vw.release()
        data = [jpeg(f, args.quality) for f in frames]
        out = {"frames": args.frames, "size": [base.shape[1], base.shape[0]], "jpeg_quality": args.quality,
               "jpeg_kb_per_frame": round(sum(map(len, data)) / len(data) / 1024, 1),
               "read_ms_per_frame": {"mp4 (cv2.VideoCapture)": round(per_frame_ms(lambda: open_source(mp4), args.repeats), 2)}}
        t0 = time.perf_counter()
        for d in data[:50]:
            cv2.imdecode(np.frombuffer(d, np.uint8), cv2.IMREAD_COLOR)
        bags = {}
        out["jpeg_decode_alone_ms"] = round((time.perf_counter() - t0) * 1e3 / 50, 2)
        for fmt in ("mcap", "sqlite3", "rosbag1"):
            b = BagBuilder(bag_path(tmp, fmt, f"in_{fmt}"), fmt)
            for i, d in enumerate(data):
                b.compressed("/theta/image/compressed", T0_NS + round(i * 1e9 / 30), d)
            path = b.write()
            out["read_ms_per_frame"][f"bag {fmt}"] = round(per_frame_ms(lambda p=path: BagSource(p), args.repeats), 2)
            bags[fmt] = path
        if args.track:
            fps = {"mp4": [], "bag mcap": []}
            for _ in range(args.repeats):
                fps["mp4"].append(track_fps(lambda: open_source(mp4), args.track, args.frames))
                fps["bag mcap"].append(track_fps(lambda: BagSource(bags["mcap"]), args.track, args.frames))
            out[f"track_{args.track}_fps"] = {k: round(statistics.median(v), 2) for k, v in fps.items()}
            out[f"track_{args.track}_fps_runs"] = {k: [round(x, 2) for x in v] for k, v in fps.items()}

        results = simulated_results("robot_turning", 300)
        writes = {}
        for key, images, width in (("without_images", False, None), ("with_images", True, None),
                                   ("with_images_960", True, 960)):
            dest = tmp / key
            t0 = time.perf_counter()
            with BagWriter(dest, RosOutputOptions(images=images, image_width=width)) as w:
                for k, r in enumerate(results):
                    w.write(r, frames[k % len(frames)])
            ms = (time.perf_counter() - t0) * 1e3 / len(results)
            size = sum(p.stat().st_size for p in dest.iterdir())
            writes[key] = {"ms_per_frame": round(ms, 2), "mb_per_minute_at_30fps": round(size / len(results) * 30 * 60 / 2**20, 1)}
        out["bag_writer"] = writes
        out["tracks_per_frame"] = round(statistics.mean(sum(t.confirmed for t in r.tracks) for r in results), 2)
        print(json.dumps(out, indent=1))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
