"""The tracks JSONL contract (DESIGN.md): its one writer, its one reader, and the loop that
produces it.

One JSON object per processed frame (`FrameResult.to_json`): `frame` (int >= 0), `t`,
`image_size` [W, H], `strategy`, `target_id`, `tracks` (each with `id`, `x`, `y`, `confirmed`,
`is_target`, `height`, `vx`, `vy`, `neck`, `ankle`, `box`, `keypoints`, ...) and `timing_ms`.

- `TracksWriter(path)`: each result one line, into a temp file beside `path` that takes the
  name only when the block ends without an exception (fsync, rename): a reader never sees half
  a run, and a failed run leaves any earlier file as it was. `tracks_text(results)`: the same
  lines as one string (a session's export).
- `read_tracks(path)` -> TrackLog: every line validated (only `frame`, `image_size`, `tracks`
  and each track's `id`, `x`, `y` are required); every problem an InputError naming the file,
  the line and the field. Lines become the shared `FrameResult` / `TrackOutput` values again.
- `run_video(pipeline, source, on_frame)`: every frame of a source through a pipeline, in order
  (the source decoded on a reader thread a frame or two ahead, so decoding overlaps the model).
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ..errors import InputError, read_user_text
from ..types import FrameResult, Processor, TrackOutput
from .atomic import AtomicOutput
from .sources import Frame


def track_line(result: FrameResult, with_detections: bool = False) -> str:
    """One result as its line (newline included)."""
    return json.dumps(result.to_json(with_detections=with_detections)) + "\n"


def tracks_text(results: Iterable[FrameResult]) -> str:
    return "".join(track_line(r) for r in results)


class TracksWriter:
    """`with TracksWriter(path) as out: out.write(result) ...`: the file appears at the end."""

    def __init__(self, path: str | os.PathLike, with_detections: bool = False):
        self.path = Path(path)
        self.with_detections = with_detections
        self.frames = 0
        self._out: AtomicOutput | None = None
        self._fh = None

    def __enter__(self) -> "TracksWriter":
        self._out = AtomicOutput(self.path)
        self._fh = open(self._out.tmp, "w", encoding="utf-8")
        return self

    def write(self, result: FrameResult) -> None:
        try:
            self._fh.write(track_line(result, self.with_detections))
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write ({exc.strerror or exc}); the file is unchanged") from None
        self.frames += 1

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self._fh.flush()
                os.fsync(self._fh.fileno())
        except OSError as err:  # a full disk: nothing under the final name, the old file intact
            exc_type = type(err)
            raise InputError(f"{self.path}: cannot write ({err.strerror or err}); the file is unchanged") from None
        finally:
            try:
                self._fh.close()
            except OSError:
                exc_type = exc_type or OSError
            self._out.__exit__(exc_type, exc, tb)  # an exception removes the temp file
        if exc_type is None:
            self._out.commit()


PREFETCH_FRAMES = 2  # frames decoded ahead of the pipeline (bounded: memory stays flat)
# FFmpeg threads for a video read by the pipelined loop's reader (sources.VideoSource): one,
# decoding only when the reader asks, on the core the model leaves free.
READER_DECODE_THREADS = 1
# The reader thread's niceness: where it and the model's threads (or the tracking) want the same
# core, they go first (measured on 2 cores: ego-motion right after the model 0.7-0.9 ms instead
# of 1.3-1.6 ms while the reader decodes, and more frames/s in each of three paired runs).
READER_NICE = 10


@dataclass
class LoopClock:
    """Where a frame loop's wall time went (seconds, summed over the frames): waiting for the
    next frame (`read`: all of decoding in the serial loop, only what the reader thread did not
    hide in the pipelined one), `process` (the pipeline) and `emit` (the caller's on_frame:
    writing the line, robot outputs)."""

    read: float = 0.0
    process: float = 0.0
    emit: float = 0.0
    decode: float = 0.0  # the source's own time, on whichever thread read it
    prepare: float = 0.0  # the pipeline's prepare_frame on the reader thread


def run_video(pipeline: Processor, source: Iterable[Frame], on_frame: Callable[[FrameResult], None] | None = None,
              max_frames: int | None = None, prefetch: int = PREFETCH_FRAMES, clock: LoopClock | None = None) -> int:
    """Feed the source's frames to `pipeline.process` in order, handing each result to `on_frame`
    (which may raise to stop: the writer around the loop then keeps nothing); at most
    `max_frames` frames. -> the number of frames processed. `clock` (if given) adds up where
    the time went (LoopClock).

    With prefetch >= 1 the source is read on a reader thread, up to `prefetch` frames ahead, and
    a pipeline with `prepare_frame(image)` has it called there too, the result handed to
    `process(..., prepared=...)` (TrackingPipeline: the ego-motion band and the downscaled frame
    or tiles, which depend on the frame alone). The reader is paced: it reads one more frame
    each time the pipeline says the model is done with the current one (a pipeline with a
    `model_done` attribute calls it from `process`; any other processor counts as done when
    `process` returns). On a machine whose cores the model fills, decoding and that
    preparation then run beside the single-threaded tracking, on the core the model left,
    instead of slowing the model down (FFmpeg and OpenCV release the GIL); the reader runs at a
    lower priority (READER_NICE), so where it still meets the model on a core, the model wins.
    Same frames, same order, none dropped: the queue blocks the reader instead. An exception of the source is
    raised here, in the caller's thread, after the frames before it were processed; when the
    loop stops early (max_frames, an exception) the reader is stopped and joined before this
    returns, so the caller may close the source. prefetch=0: the plain serial loop."""
    n = 0
    clk = clock if clock is not None else LoopClock()
    derive = getattr(pipeline, "prepare_frame", None)
    prefetcher = _Prefetcher(source, prefetch, derive and _safe(derive)) if prefetch > 0 else None
    hooked = prefetcher is not None and hasattr(pipeline, "model_done")
    if hooked:
        previous = pipeline.model_done
        pipeline.model_done = prefetcher.release
    try:
        with (prefetcher if prefetcher is not None else contextlib.nullcontext(source)) as frames:
            it = iter(frames)
            while True:
                t0 = time.perf_counter()
                try:
                    frame = next(it)
                except StopIteration:
                    break
                t1 = time.perf_counter()
                prepared = None
                if prefetcher is not None:
                    prefetcher.arm()
                    if derive is not None:
                        frame, prepared = frame
                if prepared is not None:
                    result = pipeline.process(frame.image, frame.index, frame.t, prepared=prepared)
                else:
                    result = pipeline.process(frame.image, frame.index, frame.t)
                if prefetcher is not None:
                    prefetcher.release()  # no-op when the pipeline already said so
                t2 = time.perf_counter()
                n += 1
                if on_frame is not None:
                    on_frame(result)
                t3 = time.perf_counter()
                clk.read += t1 - t0
                if prefetcher is None:
                    clk.decode += t1 - t0
                clk.process += t2 - t1
                clk.emit += t3 - t2
                if max_frames is not None and n >= max_frames:
                    break
    finally:
        if prefetcher is not None:
            clk.decode += prefetcher.read_s
            clk.prepare += prefetcher.derive_s
        if hooked:
            pipeline.model_done = previous
    return n


@dataclass
class RunTally:
    """What a run's summary reports of its frames: the per-stage timings, the confirmed track ids
    and the sequence of target ids (a change of target appends one)."""

    timings: dict[str, list[float]] = field(default_factory=dict)
    target_ids: list[int] = field(default_factory=list)
    track_ids: set[int] = field(default_factory=set)

    def add(self, result) -> None:
        for k, v in result.timing_ms.items():
            self.timings.setdefault(k, []).append(v)
        self.track_ids.update(tr.id for tr in result.tracks if tr.confirmed)
        if result.target_id is not None and (not self.target_ids or self.target_ids[-1] != result.target_id):
            self.target_ids.append(result.target_id)

    def model_share(self, wall_ms: float) -> dict:
        """The model's share of the run's wall time, 1 - that = the non-model share (decode,
        pre- and post-processing, ego-motion, tracking, writing, one-time compiles: all of it):
        {"model_ms_per_frame", "wall_ms_per_frame", "non_model_share"} (means, not medians)."""
        model = self.timings.get("detect_inference", [])
        if not model or wall_ms <= 0:
            return {}
        per = wall_ms / len(model)
        return {"model_ms_per_frame": round(float(np.mean(model)), 2), "wall_ms_per_frame": round(per, 2),
                "non_model_share": round(1.0 - float(np.sum(model)) / wall_ms, 3)}

    def stage_breakdown(self, clock: LoopClock, wall_ms: float) -> dict:
        """Mean ms per frame of each part of the wall time, adding up to `wall` (`track --json`'s
        `stage_ms_per_frame`): model (inference), detection_other (letterbox, crops, decoding the
        output, NMS, merge), egomotion, tracker, reid, pipeline_other (the rest of `process`:
        outputs, ROI's next crop), read_wait (waiting for a decoded frame), emit (the JSONL line,
        robot outputs), loop_other (what is left: the loop itself, one-time costs); and beside the
        sum, decode: the source's own time per frame (on the reader thread when prefetching)."""
        n = len(self.timings.get("total", []))
        if n == 0 or wall_ms <= 0:
            return {}

        def mean(key: str) -> float:
            return float(np.sum(self.timings.get(key, [0.0]))) / n

        model, detect = mean("detect_inference"), mean("detect")
        parts = {"model": model, "detection_other": detect - model, "egomotion": mean("egomotion"),
                 "tracker": mean("track"), "reid": mean("reid")}
        parts["pipeline_other"] = mean("total") - detect - parts["egomotion"] - parts["tracker"] - parts["reid"]
        parts["read_wait"] = clock.read * 1e3 / n
        parts["emit"] = clock.emit * 1e3 / n
        parts["loop_other"] = wall_ms / n - sum(parts.values())
        parts["wall"] = wall_ms / n
        parts["decode"] = clock.decode * 1e3 / n  # not a part of the sum: on the reader thread, overlapped
        return {k: round(v, 3) for k, v in parts.items()}

    def to_json(self) -> dict:
        return {
            "confirmed_tracks": len(self.track_ids),
            "target_ids": list(self.target_ids),
            "target_id_changes": max(0, len(self.target_ids) - 1),
            "timing_ms_median": {k: round(float(np.median(v)), 3) for k, v in self.timings.items()},
        }


