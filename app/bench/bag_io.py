"""`panotrack bench-bag`: what the robot formats cost the tracker (docs/robot.md, "Measured").

The input is a rendered scene of the suite (default robot_turning: two people, the robot
turning, its odometry) at full size, cached like every scene, and the same frames as a robot
would record them: JPEG CompressedImage messages and /odom in a rosbag2 MCAP, a rosbag2 sqlite3
and a ROS 1 bag (pipeline.io.camera_bag.video_to_bag).

1. Reading alone, ms per frame (median of `repeats` passes): the MP4 through cv2.VideoCapture
   against each bag through BagSource.
2. The whole pipeline (the real pose model, `strategy`), frames/s over the first `frames` frames,
   in these configurations, interleaved `repeats` times (the machine drifts between runs; each
   configuration is compared with the plain-MP4 and the bag runs: medians of all runs, and
   `overhead_pct_paired`, the median over repeats of each run against its own repeat's run):
       mp4            the MP4 with the scene's odometry CSV
       bag            the MCAP bag, its /odom as odometry
       bag+out        the same, writing --out-bag (BagRecorder on its own thread, no images)
       bag+out+img    ... with /panotrack/image at `image_width` (the overlays drawn, JPEG)
       bag+foxglove   the live Foxglove server with one WebSocket client (its own process, as
                      on a laptop) subscribed to every channel (SceneUpdate, FrameTransforms,
                      the panorama, ImageAnnotations)
3. The output bags' size per minute of input (at the scene's frame rate).
"""
from __future__ import annotations

import json
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from panotrack.pipeline.io.sources import open_source

CONFIGS = ("mp4", "bag", "bag+out", "bag+out+img", "bag+foxglove")


@dataclass
class BagBenchInputs:
    video: Path
    odometry_csv: Path | None
    bags: dict[str, Path]
    fps: float


def make_inputs(scene_name: str, folder: Path, frames: int, quality: int = 90) -> BagBenchInputs:
    from panotrack.pipeline.io.camera_bag import bag_target, video_to_bag
    from panotrack.pipeline.scenes.cache import ensure_scene
    from panotrack.pipeline.scenes.suite import get_scene

    video, _ = ensure_scene(scene_name)
    scene = get_scene(scene_name)
    csv = Path(video).with_name(f"{scene_name}.odometry.csv")
    bags = {}
    for fmt in ("mcap", "sqlite3", "rosbag1"):
        bags[fmt] = Path(video_to_bag(video, bag_target(folder, scene_name, fmt), fmt, poses=scene.robot.pose,
                                      jpeg_quality=quality, max_frames=frames)["path"])
    return BagBenchInputs(Path(video), csv if csv.is_file() else None, bags, float(scene.fps))


def read_ms_per_frame(path: Path, repeats: int, limit: int | None = None) -> float:
    runs = []
    for _ in range(repeats):
        with open_source(path) as src:
            t0, n = time.perf_counter(), 0
            for _frame in src:
                n += 1
                if limit and n >= limit:
                    break
            runs.append((time.perf_counter() - t0) * 1e3 / n)
    return statistics.median(runs)


CLIENT = """
import asyncio, json, sys
from websockets.asyncio.client import connect

async def main(port):
    n = 0
    async with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        async for msg in ws:
            if isinstance(msg, bytes):
                n += 1
                continue
            op = json.loads(msg)
            if op.get("op") == "advertise":
                subs = [{"id": i, "channelId": c["id"]} for i, c in enumerate(op["channels"])]
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                print(json.dumps([c["topic"] for c in op["channels"]]), flush=True)

asyncio.run(main(int(sys.argv[1])))
"""


