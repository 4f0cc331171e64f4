"""Live sessions (camera, stream): always the newest frame; frames that went by while the tracker
was busy (or paused) are counted as dropped; outages are reported as the session's state."""
from __future__ import annotations

import time
from collections import deque

import numpy as np

from panotrack.pipeline.types import FrameResult

from panotrack.app.server.sessions.session import ProcessorFactory, Session, Shown

LIVE_RESULTS_KEPT = 2000  # a live session keeps this many recent results (for export)


class LiveSession(Session):
    """A camera or stream: always the newest frame; the rest are dropped and counted."""

    kind = "live"

    def __init__(self, source: str, live, processor_factory: ProcessorFactory, strategy: str, params=None,
                 *, no_frame_warn_s: float | None = None, **kw):
        super().__init__(source, processor_factory, strategy, params, **kw)
        self.live = live  # pipeline.live_sources.LiveSource
        self._results: deque[FrameResult] = deque(maxlen=LIVE_RESULTS_KEPT)
        self.paused = False
        self.no_frame_warn_s = live.stall_s if no_frame_warn_s is None else no_frame_warn_s

    def info(self) -> dict:
        d = super().info()
        st = self.live.stats
        d.update({"playing": not self.paused, "connected": self.live.connected, "received": st.received,
                  "source_status": self.live.status})
        return d

    def play(self) -> None:
        self.paused = False
        with self._cond:
            self._cond.notify_all()

    def pause(self) -> None:
        self.paused = True

    def result_at(self, index: int | None) -> FrameResult | None:
        if index is None or (self.shown is not None and index == self.shown.index):
            return None if self.shown is None else self.shown.result
        for r in reversed(self._results):
            if r.frame == index:
                return r
        return None

    def image_at(self, index: int | None) -> tuple[int, np.ndarray] | None:
        shown = self.shown  # a live session keeps only the images of the last frames it showed
        if index is None:
            return None if shown is None or shown.image is None else (shown.index, shown.image)
        img = self.recent_image(int(index))
        return None if img is None else (int(index), img)

    def results(self) -> list[FrameResult]:
        return list(self._results)

    def _run(self) -> None:
        self.live.start()
        started = time.monotonic()
        seen_outages = 0
        self._set_state("connecting", self.live.status)
        while not self._stop.is_set():
            frame = self.live.newest(timeout=min(0.5, max(0.05, self.no_frame_warn_s / 2)))
            self.stats.reconnects = self.live.stats.reconnects
            outages = len(self.live.outages)
            if outages > seen_outages and self.live.outages:
                seen_outages = outages  # however short the outage, the session says so
                if self.live.seconds_since_frame() is not None:  # never streamed yet: "waiting" says it
                    self._set_state("reconnecting", self.live.outages[-1])
            if frame is None:
                since = self.live.seconds_since_frame()
                waited = time.monotonic() - started if since is None else since
                if since is None and waited >= self.no_frame_warn_s:
                    self._set_state("waiting", f"no frame from {self.label} after {waited:.0f} s ({self.live.status})")
                elif not self.live.connected and since is not None:
                    self._set_state("reconnecting", self.live.status)
                elif since is not None and since >= self.no_frame_warn_s:
                    self._set_state("stalled", f"no frame for {since:.0f} s from {self.label}")
                continue
            if self.paused:
                self.stats.dropped = self.live.stats.dropped + (self.live.stats.delivered - self.stats.processed)
                self._set_state("paused", "live: frames are dropped while paused")
                continue
            result, dt = self._process(frame.image, frame.index, frame.t)
            self._results.append(result)
            # a frame is dropped if the reader replaced it, or if we took it but never processed it (paused)
            self.stats.dropped = self.live.stats.dropped + (self.live.stats.delivered - self.stats.processed - 1)
            self._show(Shown(frame.index, result, frame.image), dt)
            if self.state != "live":
                self._set_state("live", self.live.status)

    def _release(self) -> None:
        self.live.close()