def _lower_priority(nice: int) -> None:
    """Raise the calling thread's niceness by `nice` (Linux: per thread; elsewhere, or when
    refused, nothing happens)."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    except (AttributeError, OSError):
        pass


def _safe(prepare_frame: Callable) -> Callable:
    """Frame -> prepare_frame(frame.image), or None when that fails: `process` then does the work
    itself and reports any problem with the frame as it always does."""
    def derive(frame):
        try:
            return prepare_frame(frame.image)
        except Exception:
            return None
    return derive


class _Prefetcher:
    """Iterates `source` on a daemon thread into a bounded queue; iterating the prefetcher yields
    the same items in order and re-raises the source's exception where it happened. Pacing: the
    reader takes one token per item; it starts with `depth` and `release` gives one more, at most
    once per `arm` (run_video arms it for each frame)."""

    def __init__(self, source: Iterable, depth: int, derive: Callable | None = None):
        self._source = source
        self._derive = derive  # items become (item, derive(item)) when given
        self.derive_s = 0.0
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._tokens = threading.Semaphore(depth)
        self._armed = False
        self.read_s = 0.0  # time spent in the source (the reader thread's decoding)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="panotrack-reader", daemon=True)

    def __enter__(self) -> "_Prefetcher":
        self._thread.start()
        return self

    def arm(self) -> None:
        self._armed = True

    def release(self) -> None:
        """The consumer is done with the model for its current item: the reader may read one more."""
        if self._armed:
            self._armed = False
            self._tokens.release()

    def _put(self, item) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _token(self) -> bool:
        while not self._stop.is_set():
            if self._tokens.acquire(timeout=0.1):
                return True
        return False

    def _read(self) -> None:
        _lower_priority(READER_NICE)
        try:
            it = iter(self._source)
            while self._token():
                t0 = time.perf_counter()
                try:
                    item = next(it)
                except StopIteration:
                    self._put(("end", None))
                    return
                finally:
                    self.read_s += time.perf_counter() - t0
                if self._derive is not None:
                    t0 = time.perf_counter()
                    item = (item, self._derive(item))
                    self.derive_s += time.perf_counter() - t0
                if not self._put(("item", item)):
                    return
        except BaseException as exc:  # handed to the consumer, raised there
            self._put(("error", exc))

    def __iter__(self):
        while True:
            kind, item = self._queue.get()
            if kind == "end":
                return
            if kind == "error":
                raise item
            yield item

    def __exit__(self, exc_type, exc, tb) -> None:
        self._stop.set()
        self._tokens.release()  # wake a reader waiting for its next token
        while self._thread.is_alive():  # unblock a reader waiting on a full queue
            try:
                self._queue.get_nowait()
            except queue.Empty:
                pass
            self._thread.join(timeout=0.05)


@dataclass
class TrackLog:
    """A whole tracks file: frame index -> FrameResult, and where each frame was read."""

    path: str
    frames: dict[int, FrameResult]
    lines: dict[int, int] = field(default_factory=dict)  # frame -> 1-based line number
    image_size: tuple[int, int] = (0, 0)

    @property
    def strategy(self) -> str:
        for fr in self.frames.values():
            return fr.strategy
        return ""


def read_tracks(path: str | Path, keypoints: bool = False) -> TrackLog:
    """Read and validate a tracks JSONL file. keypoints: also keep each track's `keypoints` (the
    panel's prefill needs them; scoring does not)."""
    path = Path(path)
    text = read_user_text(path, "tracks file")
    return parse_tracks(text.splitlines(), str(path), keypoints)