class FoxgloveClient:
    """Foxglove's side, in its own process as on the viewer's laptop: a WebSocket client
    (subprotocol foxglove.sdk.v1) that subscribes to every advertised channel."""

    def __init__(self, port: int):
        import subprocess
        import sys

        self.proc = subprocess.Popen([sys.executable, "-c", CLIENT, str(port)], stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if not line:
            self.proc.kill()
            raise RuntimeError("the Foxglove client did not get the channels")
        self.channels = json.loads(line)
        time.sleep(0.3)  # the server applies the subscriptions

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(5)


@dataclass
class Run:
    config: str
    fps: float
    frames: int
    extra: dict = field(default_factory=dict)


def track_run(config: str, inputs: BagBenchInputs, strategy: str, frames: int, model, out_dir: Path,
              image_width: int) -> Run:
    """One timed pass of the pipeline over the first `frames` frames in `config`."""
    from panotrack.pipeline.config import PanotrackConfig
    from panotrack.pipeline.detection.pose import PoseEstimator
    from panotrack.pipeline.io.bag_odometry import read_bag_odometry
    from panotrack.pipeline.io.tracks_jsonl import run_video
    from panotrack.pipeline.runner import TrackingPipeline
    from panotrack.pipeline.tracking.odometry import CsvOdometry

    from ..robot_io import ImageKeeper, RobotOutputs, overlay_jpeg

    bag = config != "mp4"
    src = open_source(inputs.bags["mcap"] if bag else inputs.video)
    odometry = read_bag_odometry(src.path, src.clock) if bag else (CsvOdometry(inputs.odometry_csv) if inputs.odometry_csv else None)
    config_ = PanotrackConfig()
    pipe = TrackingPipeline(config_, PoseEstimator(model, config_.detector), strategy, odometry=odometry)
    outputs, fox, client = RobotOutputs(), None, None
    out_path = out_dir / f"out_{config.replace('+', '_')}_{time.monotonic_ns()}"
    if config.startswith("bag+out"):
        from panotrack.pipeline.io.bag_recorder import BagRecorder
        from panotrack.pipeline.io.ros_messages import JPEG_QUALITY, RosOutputOptions

        images = config == "bag+out+img"
        options = RosOutputOptions(time_origin_ns=src.clock.origin_ns, images=images, image_width=image_width)
        outputs.recorder = BagRecorder(out_path, options, encode_image=overlay_jpeg(image_width, JPEG_QUALITY))
        outputs.wants_images = images
    if config == "bag+foxglove":
        from panotrack.pipeline.io.foxglove_live import FoxglovePublisher

        fox = FoxglovePublisher("127.0.0.1", 0, image_width=image_width)
        client = FoxgloveClient(fox.port)
    keeper = ImageKeeper(src, outputs.wants_images or fox is not None)
    origin = getattr(getattr(src, "clock", None), "origin_ns", 0)

    def on_frame(result) -> None:
        image = keeper.pop(result.frame)
        outputs.send(result, image)
        if fox is not None:
            fox.publish(result, image, origin + round(result.t * 1e9))

    t0 = time.perf_counter()
    try:
        n = run_video(pipe, keeper, on_frame, max_frames=frames)
        outputs.close()  # finishing the bag is part of the cost
    finally:
        outputs.close(ok=False)
        src.close()
    wall = time.perf_counter() - t0
    extra: dict = {}
    if outputs.recorder is not None:
        size = sum(f.stat().st_size for f in out_path.iterdir())
        extra = {"mb_per_minute": round(size / n * inputs.fps * 60 / 2**20, 2), "recorder_waits": outputs.recorder.waits}
        shutil.rmtree(out_path, ignore_errors=True)
    if fox is not None:
        time.sleep(0.3)  # the last frames reach the client
        extra = {"published": fox.counts["published"], "dropped": fox.counts["dropped_queue"],
                 "images": fox.counts["images"], "channels": client.channels}
        fox.close()  # the server first: the client then sees a closing handshake, not a reset
        client.close()
    return Run(config, n / wall, n, extra)


def run_bench(scene: str = "robot_turning", strategy: str = "roi", frames: int = 100, repeats: int = 5,
              image_width: int = 960, model=None, configs=CONFIGS, log=lambda s: None) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="panotrack-bench-bag-"))
    try:
        log(f"bench-bag: preparing {scene} as MP4 and bags ...")
        inputs = make_inputs(scene, tmp, frames)
        read = {"mp4": round(read_ms_per_frame(inputs.video, 3, frames), 2)}
        for fmt, path in inputs.bags.items():
            read[f"bag {fmt}"] = round(read_ms_per_frame(path, 3, frames), 2)
        runs: dict[str, list[Run]] = {c: [] for c in configs}
        for r in range(repeats):
            for c in configs:
                run = track_run(c, inputs, strategy, frames, model, tmp, image_width)
                runs[c].append(run)
                log(f"bench-bag: repeat {r + 1}/{repeats} {c}: {run.fps:.2f} frames/s")
        med = {c: statistics.median(x.fps for x in v) for c, v in runs.items()}
        ms = {c: 1000.0 / f for c, f in med.items()}
        base_bag = ms.get("bag")

        def overhead(c, base):
            return None if base is None or c not in ms else round(100.0 * (ms[c] - base) / base, 1)

        def paired(c, base):
            """Median over repeats of the run against its own repeat's `base` run (the machine's
            speed drifts between repeats, much less within one)."""
            if c not in runs or base not in runs:
                return None
            return round(statistics.median(100.0 * (b.fps / a.fps - 1.0) for a, b in zip(runs[c], runs[base])), 1)

        out = {
            "scene": scene, "strategy": strategy, "frames": frames, "repeats": repeats, "image_width": image_width,
            "input_fps": inputs.fps,
            "read_ms_per_frame": read,
            "fps_median": {c: round(f, 2) for c, f in med.items()},
            "fps_runs": {c: [round(x.fps, 2) for x in v] for c, v in runs.items()},
            "ms_per_frame_median": {c: round(v, 1) for c, v in ms.items()},
            "overhead_pct": {
                "bag_vs_mp4": overhead("bag", ms.get("mp4")),
                "out_bag_vs_bag": overhead("bag+out", base_bag),
                "out_bag_images_vs_bag": overhead("bag+out+img", base_bag),
                "foxglove_vs_bag": overhead("bag+foxglove", base_bag),
            },
            "overhead_pct_paired": {
                "bag_vs_mp4": paired("bag", "mp4"),
                "out_bag_vs_bag": paired("bag+out", "bag"),
                "out_bag_images_vs_bag": paired("bag+out+img", "bag"),
                "foxglove_vs_bag": paired("bag+foxglove", "bag"),
            },
            "bag_decode_share_pct": round(100.0 * (read["bag mcap"]) / ms["bag"], 1) if "bag" in ms else None,
            "out_bag_mb_per_minute": {c: statistics.median(x.extra["mb_per_minute"] for x in v)
                                      for c, v in runs.items() if v and "mb_per_minute" in v[0].extra},
            "out_bag_recorder_waits": {c: [x.extra["recorder_waits"] for x in v] for c, v in runs.items()
                                       if v and "recorder_waits" in v[0].extra},
            "foxglove": runs["bag+foxglove"][-1].extra if runs.get("bag+foxglove") else None,
        }
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
