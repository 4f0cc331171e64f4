"""Frames of a recorded source for a session, over pipeline.io.sources.

Two readers over the same file: `read_next()` walks it in order (what the tracker consumes) and
`image_at(frame)` fetches a frame again for display after a seek back, from a second reader, so
the sequential one is never disturbed. A file that ends early (a truncated video) ends the walk
with `ended_early` holding the source's message instead of an exception.
"""
from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.sources import FOLDER_DEFAULT_FPS, IMAGE_SUFFIXES, ImageSource, open_source

IMAGE_EXT = IMAGE_SUFFIXES
VIDEO_EXT = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mjpeg", ".mjpg", ".mpg", ".mpeg", ".ts"}


class RecordedFrames:
    def __init__(self, path: Path, image_topic: str | None = None):
        self.path = Path(path)
        self.image_topic = image_topic  # a ROS bag's image topic (None: the bag's one panorama topic)
        self._src = open_source(self.path, image_topic=image_topic)  # InputError naming the file when unreadable
        self.fps = float(self._src.fps or FOLDER_DEFAULT_FPS)
        self.frame_count: int | None = self._src.frame_count
        self.ended_early: str | None = None
        self._lock = threading.Lock()
        self._disp = None
        self._disp_next = -1

    @property
    def skipped(self) -> int:
        return self._src.skipped

    @property
    def source(self):
        """The sequential reader (a bag's has `clock`: its stamps for the robot outputs)."""
        return self._src

    def read_next(self) -> tuple[int, float, np.ndarray] | None:
        """(frame index, t, image) of the next frame in order; None at the end."""
        try:
            f = next(self._src)
        except StopIteration:
            return None
        except InputError as exc:  # truncated video, or nothing readable left
            self.ended_early = str(exc)
            return None
        return f.index, f.t, f.image

    def image_at(self, frame: int) -> np.ndarray | None:
        """Frame `frame` again (for display); None when it cannot be read."""
        if frame < 0 or (self.frame_count is not None and frame >= self.frame_count):
            return None
        with self._lock:
            if self._disp is None:
                self._disp = open_source(self.path, image_topic=self.image_topic)
            if isinstance(self._disp, ImageSource):
                return self._disp.image if frame == 0 else None
            if frame != self._disp_next:
                self._disp.seek(frame)
            try:
                f = next(self._disp)
            except (StopIteration, InputError):
                self._disp_next = -1
                return None
            self._disp_next = f.index + 1
            return f.image if f.index == frame else None

    def close(self) -> None:
        with self._lock:
            self._src.close()
            if self._disp is not None:
                self._disp.close()
            self._disp = None
