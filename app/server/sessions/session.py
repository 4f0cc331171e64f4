"""One session: a worker thread runs the tracker on one source and publishes each frame result.

The base class holds what recorded and live sessions share: the worker and 3D-publisher threads,
run-time configuration, state and events, statistics. A failure never takes the app down: the
session records the message and its state ("error", "ended", "reconnecting") instead.

All control calls are thread-safe: they set a request under the session's condition variable
and the worker applies it between frames, so the processor is only ever touched by the worker.

Settings are kept as revisions (`settings`: each strategy + parameters, and the first frame
tracked with it), so the page can say which settings produced the frame it shows. A target
hand-over (`hand_over`) is applied before the next frame; the frame carries `target_handover`.
"""
from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError, PanotrackError
from panotrack.pipeline.types import FrameResult, Processor

from panotrack.app.server.sessions.broadcast import Broadcaster
from panotrack.app.server.heap import trim_heap

log = logging.getLogger("panotrack.server")

# Images of the last frames shown stay in memory: a browser asks for the panorama of the frame
# /ws/tracks told it about, and by then the tracker has usually moved on by a frame or two.
# Without them that request would decode the frame from the file again (a seek, on the event loop).
RECENT_IMAGES = 4
CLOSE_TIMEOUT_S = 10.0  # a deleted session's threads stop within this (they stop between frames)


ProcessorFactory = Callable[[str, dict], Processor]  # (strategy, params) -> processor


@dataclass
class Shown:
    """What a session currently shows."""

    index: int
    result: FrameResult
    image: np.ndarray | None


@dataclass
class SessionStats:
    processed: int = 0
    process_ms: float = 0.0  # EMA of the pipeline's wall time per frame
    publish_ms: float = 0.0  # EMA of what the server adds per frame (3D scene + stream)
    fps: float = 0.0  # EMA of processed frames per second
    dropped: int = 0  # live: frames never processed
    reconnects: int = 0
    scene_ms: float = 0.0  # EMA of one 3D view update (publisher thread, beside the tracker)
    scene_updates: int = 0  # frames drawn in the 3D view
    scene_skipped: int = 0  # frames the 3D view skipped because the next one was already there
    _last_t: float | None = None

    def add_scene(self, seconds: float, skipped: int) -> None:
        a = 0.2 if self.scene_updates > 5 else 1.0 / (self.scene_updates + 1)
        self.scene_ms += a * (seconds * 1000 - self.scene_ms)
        self.scene_updates += 1
        self.scene_skipped += skipped

    def add(self, process_s: float, publish_s: float) -> None:
        a = 0.2 if self.processed > 5 else 1.0 / (self.processed + 1)
        self.process_ms += a * (process_s * 1000 - self.process_ms)
        self.publish_ms += a * (publish_s * 1000 - self.publish_ms)
        now = time.perf_counter()
        if self._last_t is not None and now > self._last_t:
            self.fps += a * (1.0 / (now - self._last_t) - self.fps)
        self._last_t = now
        self.processed += 1