def parse_tracks(lines, where: str = "tracks", keypoints: bool = False) -> TrackLog:
    frames: dict[int, FrameResult] = {}
    line_of: dict[int, int] = {}
    size: tuple[int, int] | None = None
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        f = f"{where}: line {n}"
        try:
            obj = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{f}: not valid JSON ({exc.msg})") from None
        fr = _frame(obj, f, keypoints)
        if fr.frame in frames:
            raise InputError(f"{f}: frame {fr.frame} already given on line {line_of[fr.frame]}")
        if size is None:
            size = fr.image_size
        elif fr.image_size != size:
            raise InputError(
                f"{f}: field 'image_size' is {fr.image_size[0]}x{fr.image_size[1]} but earlier lines say {size[0]}x{size[1]}"
            )
        frames[fr.frame] = fr
        line_of[fr.frame] = n
    if not frames:
        raise InputError(f"{where}: tracks file is empty (no frames)")
    return TrackLog(where, frames, line_of, size)


# -- one line -----------------------------------------------------------------------------


def _frame(obj, f: str, keypoints: bool) -> FrameResult:
    if not isinstance(obj, dict):
        raise InputError(f"{f}: each line must be a JSON object")
    frame = _int(obj, "frame", f)
    if frame < 0:
        raise InputError(f"{f}: field 'frame' must be >= 0")
    size = obj.get("image_size")
    if size is None:
        raise InputError(f"{f}: missing field 'image_size'")
    if (
        not isinstance(size, list)
        or len(size) != 2
        or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0 for s in size)
    ):
        raise InputError(f"{f}: field 'image_size' must be [width, height] in pixels")
    tracks = obj.get("tracks")
    if tracks is None:
        raise InputError(f"{f}: missing field 'tracks'")
    if not isinstance(tracks, list):
        raise InputError(f"{f}: field 'tracks' must be a list")
    target_id = obj.get("target_id")
    if target_id is not None and (isinstance(target_id, bool) or not isinstance(target_id, int)):
        raise InputError(f"{f}: field 'target_id' must be an integer or null")
    t = obj.get("t", 0.0)
    if not _is_num(t):
        raise InputError(f"{f}: field 't' must be a number")
    timing = obj.get("timing_ms") or {}
    if not isinstance(timing, dict) or not all(_is_num(v) for v in timing.values()):
        raise InputError(f"{f}: field 'timing_ms' must map stage names to numbers")
    outs: list[TrackOutput] = []
    seen: set[int] = set()
    for i, tr in enumerate(tracks):
        tf = f"{f}: tracks[{i}]"
        if not isinstance(tr, dict):
            raise InputError(f"{tf} must be an object")
        tid = _int(tr, "id", tf)
        if tid in seen:
            raise InputError(f"{tf}: track id {tid} appears twice in the frame")
        seen.add(tid)
        x, y = _num(tr, "x", tf), _num(tr, "y", tf)
        for key in ("is_target", "confirmed"):
            if key in tr and not isinstance(tr[key], bool):
                raise InputError(f"{tf}: field '{key}' must be true or false")
        outs.append(
            TrackOutput(
                id=tid,
                confirmed=bool(tr.get("confirmed", True)),
                is_target=bool(tr.get("is_target", False)),
                x=x,
                y=y,
                height=_opt(tr.get("height")),
                vx=_opt(tr.get("vx")),
                vy=_opt(tr.get("vy")),
                neck=_opt_px(tr.get("neck")),
                ankle=_opt_px(tr.get("ankle")),
                box=tuple(tr["box"]) if isinstance(tr.get("box"), list) and len(tr["box"]) == 4 else None,
                keypoints=_opt_keypoints(tr.get("keypoints")) if keypoints else None,
            )
        )
    return FrameResult(
        frame=frame,
        t=float(t),
        image_size=(size[0], size[1]),
        strategy=str(obj.get("strategy", "")),
        target_id=target_id,
        tracks=outs,
        timing_ms={k: float(v) for k, v in timing.items()},
    )


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _int(obj: dict, key: str, f: str) -> int:
    if key not in obj:
        raise InputError(f"{f}: missing field '{key}'")
    v = obj[key]
    if not _is_num(v) or (isinstance(v, float) and not v.is_integer()):
        raise InputError(f"{f}: field '{key}' must be an integer")
    return int(v)


def _num(obj: dict, key: str, f: str) -> float:
    if key not in obj:
        raise InputError(f"{f}: missing field '{key}'")
    v = obj[key]
    if not _is_num(v) or not math.isfinite(v):
        raise InputError(f"{f}: field '{key}' must be a finite number (metres)")
    return float(v)


def _opt(v) -> float:
    return float(v) if _is_num(v) else float("nan")


def _opt_px(v):
    if isinstance(v, list) and len(v) == 2 and all(_is_num(c) for c in v):
        return (float(v[0]), float(v[1]))
    return None


def _opt_keypoints(v) -> np.ndarray | None:
    """[[u, v, score] x 17] -> (17, 3) array; anything else (null, malformed) -> None."""
    if isinstance(v, list) and len(v) == 17 and all(isinstance(k, list) and len(k) == 3 and all(_is_num(c) for c in k) for k in v):
        return np.array(v, dtype=float)
    return None
