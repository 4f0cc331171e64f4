"""Recorded sessions (a video file, a folder of frames): every frame processed exactly once and in
order (the tracker has state); results are kept, so showing an earlier frame again costs nothing.
Seeking past the last processed frame processes the frames in between first (without pacing).

A session made with autoplay=False waits on its first frame (processed and shown, so the 3D view
and the panorama are not empty) until someone asks it to play: `serve` opens its start-up video
that way, and the page starts it, so nobody arrives in the middle of the video. `played` says
whether it was ever asked; `loop` plays it again from the start (from the cache) at the end.

New settings or a target hand-over act on the frame shown, even one shown again from the cache:
the session goes back (state "retracking") to the tracker's state after the frame before it
(settings: the shown frame itself is tracked again with them) or after it (a hand-over), drops
the results after that point and tracks those frames again as they are played or sought. The
state is restored from a checkpoint (`snapshot()` of the processor, one every CHECKPOINT_EVERY
frames, at most MAX_CHECKPOINTS kept besides the one before the first frame) and the frames from
the checkpoint on are run again with the settings and hand-overs they had. So the 3D view, the
overlays and the controls agree on the frame shown; earlier frames keep the settings they were
tracked with, and `settings_runs` says which frames those are. A processor without snapshots
applies changes from the next new frame on and says so."""
from __future__ import annotations

import bisect
import time
from collections import deque

import numpy as np

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.bag_source import is_bag
from panotrack.pipeline.types import FrameResult

from panotrack.app.server.sessions.recorded_frames import VIDEO_EXT
from panotrack.app.server.sessions.session import ProcessorFactory, Session, Shown

