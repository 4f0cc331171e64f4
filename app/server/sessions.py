"""Sessions: one worker thread runs the tracker on one source and publishes each frame result.

Recorded sources (a video file, a folder of frames) play, pause, step, seek and change speed.
Every frame is processed exactly once and in order (the tracker has state); results are kept,
so showing an earlier frame again costs nothing. Seeking past the last processed frame processes
the frames in between first (without pacing). Live sources (camera, stream) always process the
newest frame; the ones that went by while the tracker was busy (or paused) are counted as
dropped. A source that fails never takes the app down: the session records the message and its
state ("error", "ended", "reconnecting"), and the worker thread ends or keeps retrying.

All control calls are thread-safe: they set a request under the session's condition variable
and the worker applies it between frames, so the processor is only ever touched by the worker.
"""
from __future__ import annotations

import bisect
import json
import logging
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from pipeline.errors import InputError, PanotrackError
from pipeline.types import FrameResult

from .broadcast import Broadcaster
from .settings import STRATEGIES, Settings

log = logging.getLogger("panotrack.server")

LIVE_RESULTS_KEPT = 2000  # a live session keeps this many recent results (for export)
MAX_SPEED = 16.0
MIN_SPEED = 1.0 / 16.0


class Processor(Protocol):
    """The per-frame work: pipeline.runner.TrackingPipeline has this shape."""

    def process(self, frame: np.ndarray, index: int, t: float) -> FrameResult: ...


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
        if strategy not in STRATEGIES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, not {strategy!r}")
        self.id = uuid.uuid4().hex[:8]
        self.source = source
        self.label = label or source
        self.strategy = strategy
        self.params = dict(params or {})
        self._factory = processor_factory
        self._processor: Processor | None = None
        self._pending_config = False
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
        self._shown_seq = 0
        self.broadcaster = Broadcaster()
        self.events: deque[tuple[float, str, str]] = deque(maxlen=50)  # (unix time, state, message)

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> "Session":
        self._thread = threading.Thread(target=self._main, name=f"session-{self.id}", daemon=True)
        self._thread.start()
        if self.on_frame is not None:
            self._publisher = threading.Thread(target=self._publish_loop, name=f"session-{self.id}-3d", daemon=True)
            self._publisher.start()
        return self

    def close(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self.broadcaster.publish(("closed", None))
        with self._cond:
            self._cond.notify_all()
        for th in (self._thread, self._publisher):
            if th is not None and th is not threading.current_thread():
                th.join(timeout)
        self._release()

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

    def _release(self) -> None:  # subclasses close their sources
        pass

    # -- control (any thread) -------------------------------------------------------------------
    def configure(self, strategy: str | None = None, params: dict | None = None) -> None:
        """Change the strategy and/or main parameters; applied before the next processed frame."""
        if strategy is not None and strategy not in STRATEGIES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, not {strategy!r}")
        with self._cond:
            if strategy is not None:
                self.strategy = strategy
            if params:
                self.params.update(params)
            self._pending_config = True
            self._cond.notify_all()

    def _apply_config(self) -> None:
        """Worker thread: hand the new strategy/params to the processor (keeping tracker state)."""
        with self._cond:
            if not self._pending_config:
                return
            self._pending_config = False
            strategy, params = self.strategy, dict(self.params)
        proc = self._processor
        if hasattr(proc, "configure"):
            proc.configure(strategy=strategy, **params)
        else:
            self._processor = self._factory(strategy, params)

    def _process(self, image: np.ndarray, index: int, t: float) -> tuple[FrameResult, float]:
        self._apply_config()
        t0 = time.perf_counter()
        result = self._processor.process(image, index, t)
        return result, time.perf_counter() - t0

    def _show(self, shown: Shown, process_s: float | None) -> None:
        """Publish a frame: hand it to the 3D-view thread and the stream (what the tracker's
        thread pays for this is `server_ms`; the 3D update runs beside it, `scene_ms`)."""
        t0 = time.perf_counter()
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


class RecordedSession(Session):
    """A video file or folder of frames: every frame processed once, in order, results cached.

    Frames are addressed by their index in the source (`FrameResult.frame`); a frame the source
    skipped as unreadable simply has no result. `seek(f)` past the processed part processes every
    frame up to f first.
    """

    kind = "recorded"

    def __init__(self, source: str, frames, processor_factory: ProcessorFactory, strategy: str, params=None,
                 *, autoplay: bool = True, speed: float = 1.0, realtime: bool = True, **kw):
        super().__init__(source, processor_factory, strategy, params, **kw)
        self.frames = frames  # frame_store.RecordedFrames (read_next, image_at, frame_count, fps)
        self._results: list[FrameResult] = []
        self._index: list[int] = []  # source frame index of each cached result (increasing)
        self._pos = -1  # position in the cache of the frame shown
        self.playing = autoplay
        self.speed = float(speed)
        self.realtime = realtime  # False: as fast as processing allows (benchmarks)
        self._target: int | None = None  # source frame to go to (seek/step), applied by the worker
        self._ended = False

    def info(self) -> dict:
        d = super().info()
        d.update({
            "playing": self.playing,
            "speed": self.speed,
            "fps_source": round(float(self.frames.fps), 3),
            "frame_count": self.frames.frame_count,
            "cached": len(self._results),
            "ended": self._ended,
        })
        return d

    # -- control -------------------------------------------------------------------------------
    def play(self) -> None:
        with self._cond:
            if self._ended and self._pos >= len(self._results) - 1:
                self._target = self._index[0] if self._index else 0  # again from the start (cached)
            self.playing = True
            self._cond.notify_all()

    def pause(self) -> None:
        with self._cond:
            self.playing = False
            self._cond.notify_all()

    def step(self, n: int = 1) -> None:
        with self._cond:
            self.playing = False
            if self._target is not None:
                base = self._target
                self._target = max(0, base + int(n))
            else:
                pos = max(0, self._pos + int(n))
                if pos < len(self._index):
                    self._target = self._index[pos]
                else:
                    last = self._index[-1] if self._index else -1
                    self._target = last + (pos - len(self._index) + 1)
            self._cond.notify_all()

    def seek(self, index: int) -> None:
        index = int(index)
        if index < 0:
            raise InputError(f"seek: frame must be >= 0, not {index}")
        n = self.frames.frame_count
        if n is not None and index >= n:
            raise InputError(f"seek: frame {index} is past the end ({n} frames)")
        with self._cond:
            self._target = index
            self._cond.notify_all()

    def set_speed(self, speed: float) -> None:
        speed = float(speed)
        if not (MIN_SPEED <= speed <= MAX_SPEED):
            raise InputError(f"speed must be between {MIN_SPEED:g} and {MAX_SPEED:g}, not {speed:g}")
        with self._cond:
            self.speed = speed
            self._cond.notify_all()

    # -- queries -------------------------------------------------------------------------------
    def _pos_of(self, frame: int) -> int | None:
        i = bisect.bisect_left(self._index, frame)
        return i if i < len(self._index) and self._index[i] == frame else None

    def result_at(self, index: int | None) -> FrameResult | None:
        if index is None:
            return None if self.shown is None else self.shown.result
        pos = self._pos_of(int(index))
        return None if pos is None else self._results[pos]

    def image_at(self, index: int | None) -> tuple[int, np.ndarray] | None:
        shown = self.shown
        if index is None or (shown is not None and index == shown.index):
            if shown is None or shown.image is None:
                return None
            return shown.index, shown.image
        if self._pos_of(int(index)) is None:
            return None
        img = self.frames.image_at(int(index))
        return None if img is None else (int(index), img)

    def results(self) -> list[FrameResult]:
        return list(self._results)

    # -- worker --------------------------------------------------------------------------------
    def _next_new(self) -> tuple[FrameResult, np.ndarray, float] | None:
        item = self.frames.read_next()
        if item is None:
            return None
        index, t, image = item
        result, dt = self._process(image, index, t)
        self._results.append(result)
        self._index.append(index)
        return result, image, dt

    def _show_pos(self, pos: int, image: np.ndarray | None, process_s: float | None) -> None:
        self._pos = pos
        frame = self._index[pos]
        if image is None:
            image = self.frames.image_at(frame)
        self._show(Shown(frame, self._results[pos], image), process_s)

    def _end(self) -> None:
        self._ended = True
        with self._cond:
            self.playing = False
        n = len(self._results)
        early = getattr(self.frames, "ended_early", None)
        if n == 0:
            self._set_state("error", f"SOURCE {self.label} delivered no readable frame" + (f": {early}" if early else ""))
        elif early:
            self._set_state("ended", f"the file ended early after {n} frames: {early}")
        else:
            self._set_state("ended", f"end of source after {n} frames")

    def _go_to(self, frame: int) -> None:
        """Show `frame`: from the cache, or by processing every frame up to it, in order."""
        if self._index and frame <= self._index[-1]:
            pos = bisect.bisect_left(self._index, frame)
            self._show_pos(pos, None, None)
            return
        got = None
        while not self._stop.is_set() and not self._ended:
            if not self._index or self._index[-1] < frame:
                self._set_state("seeking", f"processing frames up to {frame}")
            got = self._next_new()
            if got is None:
                self._end()
                break
            if self._index[-1] >= frame:
                break
            self.stats.add(got[2], 0.0)  # processed on the way, not shown
        if got is not None:
            self._show_pos(len(self._results) - 1, got[1], got[2])
        elif self._results:
            self._show_pos(len(self._results) - 1, None, None)

    def _run(self) -> None:
        self._set_state("playing" if self.playing else "paused")
        next_due = time.perf_counter()
        while not self._stop.is_set():
            with self._cond:
                target, self._target = self._target, None
                playing, speed = self.playing, self.speed
            if target is not None:
                self._go_to(target)
                if not self._ended or self._pos < len(self._results) - 1:
                    self._set_state("playing" if self.playing else "paused")
                continue
            if not playing:
                if not self._ended or self._pos < len(self._results) - 1:
                    self._set_state("paused")
                self._wait(1.0)
                continue
            if self.realtime and time.perf_counter() < next_due:
                self._wait(next_due - time.perf_counter())  # woken early by a command: look again
                continue
            nxt = self._pos + 1
            if nxt < len(self._results):  # replay from the cache
                self._show_pos(nxt, None, None)
            elif self._ended:
                with self._cond:
                    self.playing = False
                continue
            else:
                got = self._next_new()
                if got is None:
                    self._end()
                    continue
                self._show_pos(len(self._results) - 1, got[1], got[2])
                if self.state != "playing":
                    self._set_state("playing")
            if self.realtime:
                next_due = max(next_due + 1.0 / (self.frames.fps * speed), time.perf_counter() - 0.5)

    def _release(self) -> None:
        if not self.alive:
            self.frames.close()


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
        shown = self.shown  # a live session keeps only the image it shows now
        if shown is None or shown.image is None or (index is not None and index != shown.index):
            return None
        return shown.index, shown.image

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


class SessionManager:
    """The server's sessions, by id; one of them is shown in the 3D view (the active one)."""

    def __init__(self, settings: Settings, scene=None, processor_factory: ProcessorFactory | None = None):
        self.settings = settings
        self.scene = scene
        self._factory = processor_factory
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()
        self.active_id: str | None = None
        self.startup_error: str | None = None

    @property
    def factory(self) -> ProcessorFactory:
        if self._factory is None:
            from .processing import pipeline_factory

            self._factory = pipeline_factory(self.settings)
        return self._factory

    def open_startup_session(self) -> Session | None:
        """The session for `panotrack serve [SOURCE]`; a failure is kept and shown, not raised."""
        from .source_open import open_source_spec

        try:
            return self.create(open_source_spec(self.settings.source, self.settings, trusted=True))
        except PanotrackError as exc:
            self.startup_error = str(exc)
            log.error("panotrack: %s", exc)
            return None

    def create(self, opened, strategy: str | None = None, params: dict | None = None,
               autoplay: bool = True, realtime: bool = True) -> Session:
        """opened: source_open.OpenedSource (frames or live reader + label + annotations)."""
        strategy = strategy or self.settings.default_strategy
        kw = dict(on_frame=self._on_frame, label=opened.label)
        if opened.live is not None:
            s: Session = LiveSession(opened.spec, opened.live, self.factory, strategy, params, **kw)
        else:
            s = RecordedSession(opened.spec, opened.frames, self.factory, strategy, params,
                                autoplay=autoplay, realtime=realtime, **kw)
        s.annotations = opened.annotations
        with self._lock:
            self._sessions[s.id] = s
            self.active_id = s.id
        if self.scene is not None:
            self.scene.reset(s)
        return s.start()

    def get(self, session_id: str) -> Session:
        with self._lock:
            s = self._sessions.get(session_id)
        if s is None:
            raise KeyError(session_id)
        return s

    def list(self) -> list[Session]:
        with self._lock:
            return list(self._sessions.values())

    def active(self) -> Session | None:
        with self._lock:
            return self._sessions.get(self.active_id) if self.active_id else None

    def activate(self, session_id: str) -> Session:
        s = self.get(session_id)
        with self._lock:
            self.active_id = s.id
        if self.scene is not None:
            self.scene.reset(s)
            if s.shown is not None:
                self.scene.update(s, s.shown)
        return s

    def delete(self, session_id: str) -> None:
        s = self.get(session_id)
        with self._lock:
            self._sessions.pop(session_id, None)
            if self.active_id == session_id:
                self.active_id = next(iter(self._sessions), None)
        s.close()

    def close_all(self) -> None:
        for s in self.list():
            s.close()
        with self._lock:
            self._sessions.clear()
            self.active_id = None

    def _on_frame(self, session: Session, shown: Shown) -> None:
        if self.scene is not None and session.id == self.active_id:
            self.scene.update(session, shown)


def result_jsonl(results: list[FrameResult]) -> str:
    """Tracks JSONL (DESIGN.md): one frame result per line."""
    return "".join(json.dumps(r.to_json()) + "\n" for r in results)
