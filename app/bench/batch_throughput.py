"""`panotrack bench-batch`: dataset throughput of `panotrack batch` against serial `track` runs,
and the per-input overhead of Ray against the process pool (docs/batch.md).

(a) throughput: a set of rendered scenes (default four, 1920x960, 3 s at 10 frames/s) tracked
    by serial `panotrack track` runs one after another, then by `panotrack batch` with 1 and 2
    workers (and 2 Ray workers), each a fresh process as a user runs it, in one run so the
    machine's load is the same for all: frames/s = all frames / wall time (start-up, model
    loads, decoding, writing and the report included).
(b) overhead: many tiny inputs (1 frame each, 640x320) through the pool and through a local
    Ray, 2 workers each: per-input overhead = (wall x workers - sum of the jobs' own seconds) /
    inputs, i.e. what dispatching an input and returning its result costs beyond tracking it,
    start-up amortised over the inputs; the start-up (wall with no input to track but one) too.
"""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

from .paper_comparison import machine

DEFAULT_SCENES = ("indoor_demo", "seam_crossings", "occlusion_pass", "target_ahead")


def render_set(out: Path, scenes, size: tuple[int, int], duration_s: float, fps: float) -> list[Path]:
    from panotrack.pipeline.scenes.suite import get_scene
    from panotrack.pipeline.scenes.video import render_scene

    out.mkdir(parents=True, exist_ok=True)
    vids = []
    for name in scenes:
        video = out / f"{name}.mp4"
        if not video.is_file():
            scene = dataclasses.replace(get_scene(name), duration_s=duration_s, fps=fps, width=size[0], height=size[1])
            render_scene(scene, out)
        vids.append(video)
    return vids


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "panotrack", *args]


def _timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PANOTRACK_PROGRESS="0"))
    wall = time.perf_counter() - t0
    if res.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd[2:5])}...: exit {res.returncode}: {res.stderr.strip().splitlines()[-1:]}")
    return wall, res.stdout


def _batch(inputs, out: Path, extra: list[str]) -> dict:
    wall, stdout = _timed(_cli("batch", *map(str, inputs), "--out", str(out), "--force", "--json", *extra))
    doc = json.loads(stdout)
    jobs = sum(r["seconds"] for r in doc["inputs"] if r["status"] == "done")
    frames = doc["frames_tracked_this_run"]
    return {"wall_s": round(wall, 2), "frames": frames, "fps": round(frames / wall, 3), "jobs_seconds": round(jobs, 3),
            "plan": doc["plan"], "runner": doc["runner"], "failed": doc["counts"]["failed"]}


def bench_batch(work: Path, scenes, size: tuple[int, int], duration_s: float, fps: float, tiny: int, strategy: str,
                ray: bool, log: Callable[[str], None]) -> dict:
    videos = render_set(work / "set", scenes, size, duration_s, fps)
    doc: dict = {"machine": machine(), "strategy": strategy, "set": {"videos": len(videos), "size": list(size),
                 "duration_s": duration_s, "fps": fps}}
    # (a) throughput, in one run
    t0 = time.perf_counter()
    frames = 0
    for v in videos:
        _, out = _timed(_cli("track", str(v), "--strategy", strategy, "--out", str(work / "serial" / f"{v.stem}.jsonl"), "--json"))
        frames += json.loads(out)["frames"]
    wall = time.perf_counter() - t0
    runs = {"serial_track": {"wall_s": round(wall, 2), "frames": frames, "fps": round(frames / wall, 3)}}
    log(f"serial track: {frames} frames in {wall:.1f} s = {frames / wall:.2f} frames/s")
    for label, extra in (("batch_1_worker", ["--workers", "1"]), ("batch_2_workers", ["--workers", "2"]),
                         *((("batch_ray_2_workers", ["--workers", "2", "--ray"]),) if ray else ())):
        r = runs[label] = _batch(videos, work / label, ["--strategy", strategy, *extra])
        log(f"{label}: {r['frames']} frames in {r['wall_s']} s = {r['fps']:.2f} frames/s ({r['plan']})")
    base = runs["serial_track"]["fps"]
    for r in runs.values():
        r["speed_up_vs_serial_track"] = round(r["fps"] / base, 3) if base else None
    doc["throughput"] = runs
    # per-core speed: the frames one core tracks per second at this size (the 2-worker pool, 1 thread each)
    two = runs["batch_2_workers"]
    doc["per_core_fps"] = round(two["fps"] / max(1, two["plan"]["workers"] * two["plan"]["inference_threads_per_worker"]), 3)
    # (b) per-input overhead, tiny inputs
    if tiny:
        tiny_dir = work / "tiny"
        src = render_set(work / "tiny_src", ("indoor_demo",), (640, 320), 0.2, 5.0)[0]
        tiny_dir.mkdir(parents=True, exist_ok=True)
        for i in range(tiny):
            link = tiny_dir / f"t{i:03d}.mp4"
            if not link.exists():
                link.write_bytes(src.read_bytes())
        over = {}
        for label, extra in (("pool", []), *((("ray", ["--ray"]),) if ray else ())):
            one = _batch([tiny_dir / "t000.mp4"], work / f"o1_{label}", ["--workers", "1", "--max-frames", "1", *extra])
            many = _batch(sorted(tiny_dir.glob("*.mp4")), work / f"on_{label}", ["--workers", "2", "--max-frames", "1", *extra])
            w = many["plan"]["workers"]
            over[label] = {"start_up_one_input_wall_s": one["wall_s"], "inputs": tiny, "wall_s": many["wall_s"],
                           "jobs_seconds": many["jobs_seconds"],
                           "overhead_per_input_ms": round(1000 * (many["wall_s"] * w - many["jobs_seconds"]) / tiny, 1),
                           "marginal_per_input_ms": round(1000 * (many["wall_s"] - one["wall_s"]) * w / max(1, tiny - 1), 1)}
            log(f"overhead {label}: {over[label]}")
        doc["overhead"] = over
    return doc
