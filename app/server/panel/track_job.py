"""The panel's "Track" action: run the tracker over one whole video in a background thread and
write `annotations_dir/<stem>.tracks.jsonl` (the file prefill and score read).

The file appears only when every frame is done (pipeline.io.tracks_jsonl.TracksWriter: temp +
rename), so a half-tracked video is never scored. The loop is bounded by the video's length and
checks a stop event after each frame; `cancel()` ends it within one frame.
"""
from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Callable

from panotrack.pipeline.errors import PanotrackError
from panotrack.pipeline.io.sources import open_source
from panotrack.pipeline.io.tracks_jsonl import READER_DECODE_THREADS, TracksWriter, run_video


class TrackJob:
    def __init__(self, video: Path, out: Path, strategy: str, make_pipeline: Callable[[str], object]):
        self.video, self.out, self.strategy = video, out, strategy
        self._make = make_pipeline
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.state, self.message, self.done, self.total = "running", "", 0, None
        self.started = time.time()
        self._thread = threading.Thread(target=self._run, name=f"track-{video.name}", daemon=True)

    def start(self) -> "TrackJob":
        self._thread.start()
        return self

    def cancel(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self._thread.join(timeout)

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def info(self) -> dict:
        with self._lock:
            return {"state": self.state, "strategy": self.strategy, "done": self.done, "total": self.total,
                    "message": self.message, "tracks_file": self.out.name, "seconds": round(time.time() - self.started, 1)}

    def _set(self, **kw) -> None:
        with self._lock:
            for k, v in kw.items():
                setattr(self, k, v)

    def _run(self) -> None:
        try:
            src = open_source(self.video, decode_threads=READER_DECODE_THREADS)  # run_video's paced reader decodes
            self._set(total=src.frame_count)
            odometry = None
            if src.kind == "bag":  # its own odometry keeps the tracks in the ground frame, as `track BAG`
                from panotrack.pipeline.io.bag_odometry import read_bag_odometry

                odometry = read_bag_odometry(src.path, src.clock)
            pipe = self._make(self.strategy) if odometry is None else self._make(self.strategy, odometry)
            with TracksWriter(self.out) as out, src:
                def on_frame(result) -> None:
                    out.write(result)
                    self._set(done=out.frames)
                    if self._stop.is_set():
                        raise _Cancelled()

                n = run_video(pipe, src, on_frame)
                if n == 0:
                    raise PanotrackError(f"{self.video.name}: no frame could be read")
            self._set(state="done", message=f"{n} frames tracked with {self.strategy}")
        except _Cancelled:
            self._set(state="cancelled", message="cancelled")
        except PanotrackError as exc:
            self._set(state="error", message=str(exc))
        except Exception as exc:  # a bug in a stage: report it on the panel instead of dying silently
            self._set(state="error", message=f"{type(exc).__name__}: {exc}")


class _Cancelled(Exception):
    pass
