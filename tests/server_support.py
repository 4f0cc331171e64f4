"""Helpers for the server tests: a synthetic video, a deterministic processor, thread checks, and
`panotrack serve` started and stopped as a real process."""
from __future__ import annotations

import copy
import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from panotrack.app.bench.local_server import serve_in_thread  # noqa: F401  (re-exported for the tests)
from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.types import FrameResult, TrackOutput


def write_video(path: Path, n: int = 12, size=(256, 128), fps: float = 10.0) -> Path:
    """A small equirectangular-shaped video whose frame i has a bright column at u = 10 i."""
    w, h = size
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert vw.isOpened()
    for i in range(n):
        img = np.full((h, w, 3), 40, np.uint8)
        img[:, (10 * i) % w] = 255
        vw.write(img)
    vw.release()
    return path


def person_keypoints(cam: EquirectCamera, x: float, y: float, neck_h: float = 1.45) -> np.ndarray:
    """COCO-17 keypoints of a stick person standing at (x, y), projected by the camera model."""
    z = {0: neck_h + 0.15, 5: neck_h, 6: neck_h, 11: 0.9, 12: 0.9, 13: 0.5, 14: 0.5, 15: 0.1, 16: 0.1}
    kp = np.zeros((17, 3))
    for j, zz in z.items():
        side = 0.15 if j in (5, 11, 13, 15) else (-0.15 if j in (6, 12, 14, 16) else 0.0)
        u, v = cam.project(x, y + side, zz)
        kp[j] = (u, v, 0.9)
    return kp


class FakeProcessor:
    """Stands in for TrackingPipeline in API tests: one person walking, every call recorded."""

    def __init__(self, strategy: str, params: dict, delay_s: float = 0.0):
        self.strategy = strategy
        self.params = dict(params)
        self.calls: list[int] = []
        self.delay_s = delay_s
        self.configured: list[tuple] = []

    def configure(self, strategy=None, **params):
        self.configured.append((strategy, params))
        if strategy:
            self.strategy = strategy
        self.params.update(params)

    def process(self, frame: np.ndarray, index: int, t: float) -> FrameResult:
        if self.delay_s:
            time.sleep(self.delay_s)
        self.calls.append(index)
        h, w = frame.shape[:2]
        cam = EquirectCamera(w, h)
        x, y = 3.0 - 0.05 * index, 0.5
        kp = person_keypoints(cam, x, y)
        track = TrackOutput(id=1, confirmed=True, is_target=True, x=x, y=y, height=1.45, vx=-0.5, vy=0.0,
                            neck=(float(kp[5, 0]), float(kp[5, 1])), ankle=(float(kp[15, 0]), float(kp[15, 1])),
                            box=(float(kp[:, 0].min()) - 3, float(kp[0, 1]) - 5, float(kp[:, 0].max()) + 3, float(kp[15, 1]) + 2),
                            keypoints=kp)
        return FrameResult(frame=index, t=t, image_size=(w, h), strategy=self.strategy, target_id=1,
                           tracks=[track], timing_ms={"detect": 1.0, "track": 0.1})


class HandOverFake(FakeProcessor):
    """FakeProcessor with a second person (id 2, standing behind the robot), a target that an
    operator can hand over, and snapshots. `steps` counts the frames in its state's history: after
    a going back it shows that the state was restored, not merely carried on."""

    def __init__(self, strategy: str, params: dict, delay_s: float = 0.0):
        super().__init__(strategy, params, delay_s)
        self.target: int | None = 1
        self.steps = 0
        self._handover = None

    def hand_over(self, track_id):
        from panotrack.pipeline.errors import InputError

        if track_id not in (None, 1, 2):
            raise InputError(f"track_id: {track_id} is not tracked (any more)")
        self._handover, self.target = {"from": self.target, "to": track_id}, track_id

    _STATE = ("target", "steps", "_handover", "strategy", "params")

    def snapshot(self):
        return copy.deepcopy({k: getattr(self, k) for k in self._STATE})

    def restore(self, snap) -> None:
        self.__dict__.update(copy.deepcopy(snap))

    def process(self, frame: np.ndarray, index: int, t: float) -> FrameResult:
        r = super().process(frame, index, t)
        self.steps += 1
        first = r.tracks[0]
        second = dataclasses.replace(first, id=2, x=-2.0, y=-1.0, keypoints=None, box=None)
        r.tracks = [dataclasses.replace(tr, is_target=tr.id == self.target) for tr in (first, second)]
        r.target_id = self.target
        r.extra["steps"] = self.steps
        if self._handover is not None:
            r.extra["target_handover"], self._handover = self._handover, None
        return r


class FakeFactory:
    def __init__(self, delay_s: float = 0.0, kind=FakeProcessor):
        self.delay_s = delay_s
        self.kind = kind
        self.made: list[FakeProcessor] = []

    def __call__(self, strategy, params):
        p = self.kind(strategy, params, self.delay_s)
        self.made.append(p)
        return p


def wait_until(pred, timeout: float = 30.0, step: float = 0.02, what: str = "condition"):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def extra_threads(before: set) -> list[str]:
    """Threads alive now that were not alive before (after a short grace period)."""
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        left = [t for t in threading.enumerate() if t.ident not in before and t.is_alive()]
        if not left:
            return []
        time.sleep(0.05)
    return [t.name for t in left]




def start_serve(args: list[str], cwd: Path, command: list[str] | None = None,
                env: dict | None = None) -> tuple[subprocess.Popen, dict]:
    """`panotrack serve ARGS --port 0 --json` (`command`: how panotrack is run, default this
    interpreter's `-m panotrack`; `env`: the environment, default this one's) -> the process and
    what it printed."""
    cmd = [*(command or [sys.executable, "-m", "panotrack"]), "serve", *args, "--port", "0", "--json"]
    env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    buf = ""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        buf += line
        try:
            return proc, json.loads(buf)
        except json.JSONDecodeError:
            continue
    proc.kill()
    raise AssertionError(f"serve printed no URL: {buf!r} {proc.stderr.read()!r}")


def stop_serve(proc: subprocess.Popen) -> tuple[int, str]:
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("serve did not stop within 20 s of SIGINT")
    return proc.returncode, err