MAX_SPEED = 16.0
MIN_SPEED = 1.0 / 16.0
CHECKPOINT_EVERY = 25  # frames between two checkpoints: going back replays at most this many
MAX_CHECKPOINTS = 400  # ~70 kB each (the visual-yaw keyframe dominates): ~28 MB for 10 000 frames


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
        self.frames = frames  # recorded_frames.RecordedFrames (read_next, image_at, frame_count, fps)
        self._results: list[FrameResult] = []
        self._index: list[int] = []  # source frame index of each cached result (increasing)
        self._pos = -1  # position in the cache of the frame shown
        self.playing = autoplay
        self.played = autoplay  # ever asked to play (the page starts a session nobody has)
        self.loop = False
        self.speed = float(speed)
        self.realtime = realtime  # False: as fast as processing allows (benchmarks)
        self._target: int | None = None  # source frame to go to (seek/step), applied by the worker
        self._ended = False
        if not autoplay:
            self._target = 0  # show the first frame, then wait
        self._revs: list[int] = []  # settings revision of each cached result
        self._checkpoints: dict[int, object] = {}  # cache position -> processor snapshot after it (-1: before any)
        self._redo: deque[tuple[int, float]] = deque()  # (frame, t) dropped by a going back: read again first
        self._rewind_to: int | None = None  # cache position to go back to (worker), from configure / hand_over

    @property
    def video(self) -> str | None:
        """The name of a video file or bag source (what the annotation panel calls it), else None."""
        path = getattr(self.frames, "path", None)
        if path is None:
            return None
        return path.name if path.suffix.lower() in VIDEO_EXT or is_bag(path) else None

    def info(self) -> dict:
        d = super().info()
        d.update({
            "video": self.video,
            "played": self.played,
            "loop": self.loop,
            "playing": self.playing,
            "speed": self.speed,
            "fps_source": round(float(self.frames.fps), 3),
            "frame_count": self.frames.frame_count,
            "cached": len(self._results),
            "ended": self._ended,
            "settings_runs": self.settings_runs(),
        })
        return d

    def settings_runs(self) -> list[list[int]]:
        """[first frame, last frame, settings revision] over the cached results."""
        runs: list[list[int]] = []
        for frame, rev in zip(list(self._index), list(self._revs)):
            if runs and runs[-1][2] == rev:
                runs[-1][1] = frame
            else:
                runs.append([frame, frame, rev])
        return runs

    def configure(self, strategy: str | None = None, params: dict | None = None) -> None:
        super().configure(strategy, params)
        with self._cond:  # the shown frame is tracked again with the new settings
            self._rewind_to = self._pos - 1 if self._rewind_to is None else min(self._rewind_to, self._pos - 1)

    def hand_over(self, track_id: int | None) -> None:
        super().hand_over(track_id)
        with self._cond:  # the hand-over follows the shown frame
            self._rewind_to = self._pos if self._rewind_to is None else min(self._rewind_to, self._pos)

    # -- control -------------------------------------------------------------------------------
    def play(self) -> None:
        with self._cond:
            if self._ended and self._pos >= len(self._results) - 1:
                self._target = self._index[0] if self._index else 0  # again from the start (cached)
            self.playing = self.played = True
            self._cond.notify_all()

    def set_loop(self, on: bool) -> None:
        with self._cond:
            self.loop = bool(on)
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
        img = self.recent_image(int(index))
        if img is None:  # shown longer ago (a seek back): read the file again
            img = self.frames.image_at(int(index))
        return None if img is None else (int(index), img)

    def results(self) -> list[FrameResult]:
        return list(self._results)

    # -- worker --------------------------------------------------------------------------------
    def _next_new(self) -> tuple[FrameResult, np.ndarray, float] | None:
        item = None
        while self._redo and item is None:  # frames a going back dropped: the sequential reader is past them
            index, t = self._redo.popleft()
            image = self.frames.image_at(index)
            item = None if image is None else (index, t, image)
        if item is None:
            item = self.frames.read_next()
        if item is None:
            return None
        index, t, image = item
        result, dt = self._process(image, index, t)
        self._results.append(result)
        self._index.append(index)
        self._revs.append(self._applied_rev)
        self._checkpoint(len(self._results) - 1)
        return result, image, dt

    def _checkpoint(self, pos: int) -> None:
        snap = getattr(self._processor, "snapshot", None)
        if snap is None or (pos >= 0 and pos % CHECKPOINT_EVERY != CHECKPOINT_EVERY - 1):
            return
        self._checkpoints[pos] = snap()
        while len(self._checkpoints) > MAX_CHECKPOINTS + 1:
            del self._checkpoints[min(k for k in self._checkpoints if k >= 0)]

    def _go_back(self) -> None:
        """Worker: the state after cache position `_rewind_to` (module docstring), if it is
        before the last processed frame; then the shown frame again, tracked anew when it was dropped."""
        with self._cond:
            back, self._rewind_to = self._rewind_to, None
        head = len(self._results) - 1
        if back is None or back >= head or back < -1:
            return
        shown = self._index[self._pos] if self._pos >= 0 else None
        base = max((k for k in self._checkpoints if k <= back), default=None)
        if base is None:
            self._set_state(self.state, f"cannot go back to frame {self._index[back] if back >= 0 else 0} here: "
                                        f"the change applies from frame {self._index[head] + 1} on")
            return
        self._set_state("retracking", f"re-tracking from frame {self._index[back + 1]}")
        with self._cond:
            pending, self._pending_config = self._pending_config, False
            handover, self._pending_handover = self._pending_handover, None
        self._processor.restore(self._checkpoints[base])
        self._applied_rev = self._revs[base] if base >= 0 else 0
        for q in range(base + 1, back + 1):  # the same frames with the settings and hand-overs they had
            if self._revs[q] != self._applied_rev:
                self._use_revision(self._revs[q])
            handed = self._results[q].extra.get("target_handover")
            if handed is not None:
                self._processor.hand_over(handed["to"])
            image = self.frames.image_at(self._index[q])
            if image is not None:
                self._processor.process(image, self._index[q], self._results[q].t)
        dropped = [(self._index[q], self._results[q].t) for q in range(back + 1, head + 1)]
        self._redo = deque(dropped + list(self._redo))
        del self._results[back + 1:], self._index[back + 1:], self._revs[back + 1:]
        for k in [k for k in self._checkpoints if k > back]:
            del self._checkpoints[k]
        self._ended = False
        with self._cond:
            self._pending_config = self._pending_config or pending
            if handover is not None and self._pending_handover is None:
                self._pending_handover = handover
        self._pos = min(self._pos, back)
        if shown is not None:
            self._go_to(shown)  # the shown frame, when dropped, is tracked again now

    def _show_pos(self, pos: int, image: np.ndarray | None, process_s: float | None) -> None:
        self._pos = pos
        frame = self._index[pos]
        if image is None:
            image = self.frames.image_at(frame)
        self._show(Shown(frame, self._results[pos], image), process_s)

    def _end(self) -> None:
        self._ended = True
        with self._cond:
            self.playing = self.playing and self.loop and bool(self._results)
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
        self._checkpoint(-1)
        next_due = time.perf_counter()
        while not self._stop.is_set():
            if self._rewind_to is not None:
                self._go_back()
                self._set_state("playing" if self.playing else "paused")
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
                if self.loop and self._results:
                    self._show_pos(0, None, None)
                    self._set_state("playing", "looping: again from the start")
                else:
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

    def _release(self) -> None:  # the worker has stopped (Session.close)
        self.frames.close()

    def _free(self) -> None:
        for kept in (self._results, self._index, self._revs, self._checkpoints, self._redo):
            kept.clear()
        super()._free()
