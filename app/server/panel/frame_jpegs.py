"""Random access to the frames of recorded videos (and ROS bags) for the annotation panel.

One cv2.VideoCapture per video is kept open (a few, least recently used first out) because
opening a file costs far more than a seek; a capture is not thread-safe, so each has its own
lock. Reading frame i right after frame i-1 skips the seek (the common "next frame" case).
Encoded JPEGs of the last frames asked for are kept, so stepping back and forth is instant.
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from panotrack.pipeline.errors import InputError


@dataclass(frozen=True)
class VideoInfo:
    frames: int
    fps: float
    width: int
    height: int


class _Capture:
    def __init__(self, path: Path):
        self.path = path
        self.lock = threading.Lock()
        self.cap = cv2.VideoCapture(str(path))
        if not self.cap.isOpened():
            raise InputError(f"{path.name}: cannot be opened as a video")
        self.next_index = 0
        w = int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        if w <= 0 or h <= 0 or n <= 0:
            self.cap.release()
            raise InputError(f"{path.name}: the video reports no frames")
        self.info = VideoInfo(n, fps if np.isfinite(fps) and fps > 0 else 0.0, w, h)

    def read(self, index: int) -> np.ndarray | None:
        with self.lock:
            if index != self.next_index:
                self.cap.set(cv2.CAP_PROP_POS_FRAMES, index)
            ok, frame = self.cap.read()
            self.next_index = index + 1 if ok else -1
            return frame if ok else None

    def close(self) -> None:
        with self.lock:
            self.cap.release()


class _BagCapture:
    """The same for a ROS bag (pipeline.io.bag_source.BagSource): frame i is message i of its
    image topic; a message that does not decode has no frame."""

    def __init__(self, path: Path):
        from panotrack.pipeline.io.bag_source import BagSource

        self.path = path
        self.lock = threading.Lock()
        self.src = BagSource(path)  # InputError naming the bag when it cannot be read
        w, h = self.src.topic.size
        self.info = VideoInfo(int(self.src.frame_count), float(self.src.fps or 0.0), int(w), int(h))
        self.next_index = 0

    def read(self, index: int) -> np.ndarray | None:
        with self.lock:
            if index != self.next_index:
                self.src.seek(index)
            frame = next(self.src, None)
            self.next_index = -1 if frame is None else frame.index + 1
            return frame.image if frame is not None and frame.index == index else None

    def close(self) -> None:
        with self.lock:
            self.src.close()


def _open_capture(path: Path):
    from panotrack.pipeline.io.bag_source import is_bag

    return _BagCapture(path) if is_bag(path) else _Capture(path)


class FrameJpegs:
    """Frame metadata and JPEG frames of videos by path; safe to use from several threads."""

    def __init__(self, max_open: int = 4, max_cached_jpegs: int = 64, jpeg_quality: int = 92):
        self.max_open = max_open
        self.max_cached = max_cached_jpegs
        self.quality = jpeg_quality
        self._lock = threading.Lock()
        self._caps: OrderedDict[tuple[Path, float], _Capture] = OrderedDict()
        self._jpegs: OrderedDict[tuple[Path, float, int], bytes] = OrderedDict()

    def _capture(self, path: Path) -> _Capture:
        key = (path, path.stat().st_mtime)  # a re-rendered file is a new video
        with self._lock:
            cap = self._caps.get(key)
            if cap is not None:
                self._caps.move_to_end(key)
                return cap
        cap = _open_capture(path)
        with self._lock:
            if key in self._caps:  # another thread opened it meanwhile
                cap.close()
                return self._caps[key]
            self._caps[key] = cap
            while len(self._caps) > self.max_open:
                _, old = self._caps.popitem(last=False)
                old.close()
        return cap

    def info(self, path: Path) -> VideoInfo:
        return self._capture(path).info

    def jpeg(self, path: Path, index: int) -> bytes | None:
        """Frame `index` (0-based) as JPEG at full resolution; None past the end of the video."""
        cap = self._capture(path)
        key = (path, path.stat().st_mtime, index)
        with self._lock:
            if key in self._jpegs:
                self._jpegs.move_to_end(key)
                return self._jpegs[key]
        if index < 0 or index >= cap.info.frames:
            return None
        frame = cap.read(index)
        if frame is None:
            return None
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        if not ok:
            raise InputError(f"{path.name}: frame {index} could not be encoded")
        data = buf.tobytes()
        with self._lock:
            self._jpegs[key] = data
            while len(self._jpegs) > self.max_cached:
                self._jpegs.popitem(last=False)
        return data

    def close(self) -> None:
        with self._lock:
            caps = list(self._caps.values())
            self._caps.clear()
            self._jpegs.clear()
        for c in caps:
            c.close()
