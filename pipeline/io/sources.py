"""Recorded frame sources: one image, a video file, a folder of frames (and, through
`open_source`, a ROS bag: bag_source.BagSource).

Every source is an iterator of `Frame(index, t, image)`: index is the 0-based position in the
source, t its time in seconds (index / fps), image an H x W x 3 BGR uint8 array. Live sources
(camera, RTSP) live with the server and use the same Frame type.

Bad input raises InputError with the file's name: missing, empty, not an image, not a video, no
readable frame. A bad frame in the middle (a corrupt JPEG in a folder, an undecodable video
frame) is skipped and counted in `source.skipped`; a video that stops more than
MAX_CONSECUTIVE_BAD frames before the length its header declares is truncated: InputError.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".webp", ".tif", ".tiff"}
FOLDER_DEFAULT_FPS = 30.0  # a folder of frames has no clock of its own
MAX_CONSECUTIVE_BAD = 5  # undecodable video frames in a row before the rest counts as missing


@dataclass
class Frame:
    index: int
    t: float
    image: np.ndarray


def _valid(image) -> bool:
    return isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[0] > 0 and image.shape[1] > 0


def _as_bgr(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image


def read_image(path: Path) -> np.ndarray | None:
    """The image at path as BGR uint8, or None when it cannot be decoded."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError:
        return None
    if data.size == 0:
        return None
    img = cv2.imdecode(data, cv2.IMREAD_COLOR)
    return img if _valid(img) else None


class FrameSource:
    """Base class: iterate to get frames; `skipped` counts bad frames passed over."""

    path: Path
    fps: float | None = None
    frame_count: int | None = None
    kind = "source"

    def __init__(self, path: Path):
        self.path = path
        self.skipped = 0

    def __iter__(self):
        return self

    def __next__(self) -> Frame:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def describe(self) -> dict:
        return {"path": str(self.path), "kind": self.kind, "frame_count": self.frame_count, "fps": self.fps, "skipped": self.skipped}


class ImageSource(FrameSource):
    """A single image: one frame at t = 0."""

    kind = "image"

    def __init__(self, path: Path):
        super().__init__(path)
        img = read_image(path)
        if img is None:
            raise InputError(f"{path} is not a readable image")
        self.image = _as_bgr(img)
        self.frame_count = 1
        self._done = False

    def __next__(self) -> Frame:
        if self._done:
            raise StopIteration
        self._done = True
        return Frame(0, 0.0, self.image)

    def seek(self, index: int) -> None:
        self._done = index > 0


class FolderSource(FrameSource):
    """Image files in a folder, in name order; unreadable ones are skipped and counted."""

    kind = "folder"

    def __init__(self, path: Path, fps: float | None = None):
        super().__init__(path)
        self.files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
        if not self.files:
            raise InputError(f"folder {path} holds no image files ({', '.join(sorted(IMAGE_SUFFIXES))})")
        self.fps = float(fps or FOLDER_DEFAULT_FPS)
        self.frame_count = len(self.files)
        self._pos = 0
        self._yielded = 0

    def __next__(self) -> Frame:
        while self._pos < len(self.files):
            i = self._pos
            self._pos += 1
            img = read_image(self.files[i])
            if img is None:
                self.skipped += 1
                continue
            self._yielded += 1
            return Frame(i, i / self.fps, _as_bgr(img))
        if self._yielded == 0 and self.skipped == len(self.files):
            raise InputError(f"folder {self.path}: none of its {len(self.files)} image files is readable")
        raise StopIteration

    def seek(self, index: int) -> None:
        self._pos = max(0, min(int(index), len(self.files)))


class VideoSource(FrameSource):
    """A video file through cv2.VideoCapture (FFmpeg)."""

    kind = "video"

    def __init__(self, path: Path, decode_threads: int | None = None):
        """decode_threads: FFmpeg's decoding threads (None: OpenCV's default, one per core). The
        pipelined frame loop asks for 1: its reader thread decodes on the one core the model
        leaves idle, and FFmpeg's frame threads would otherwise keep decoding in the background
        on both cores, beside the tracking and the model (the decoded pixels are the same)."""
        super().__init__(path)
        if decode_threads is None:
            self.cap = cv2.VideoCapture(str(path))
        else:
            self.cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG, [cv2.CAP_PROP_N_THREADS, int(decode_threads)])
        if not self.cap.isOpened():
            raise InputError(f"{path} cannot be opened as a video (unreadable, truncated or not a video)")
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and np.isfinite(fps) and fps > 0 else None
        n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.frame_count = n if n > 0 else None
        self._next = 0
        self._yielded = 0
        self._first: np.ndarray | None = None
        ok, img = self.cap.read()
        if not ok or not _valid(img):
            self.cap.release()
            raise InputError(f"{path} has no readable video frame (truncated or not a video)")
        self._first = img

    def _time(self, index: int) -> float:
        return index / (self.fps or FOLDER_DEFAULT_FPS)

    def __next__(self) -> Frame:
        if self._first is not None:
            img, self._first = self._first, None
            return self._emit(img)
        bad = 0
        while True:
            ok, img = self.cap.read()
            if ok and _valid(img):
                return self._emit(img)
            if self.frame_count is None or self._next >= self.frame_count:
                raise StopIteration  # the end
            # A frame that does not decode: step past it, unless the stream has really ended.
            bad += 1
            self.skipped += 1
            self._next += 1
            if bad >= MAX_CONSECUTIVE_BAD:
                missing = self.frame_count - self._next + bad
                if self._next >= self.frame_count:
                    raise StopIteration
                raise InputError(
                    f"{self.path} is truncated: no readable frame from frame {self._next - bad} on "
                    f"of {self.frame_count} (about {missing} frames missing)"
                )

    def _emit(self, img: np.ndarray) -> Frame:
        i = self._next
        self._next += 1
        self._yielded += 1
        return Frame(i, self._time(i), _as_bgr(img))

    def seek(self, index: int) -> None:
        """Continue from frame `index` (0-based)."""
        index = max(0, int(index))
        if self.frame_count is not None:
            index = min(index, self.frame_count)
        self._first = None
        self.cap.set(cv2.CAP_PROP_POS_FRAMES, index)
        self._next = index

    def close(self) -> None:
        self.cap.release()


def open_source(path: str | os.PathLike, fps: float | None = None, image_topic: str | None = None,
                decode_threads: int | None = None) -> FrameSource:
    """An image, a folder of images, a video file or a ROS bag (bag_source.BagSource: a rosbag2
    folder, .mcap, .db3 or ROS 1 .bag, frames from `image_topic` or the one panorama topic);
    InputError when it cannot be one. `image_topic` is refused for anything but a bag;
    `decode_threads` applies to a video file (VideoSource)."""
    from .bag_source import BagSource, is_bag  # rosbags loads only when a path needs it

    p = Path(path).expanduser()
    if not p.exists():
        raise InputError(f"input {p} not found")
    if is_bag(p):
        return BagSource(p, image_topic)
    if image_topic is not None:
        raise InputError(f"--image-topic {image_topic}: input {p} is not a ROS bag (a rosbag2 folder, .mcap, .db3 or .bag)")
    if p.is_dir():
        return FolderSource(p, fps)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise InputError(f"input {p} cannot be read ({exc.strerror})") from None
    if size == 0:
        raise InputError(f"input {p} is an empty file")
    if not os.access(p, os.R_OK):
        raise InputError(f"input {p} is not readable (permissions)")
    if p.suffix.lower() in IMAGE_SUFFIXES:
        return ImageSource(p)
    return VideoSource(p, decode_threads)
