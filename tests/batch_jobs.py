"""Jobs for the process-pool tests (a module of its own: spawned workers import it by name)."""
from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from panotrack.app.batch.task import TaskResult, worker_id


@dataclass(frozen=True)
class SleepJob:
    """Reports `frames` frames, then answers with the worker's thread settings."""

    name: str
    frames: int = 3

    def run(self, ctx) -> TaskResult:
        ctx.started(self.name)
        for _ in range(self.frames):
            time.sleep(0.01)
            ctx.frames(self.name, 1)
        ctx.frames(self.name, 0, flush=True)
        import cv2

        env = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
        return TaskResult(self.name, self.name, "done", self.frames, 0.0, worker=worker_id(), inference_threads=ctx.threads,
                          extra={"cv2_threads": cv2.getNumThreads(), "env": env, "pid": os.getpid()})


@dataclass(frozen=True)
class KillOnceJob:
    """SIGKILLs its own worker process the first time (when `marker` does not exist yet)."""

    name: str
    marker: Path

    def run(self, ctx) -> TaskResult:
        ctx.started(self.name)
        if not self.marker.exists():
            self.marker.write_text("killed once")
            time.sleep(0.2)  # the others are running meanwhile
            os.kill(os.getpid(), signal.SIGKILL)
        return TaskResult(self.name, self.name, "done", 1, 0.0, worker=worker_id())


@dataclass(frozen=True)
class AlwaysKillJob:
    name: str

    def run(self, ctx) -> TaskResult:
        ctx.started(self.name)
        os.kill(os.getpid(), signal.SIGKILL)


@dataclass(frozen=True)
class RaiseJob:
    """A job that raises (not a TrackJob: the runner's own safety net must catch it)."""

    name: str

    def run(self, ctx) -> TaskResult:
        raise RuntimeError("boom\nsecond line")
