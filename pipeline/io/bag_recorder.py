"""A BagWriter on its own thread, so that recording a run costs the pipeline a queue put.

`write(result, image)` hands the frame to the recorder thread, which encodes the image (when
images are on: `encode_image(image, result) -> JPEG bytes`, default ros_messages.frame_jpeg),
converts and serialises the messages and writes them. A recording never drops a frame: when
the thread falls `queue_frames` frames behind, `write` waits for it (back-pressure, counted in
`waits`; one frame is a few ms of work against a pipeline frame of tens of ms).
The image passed to write() is read later, on the recorder thread: do not modify it after.

The thread runs at the lowest CPU priority (nice 19): on a robot whose cores the tracker keeps
busy it uses their idle moments (the tracker's single-threaded stages), and the queue absorbs
the frames it is behind meanwhile.

`close()` drains the queue and finishes the bag (atomic rename, bag_writer.py); an error on the
thread is raised again by the next write() or by close(), and the bag is then aborted.
"""
from __future__ import annotations

import os
import queue
import threading
from typing import Callable

import numpy as np

from ..types import FrameResult
from .bag_writer import BagWriter
from .background import ClosesOrAborts, lowest_priority
from .ros_messages import RosOutputOptions, frame_jpeg

ImageEncoder = Callable[[np.ndarray, FrameResult], bytes]
_DONE = object()


class BagRecorder(ClosesOrAborts):
    def __init__(self, path: str | os.PathLike, options: RosOutputOptions = RosOutputOptions(), *,
                 encode_image: ImageEncoder | None = None, queue_frames: int = 30):
        self.writer = BagWriter(path, options)  # refuses an existing target before anything runs
        self.options = options
        self._encode = encode_image or (lambda image, result: frame_jpeg(image, result, options))
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, int(queue_frames)))
        self._error: BaseException | None = None
        self.waits = 0  # writes that found the queue full (the recorder was behind)
        self._thread = threading.Thread(target=self._run, name="bag-recorder", daemon=True)
        self._thread.start()

    @property
    def path(self):
        return self.writer.path

    def write(self, result: FrameResult, image: np.ndarray | None = None) -> None:
        self._raise_if_failed()
        try:
            self._queue.put_nowait((result, image))
        except queue.Full:
            self.waits += 1
            self._queue.put((result, image))

    def close(self):
        """Write what is queued, finish the bag and return its path."""
        self._queue.put(_DONE)
        self._thread.join()
        if self._error is not None:
            self.writer.abort()
            self._raise_if_failed()
        return self.writer.close()

    def abort(self) -> None:
        self._queue.put(_DONE)
        self._thread.join()
        self.writer.abort()

    def summary(self) -> dict:
        return {**self.writer.summary(), "images": self.options.images, "recorder_waits": self.waits}

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise self._error

    def _run(self) -> None:
        lowest_priority()
        while True:
            item = self._queue.get()
            if item is _DONE:
                return
            if self._error is not None:
                continue  # keep taking frames so that write() never blocks on a dead thread
            result, image = item
            try:
                jpeg = self._encode(image, result) if self.options.images and image is not None else None
                self.writer.write_jpeg(result, jpeg)
            except BaseException as exc:  # raised again on the caller's thread
                self._error = exc
