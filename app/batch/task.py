"""The per-input job of `panotrack batch`, the same on the local pool and on Ray.

`WorkerContext` is what one worker (a pool process or a Ray actor) keeps between its jobs: the
pose model sessions, loaded once, each with the worker's share of the cores (`threads`
onnxruntime intra-op threads), and where to report frames done. A job is a picklable value with
`name` and `run(ctx)`; `TrackJob` is `panotrack track` on one input:

    open the source -> TrackingPipeline -> run_video -> TracksWriter (atomic)
      -> <name>.summary.json (atomic) -> <name>.batch.json record (last; manifest.py)

A video's odometry is the `<stem>.odometry.csv` beside it when there is one (the scene renderer
and `bench` use that convention), a bag's its own (app/robot_io.py), else the visual yaw.
Anything that goes wrong with one input -- a corrupt file, a decoder error, a bug -- becomes a
failed TaskResult with a one-line error, never an exception that stops the others.
"""
from __future__ import annotations

import os
import shutil
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Callable


from panotrack.pipeline.errors import PanotrackError, first_line
from panotrack.pipeline.io.atomic import atomic_write_json

from . import manifest
from .inputs import BatchInput
from .settings import BatchSettings

PROGRESS_EVERY_S = 0.5  # frames are reported in batches, not one message per frame


def one_line(exc: BaseException) -> str:
    """A failure as one line: a user error's own message, else the exception's type and first line."""
    text = first_line(exc, limit=1000)
    if isinstance(exc, PanotrackError) or text == type(exc).__name__:
        return text
    return f"{type(exc).__name__}: {text}"


class WorkerContext:
    """A worker's pose model sessions (one per detector configuration and key) and its progress
    callback `report(kind, job_name, value)` with kind "start" | "frames"."""

    def __init__(self, model: str | None, threads: int, report: Callable[[str, str, int], None] | None = None):
        self.model = model
        self.threads = threads
        self._report = report or (lambda kind, name, value: None)
        self._estimators: dict = {}
        self._pending: dict[str, int] = {}
        self._last = 0.0

    def estimator(self, detector, key: str = ""):
        """The pose model session for this detector config (threads set to the worker's share)."""
        from dataclasses import replace

        from panotrack.pipeline.detection.pose import PoseEstimator

        detector = replace(detector, threads=self.threads)
        k = (key, detector)
        if k not in self._estimators:
            self._estimators[k] = PoseEstimator(self.model, detector)
        return self._estimators[k]

    def inference_threads(self) -> int:
        """What the inference backend was told (each estimator's own setting), 0 before any session."""
        return max((e.describe()["threads"] for e in self._estimators.values()), default=0)

    def started(self, name: str) -> None:
        self._report("start", name, os.getpid())

    def frames(self, name: str, n: int = 1, flush: bool = False) -> None:
        self._pending[name] = self._pending.get(name, 0) + n
        now = time.monotonic()
        if flush or now - self._last >= PROGRESS_EVERY_S:
            self._last = now
            for k, v in self._pending.items():
                if v:
                    self._report("frames", k, v)
            self._pending.clear()


@dataclass
class TaskResult:
    name: str
    input: str
    status: str  # "done" | "failed" | "skipped"
    frames: int = 0
    seconds: float = 0.0  # wall time of the job
    error: str | None = None
    worker: str = ""  # host:pid
    inference_threads: int = 0
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = {"name": self.name, "input": self.input, "status": self.status, "frames": self.frames,
             "seconds": round(self.seconds, 3), "fps": round(self.frames / self.seconds, 3) if self.seconds > 0 and self.frames else None,
             "error": self.error, "worker": self.worker, "inference_threads": self.inference_threads}
        return d | self.extra


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


@dataclass(frozen=True)
class TrackJob:
    input: BatchInput
    out: Path
    settings: BatchSettings
    fingerprint: str
    stamp: manifest.InputStamp

    @property
    def name(self) -> str:
        return self.input.name

    def run(self, ctx: WorkerContext) -> TaskResult:
        t0 = time.perf_counter()
        ctx.started(self.name)
        try:
            frames, summary = self._track(ctx)
        except Exception as exc:  # one input's failure is its own (module docstring)
            return TaskResult(self.name, str(self.input.path), "failed", 0, time.perf_counter() - t0, one_line(exc),
                              worker_id(), ctx.inference_threads())
        finally:
            ctx.frames(self.name, 0, flush=True)
        seconds = time.perf_counter() - t0
        outputs = [manifest.tracks_name(self.name), manifest.summary_name(self.name)]
        if self.settings.out_bags:
            outputs.append(manifest.bag_name(self.name))
        manifest.write_record(self.out, manifest.Record(
            self.name, str(self.input.path), self.input.kind, self.stamp, self.fingerprint, outputs, frames,
            round(seconds, 3), self.settings.to_json()))
        return TaskResult(self.name, str(self.input.path), "done", frames, seconds, None, worker_id(),
                          ctx.inference_threads(), {"tracking_fps": summary["fps"]})

    def _track(self, ctx: WorkerContext) -> tuple[int, dict]:
        from panotrack.pipeline.runner import TrackingPipeline

        from ..tracking_run import track_to_files
        from ..robot_io import csv_odometry, input_odometry, input_summary, open_input, robot_outputs

        s = self.settings
        manifest.forget(self.out, self.name)
        bag = self.input.kind == "bag"
        flags = SimpleNamespace(image_topic=s.image_topic if bag else None, odom_topic=s.odom_topic if bag else None,
                                odom_frame=s.odom_frame if bag else "odom", base_frame=s.base_frame if bag else "base_link",
                                odometry=None, out_bag=None, bag_images=s.bag_images, rosbridge=None)
        if s.out_bags:
            out_bag = self.out / manifest.bag_name(self.name)
            flags.out_bag = str(out_bag)
            if out_bag.exists():  # an earlier run's, no longer vouched for by a record: it is redone now
                shutil.rmtree(out_bag)
        beside = self.input.path.with_name(self.input.path.stem + ".odometry.csv")
        if self.input.kind == "video" and beside.is_file():
            flags.odometry = str(beside)
        csv = csv_odometry(flags)
        config = s.config(ctx.threads)
        from panotrack.pipeline.io.tracks_jsonl import READER_DECODE_THREADS

        src = open_input(flags, self.input.path, decode_threads=READER_DECODE_THREADS)  # the paced reader decodes
        with src:
            odo = input_odometry(flags, src, csv)
            pipe = TrackingPipeline(config, ctx.estimator(config.detector), s.strategy, odometry=odo.odometry,
                                    egomotion=s.egomotion)
            outputs = robot_outputs(flags, src, tf=pipe.egomotion_mode != "none")
            run = track_to_files(pipe, src, outputs, self.out / manifest.tracks_name(self.name),
                                 with_detections=s.detections, max_frames=s.max_frames,
                                 on_result=lambda res: ctx.frames(self.name), name=str(self.input.path))
            n, tally = run.frames, run.tally
            summary = {
                "input": str(self.input.path),
                "out": manifest.tracks_name(self.name),
                "strategy": s.strategy,
                "frames": n,
                "skipped_frames": src.skipped,
                **tally.to_json(),
                "fps": run.fps,
                **{k: v for k, v in pipe.summary().items() if k != "frames"},
                **input_summary(src),
                **odo.to_json(),
                "inference_threads": ctx.inference_threads(),
                **outputs.summary(),
            }
            if "out_bag" in summary:
                summary["out_bag"]["path"] = manifest.bag_name(self.name)
        atomic_write_json(self.out / manifest.summary_name(self.name), summary)
        return n, summary