class Session:
    """Base: worker thread, control requests, results, listeners. Subclasses implement `_run`."""

    kind = "base"

    def __init__(
        self,
        source: str,
        processor_factory: ProcessorFactory,
        strategy: str,
        params: dict | None = None,
        *,
        on_frame: Callable[["Session", Shown], None] | None = None,
        label: str | None = None,
    ):
        if strategy not in STRATEGY_NAMES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGY_NAMES)}, not {strategy!r}")
        self.id = uuid.uuid4().hex[:8]
        self.source = source
        self.label = label or source
        self.strategy = strategy
        self.params = dict(params or {})
        self._factory = processor_factory
        self._processor: Processor | None = None
        self._pending_config = False
        self._pending_handover: tuple[int | None] | None = None  # (track id or None,) until applied
        # settings revisions: {"strategy", "params", "from_frame"}; the processor runs _applied_rev
        self.revisions: list[dict] = [{"strategy": strategy, "params": dict(self.params), "from_frame": None}]
        self._applied_rev = 0
        self.on_frame = on_frame
        self.state = "starting"
        self.message = ""
        self.stats = SessionStats()
        self.shown: Shown | None = None
        self.created = time.time()
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._publisher: threading.Thread | None = None
        self._close_lock = threading.Lock()
        self._worker_done = False
        self._abandoned = False
        self._shown_seq = 0
        self._recent: deque[tuple[int, np.ndarray]] = deque(maxlen=RECENT_IMAGES)
        self.broadcaster = Broadcaster()
        self.events: deque[tuple[float, str, str]] = deque(maxlen=50)  # (unix time, state, message)
        self.annotations = None  # pipeline.annotations.AnnotationSet of the source, when it has one

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> "Session":
        self._thread = threading.Thread(target=self._main, name=f"session-{self.id}", daemon=True)
        self._thread.start()
        if self.on_frame is not None:
            self._publisher = threading.Thread(target=self._publish_loop, name=f"session-{self.id}-3d", daemon=True)
            self._publisher.start()
        return self

    def close(self, timeout: float | None = None) -> bool:
        """Stop the worker and publisher threads (each between two frames) and release the model
        session, the cached frames and results; False when a thread is still running after
        `timeout` seconds (one frame that long): it then releases everything itself as it ends."""
        self._stop.set()
        self.broadcaster.publish(("closed", None))
        with self._cond:
            self._cond.notify_all()
        timeout = CLOSE_TIMEOUT_S if timeout is None else timeout
        deadline = time.monotonic() + timeout
        for th in (self._thread, self._publisher):
            if th is not None and th is not threading.current_thread():
                th.join(max(0.0, deadline - time.monotonic()))
        with self._close_lock:
            stopped = (self._thread is None or self._worker_done) and not (
                self._publisher is not None and self._publisher.is_alive() and self._publisher is not threading.current_thread())
            self._abandoned = not stopped
        if stopped:
            self._release()
            self._free()
        else:
            log.warning("session %s: still running %.0f s after it was closed (one frame takes that long); "
                        "it stops after that frame", self.id, timeout)
        return stopped

    def _free(self) -> None:
        """Drop what a closed session holds: the processor (its model session), images, results."""
        self._processor = None
        self._recent.clear()
        self.shown = None
        trim_heap()

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _main(self) -> None:
        try:
            self._processor = self._factory(self.strategy, self.params)
            self._run()
        except PanotrackError as exc:
            self._set_state("error", str(exc))
        except Exception as exc:  # a bug must not kill the server: report it on the session
            log.exception("session %s failed", self.id)
            self._set_state("error", f"internal error: {type(exc).__name__}: {exc}")
        finally:
            with self._close_lock:
                self._worker_done = True
                abandoned = self._abandoned
            if abandoned:  # closed while a frame ran longer than close() waited: release it here
                self._release_when_stopped()

    def _release_when_stopped(self) -> None:
        if self._publisher is not None and self._publisher is not threading.current_thread():
            self._publisher.join(CLOSE_TIMEOUT_S)
        self._release()
        self._free()

    def _release(self) -> None:  # subclasses close their sources
        pass

    # -- control (any thread) -------------------------------------------------------------------
    def configure(self, strategy: str | None = None, params: dict | None = None) -> None:
        """Change the strategy and/or main parameters; applied before the next processed frame."""
        if strategy is not None and strategy not in STRATEGY_NAMES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGY_NAMES)}, not {strategy!r}")
        with self._cond:
            if strategy is not None:
                self.strategy = strategy
            if params:
                self.params.update(params)
            rev = {"strategy": self.strategy, "params": dict(self.params), "from_frame": None}
            if len(self.revisions) > 1 and self.revisions[-1]["from_frame"] is None:
                self.revisions[-1] = rev  # the last change was never used: this one replaces it
            else:
                self.revisions.append(rev)
            self._pending_config = True
            self._cond.notify_all()

    def hand_over(self, track_id: int | None) -> None:
        """Make track `track_id` the target (None: release it) before the next frame."""
        with self._cond:
            self._pending_handover = (track_id,)
            self._cond.notify_all()

    def _apply_config(self) -> None:
        """Worker thread: hand the new strategy/params to the processor (keeping tracker state)."""
        with self._cond:
            if not self._pending_config:
                return
            self._pending_config = False
            rev = len(self.revisions) - 1
        self._use_revision(rev)

    def _use_revision(self, rev: int) -> None:
        """Worker thread: run the processor with settings revision `rev`."""
        r = self.revisions[rev]
        proc = self._processor
        if hasattr(proc, "configure"):
            proc.configure(strategy=r["strategy"], **r["params"])
        else:
            self._processor = self._factory(r["strategy"], r["params"])
        self._applied_rev = rev

    def _apply_handover(self) -> None:
        """Worker thread: a requested hand-over, or the reason it could not be made."""
        with self._cond:
            req, self._pending_handover = self._pending_handover, None
        if req is None:
            return
        if not hasattr(self._processor, "hand_over"):
            self._set_state(self.state, "this processor cannot hand the target over")
            return
        try:
            self._processor.hand_over(req[0])
        except InputError as exc:  # the track left between the request and this frame
            self._set_state(self.state, f"target not handed over: {exc}")

    def _process(self, image: np.ndarray, index: int, t: float) -> tuple[FrameResult, float]:
        self._apply_config()
        self._apply_handover()
        if self.revisions[self._applied_rev]["from_frame"] is None:
            self.revisions[self._applied_rev]["from_frame"] = int(index)
        t0 = time.perf_counter()
        result = self._processor.process(image, index, t)
        return result, time.perf_counter() - t0

    def _show(self, shown: Shown, process_s: float | None) -> None:
        """Publish a frame: hand it to the 3D-view thread and the stream (what the tracker's
        thread pays for this is `server_ms`; the 3D update runs beside it, `scene_ms`)."""
        t0 = time.perf_counter()
        if shown.image is not None:
            self._recent.append((shown.index, shown.image))
        self.shown = shown
        if self.broadcaster.has_subscribers:
            self.broadcaster.publish(("frame", shown.result))
        if process_s is not None:
            self.stats.add(process_s, time.perf_counter() - t0)
        with self._cond:
            self._shown_seq += 1
            self._cond.notify_all()

    def _publish_loop(self) -> None:
        """3D view updates off the tracker's thread: always the newest shown frame."""
        done = 0
        while not self._stop.is_set():
            with self._cond:
                if self._shown_seq == done:
                    self._cond.wait(0.5)
                seq, shown = self._shown_seq, self.shown
            if seq == done or shown is None:
                continue
            t0 = time.perf_counter()
            try:
                self.on_frame(self, shown)
            except Exception:
                log.exception("3D view update failed (session %s)", self.id)
            self.stats.add_scene(time.perf_counter() - t0, seq - done - 1)
            done = seq

    def _set_state(self, state: str, message: str = "") -> None:
        changed = (state, message) != (self.state, self.message)
        self.state, self.message = state, message
        if changed:
            self.events.append((time.time(), state, message))
            if message:
                log.info("session %s: %s: %s", self.id, state, message)
            self.broadcaster.publish(("status", self.info()))

    def _wait(self, seconds: float) -> None:
        with self._cond:
            if not self._stop.is_set():
                self._cond.wait(max(0.0, seconds))

    # -- queries -------------------------------------------------------------------------------
    def info(self) -> dict:
        s = self.stats
        return {
            "id": self.id,
            "kind": self.kind,
            "source": self.label,
            "state": self.state,
            "message": self.message,
            "strategy": self.strategy,
            "params": dict(self.params),
            "settings": [dict(r) for r in self.revisions],
            "frame": None if self.shown is None else self.shown.index,
            "processed": s.processed,
            "dropped": s.dropped,
            "reconnects": s.reconnects,
            "process_ms": round(s.process_ms, 2),
            "server_ms": round(s.publish_ms, 3),
            "scene_ms": round(s.scene_ms, 3),
            "scene_updates": s.scene_updates,
            "scene_skipped": s.scene_skipped,
            "fps": round(s.fps, 2),
            "events": [{"t": round(t, 3), "state": st, "message": m} for t, st, m in list(self.events)[-10:]],
            "timing_ms": {} if self.shown is None else {k: round(float(v), 2) for k, v in self.shown.result.timing_ms.items()},
        }

    def result_at(self, index: int | None) -> FrameResult | None:
        raise NotImplementedError

    def image_at(self, index: int | None) -> tuple[int, np.ndarray] | None:
        raise NotImplementedError

    def recent_image(self, index: int) -> np.ndarray | None:
        """The image of frame `index` if it was among the last RECENT_IMAGES shown (any thread)."""
        for i, img in reversed(list(self._recent)):  # list(): a snapshot, the worker appends meanwhile
            if i == index:
                return img
        return None

    def results(self) -> list[FrameResult]:
        raise NotImplementedError

    # recorded-only controls; live sessions refuse them with a clear message
    def play(self) -> None:
        raise InputError(f"session {self.id} is {self.kind}: play is not available")

    def pause(self) -> None:
        raise InputError(f"session {self.id} is {self.kind}: pause is not available")

    def step(self, n: int = 1) -> None:
        raise InputError(f"session {self.id} is {self.kind}: step is only for recorded sources")

    def seek(self, index: int) -> None:
        raise InputError(f"session {self.id} is {self.kind}: seek is only for recorded sources")

    def set_speed(self, speed: float) -> None:
        raise InputError(f"session {self.id} is {self.kind}: speed is only for recorded sources")

    def set_loop(self, on: bool) -> None:
        raise InputError(f"session {self.id} is {self.kind}: loop is only for recorded sources")
