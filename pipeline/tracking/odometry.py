"""Robot odometry: a CSV file or a live feed, both answering `pose_at(t)`.

CSV: a header naming the columns t, x, y, yaw (any order, extra columns ignored; yaw in radians,
counter-clockwise; t in seconds on the video's clock). Rows that are not four finite numbers, or
whose t does not increase, are skipped and counted (`skipped_rows`, `messages`). Between samples
the pose is interpolated linearly (yaw unwrapped first); outside the samples it is held.
"""
from __future__ import annotations

import csv
import math
import threading
from collections import deque
from pathlib import Path
from typing import Protocol

import numpy as np

from ..errors import InputError
from .ground_frame import Pose2D

COLUMNS = ("t", "x", "y", "yaw")


class OdometrySource(Protocol):
    def pose_at(self, t: float) -> Pose2D | None: ...


class PoseHistory:
    """Time-stamped poses with interpolation; the common part of the CSV and the live feed."""

    def __init__(self, maxlen: int | None = None):
        self._t: deque[float] = deque(maxlen=maxlen)
        self._p: deque[tuple[float, float, float]] = deque(maxlen=maxlen)
        self._lock = threading.Lock()
        self.skipped_rows = 0
        self.messages: list[str] = []

    def __len__(self) -> int:
        return len(self._t)

    def push(self, t: float, x: float, y: float, yaw: float) -> bool:
        """Append one sample; False (and counted) if it is not finite or not later than the last."""
        vals = (t, x, y, yaw)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            self._skip(f"odometry sample {vals} is not four finite numbers")
            return False
        with self._lock:
            if self._t and t <= self._t[-1]:
                self._skip(f"odometry sample at t={t} is not after t={self._t[-1]}")
                return False
            if self._p:
                # unwrap so interpolation never turns the long way round
                prev = self._p[-1][2]
                yaw = prev + math.remainder(yaw - prev, 2.0 * math.pi)
            self._t.append(float(t))
            self._p.append((float(x), float(y), float(yaw)))
        return True

    def _skip(self, msg: str) -> None:
        self.skipped_rows += 1
        if len(self.messages) < 20:
            self.messages.append(msg)

    def pose_at(self, t: float) -> Pose2D | None:
        with self._lock:
            if not self._t:
                return None
            ts = np.fromiter(self._t, float, len(self._t))
            ps = np.array(self._p)
        if t <= ts[0]:
            return Pose2D(*ps[0])
        if t >= ts[-1]:
            return Pose2D(*ps[-1])
        i = int(np.searchsorted(ts, t, side="right")) - 1
        a = (t - ts[i]) / (ts[i + 1] - ts[i])
        x, y, yaw = ps[i] + a * (ps[i + 1] - ps[i])
        return Pose2D(float(x), float(y), float(yaw))


class LiveOdometry(PoseHistory):
    """A live feed: call `push(t, x, y, yaw)` from the robot's thread; keeps the latest samples."""

    def __init__(self, maxlen: int = 2000):
        super().__init__(maxlen=maxlen)


class CsvOdometry(PoseHistory):
    """Odometry read once from a CSV file."""

    def __init__(self, path: str | Path):
        super().__init__()
        self.path = Path(path)
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"odometry file {self.path}: cannot be read ({exc})") from None
        rows = list(csv.reader(text.splitlines()))
        if not rows:
            raise InputError(f"odometry file {self.path}: empty (expected a header t,x,y,yaw)")
        header = [h.strip().lower() for h in rows[0]]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise InputError(f"odometry file {self.path}: header {rows[0]} lacks column(s) {', '.join(missing)}")
        col = [header.index(c) for c in COLUMNS]
        for line_no, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            try:
                vals = [float(row[c]) for c in col]
            except (ValueError, IndexError):
                self._skip(f"{self.path.name} line {line_no}: {','.join(row)!r} is not four numbers")
                continue
            n_msgs = len(self.messages)
            if not self.push(*vals) and len(self.messages) > n_msgs:
                self.messages[-1] = f"{self.path.name} line {line_no}: {self.messages[-1]}"
        if len(self) == 0:
            raise InputError(f"odometry file {self.path}: no valid row (skipped {self.skipped_rows})")

    def summary(self) -> str:
        return f"odometry {self.path.name}: {len(self)} samples, {self.skipped_rows} bad rows skipped"
