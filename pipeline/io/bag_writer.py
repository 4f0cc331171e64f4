"""A rosbag2 with MCAP storage from a stream of FrameResult: what `ros2 bag play` republishes and
Foxglove opens (the `.mcap` inside the folder) directly.

ROS 2 Humble message types (plus people_msgs, registered from its definition); topics and
contents in ros_messages.py and docs/robot.md. Each frame's messages carry the stamp
`time_origin_ns + round(t * 1e9)` in their headers and as the bag's receive time: with a bag as
input and its `clock.origin_ns` as the origin, these are the input images' own stamps.

Atomic: the bag is written in a temporary folder beside the target and renamed onto it by
`close()`; an error (or `abort()`) removes it, so the target never holds half a bag. An existing
target is refused up front (InputError), before any frame is processed.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from ..errors import InputError
from ..types import FrameResult
from .background import ClosesOrAborts
from .people_msgs import ros2_typestore
from .ros_messages import FrameMessages, RosOutputOptions

ROSBAG2_VERSION = 9


class BagWriter(ClosesOrAborts):
    """`write(result, image=None)` per frame, then `close()` (or use it as a context manager).
    What goes in: `RosOutputOptions` (stamps, images, overlay, topics)."""

    def __init__(self, path: str | os.PathLike, options: RosOutputOptions = RosOutputOptions()):
        self.path = Path(path).expanduser()
        if self.path.exists():
            raise InputError(f"output bag {self.path} exists already; give a new folder name")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
        except OSError as exc:
            raise InputError(f"output bag {self.path}: cannot write in {self.path.parent} ({exc.strerror or exc})") from None
        self.ts = ros2_typestore()
        self.encoder = FrameMessages(self.ts, options)
        self.counts: Counter[str] = Counter()
        self.frames = 0
        self._writer: Writer | None = None
        try:
            # the bag keeps its final name inside the temp folder: rosbags names the storage file after it
            self._writer = Writer(self._tmp / self.path.name, version=ROSBAG2_VERSION, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
            self._conns = {t.name: self._writer.add_connection(t.name, t.msgtype, typestore=self.ts)
                           for t in self.encoder.enabled()}
        except BaseException:
            self.abort()
            raise

    def write(self, result: FrameResult, image: np.ndarray | None = None) -> None:
        stamp, messages = self.encoder.frame(result, image)
        self._write(stamp, messages)

    def write_jpeg(self, result: FrameResult, jpeg: bytes | None) -> None:
        """Like write(), with the frame's /panotrack/image already encoded (or None: no image)."""
        stamp = self.encoder.options.stamp_ns(result)
        self._write(stamp, self.encoder.messages(result, stamp, jpeg))

    def _write(self, stamp: int, messages) -> None:
        for topic, msg in messages:
            self._writer.write(self._conns[topic.name], stamp, self.ts.serialize_cdr(msg, topic.msgtype))
            self.counts[topic.name] += 1
        self.frames += 1

    def close(self) -> Path:
        """Finish the bag (index, metadata.yaml) and move it onto the target path."""
        try:
            self._writer.close()
            os.replace(self._tmp / self.path.name, self.path)
        except BaseException:
            self.abort()
            raise
        shutil.rmtree(self._tmp, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Drop everything written so far; the target is left untouched."""
        try:
            if self._writer is not None:
                self._writer.abort()
        except Exception:  # the temp folder goes below, whatever state the writer is in
            pass
        shutil.rmtree(self._tmp, ignore_errors=True)

    def summary(self) -> dict:
        return {"path": str(self.path), "frames": self.frames, "messages": dict(sorted(self.counts.items()))}
