"""Live frame sources: a camera (`/dev/videoN` or an index) or an RTSP/HTTP stream URL.

A live source never queues: a reader thread keeps only the newest frame, and a consumer that is
busy when frames arrive gets the newest one next; the frames it never saw are counted as
`dropped`. A source that fails to open, stops delivering (no frame for `stall_s`) or ends is
closed and reopened with exponential backoff (`backoff_s` doubling up to `backoff_max_s`); its
`status` says what is going on, so a caller can show it. Nothing here raises into the caller's
thread once started; `close()` stops and joins the thread.

Frame numbering: `Frame.index` counts every frame the reader received (so gaps = dropped frames),
`Frame.t` is seconds since the first frame, on the monotonic clock.
"""
from __future__ import annotations

import os
import re
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ..errors import InputError
from .sources import Frame

URL_RE = re.compile(r"^(rtsp|rtsps|rtmp|http|https|udp|tcp)://", re.IGNORECASE)
DEVICE_RE = re.compile(r"^/dev/video(\d+)$")


class Capture(Protocol):
    """What the reader needs from an opened stream (cv2.VideoCapture has this shape)."""

    def read(self) -> tuple[bool, np.ndarray | None]: ...

    def release(self) -> None: ...


def is_live_spec(spec: str) -> bool:
    """True for a camera index ("0"), a /dev/videoN device or a stream URL."""
    s = str(spec).strip()
    return s.isdigit() or bool(DEVICE_RE.match(s)) or bool(URL_RE.match(s))


def describe(spec: str) -> str:
    """The spec with any password in a URL hidden (for status lines and logs)."""
    return re.sub(r"://([^:/@]+):([^@]+)@", r"://\1:***@", str(spec))


def open_cv2_capture(spec: str, timeout_s: float = 5.0) -> Capture | None:
    """Open a camera or stream with OpenCV (FFmpeg for URLs, V4L2 for devices); None on failure."""
    import cv2

    s = str(spec).strip()
    m = DEVICE_RE.match(s)
    if s.isdigit() or m:
        cap = cv2.VideoCapture(int(m.group(1)) if m else int(s), cv2.CAP_V4L2)
    else:
        if s.lower().startswith("rtsp"):
            # TCP: UDP RTSP drops whole frames on a busy network
            os.environ.setdefault("OPENCV_FFMPEG_CAPTURE_OPTIONS", "rtsp_transport;tcp")
        ms = int(timeout_s * 1000)
        cap = cv2.VideoCapture(s, cv2.CAP_FFMPEG, [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms])
    if not cap.isOpened():
        cap.release()
        return None
    return cap


@dataclass
class LiveStats:
    received: int = 0  # frames read from the stream
    delivered: int = 0  # frames handed to the consumer
    dropped: int = 0  # frames replaced by a newer one before the consumer took them
    reconnects: int = 0  # successful re-opens after the first open


class LiveSource:
    """Newest-frame reader for a camera or stream, with reconnect and backoff.

    open_fn(spec) -> Capture | None is injectable (tests use a fake); the default is OpenCV.
    """

    def __init__(
        self,
        spec: str,
        *,
        open_fn: Callable[[str], Capture | None] | None = None,
        backoff_s: float = 0.5,
        backoff_max_s: float = 8.0,
        stall_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        if not is_live_spec(spec):
            raise InputError(f"SOURCE {spec!r} is not a camera (/dev/videoN or an index) or a stream URL")
        self.spec = str(spec)
        self._open = open_fn or (lambda s: open_cv2_capture(s, timeout_s=stall_s))
        self.backoff_s = backoff_s
        self.backoff_max_s = backoff_max_s
        self.stall_s = stall_s
        self._clock = clock
        self.stats = LiveStats()
        self.status = f"connecting to {describe(self.spec)}"
        self.connected = False
        self._cond = threading.Condition()
        self._latest: Frame | None = None
        self._latest_taken = True
        self._t0: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_frame_at: float | None = None
        self.outages: list[str] = []  # one line per failed open / lost stream, in order (last 100)

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> "LiveSource":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=f"live-source:{describe(self.spec)}", daemon=True)
            self._thread.start()
        return self

    def close(self, timeout: float | None = None) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None:
            # a blocked read returns within the capture's read timeout (stall_s)
            self._thread.join(timeout if timeout is not None else self.stall_s + 2.0)
            self._thread = None

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # -- consumer ------------------------------------------------------------------------------
    def newest(self, timeout: float) -> Frame | None:
        """The newest frame not handed out yet, waiting up to `timeout` s; None if none came."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._latest_taken and not self._stop.is_set():
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            if self._latest_taken:
                return None
            self._latest_taken = True
            self.stats.delivered += 1
            return self._latest

    def seconds_since_frame(self) -> float | None:
        return None if self._last_frame_at is None else self._clock() - self._last_frame_at

    # -- reader thread ---------------------------------------------------------------------------
    def _run(self) -> None:
        delay = self.backoff_s
        opened_once = False
        while not self._stop.is_set():
            cap = None
            try:
                cap = self._open(self.spec)
            except Exception as exc:  # a driver error must not kill the reader
                self.status = f"cannot open {describe(self.spec)}: {exc}"
            if cap is None:
                self.connected = False
                if not self.status.startswith("cannot open"):
                    self.status = f"cannot open {describe(self.spec)}"
                self.status += f"; retrying in {delay:.1f} s"
                self._outage(self.status)
                self._stop.wait(delay)
                delay = min(delay * 2, self.backoff_max_s)
                continue
            if opened_once:
                self.stats.reconnects += 1
            opened_once = True
            self.connected = True
            self.status = f"streaming from {describe(self.spec)}"
            got_any = self._read_until_failure(cap)
            try:
                cap.release()
            except Exception:
                pass
            self.connected = False
            if self._stop.is_set():
                break
            if got_any:
                delay = self.backoff_s  # it worked for a while: start the backoff afresh
            self.status = f"stream {describe(self.spec)} lost; reconnecting in {delay:.1f} s"
            self._outage(self.status)
            self._stop.wait(delay)
            delay = min(delay * 2, self.backoff_max_s)
        self.status = "closed"

    def _outage(self, message: str) -> None:
        self.outages.append(message)
        del self.outages[:-100]

    def _read_until_failure(self, cap: Capture) -> bool:
        got_any = False
        opened_at = self._clock()
        while not self._stop.is_set():
            try:
                ok, image = cap.read()
            except Exception:
                ok, image = False, None
            now = self._clock()
            if not ok or image is None:
                # a capture that returns "no frame" repeatedly is a stall or an end
                since = now - (self._last_frame_at if got_any and self._last_frame_at else opened_at)
                if since >= self.stall_s or not got_any:
                    if not got_any:
                        self.status = f"{describe(self.spec)} opened but delivered no frame"
                    return got_any
                self._stop.wait(0.01)
                continue
            got_any = True
            self._last_frame_at = now
            if self._t0 is None:
                self._t0 = now
            with self._cond:
                if not self._latest_taken:
                    self.stats.dropped += 1
                self._latest = Frame(image=image, index=self.stats.received, t=now - self._t0)
                self._latest_taken = False
                self.stats.received += 1
                self._cond.notify_all()
        return got_any
