"""The pipelined frame loop (run_video with a reader thread): the same results in the same order
as the serial loop, no frame lost, the source's errors raised in the caller, the reader stopped."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from panotrack.pipeline.io.sources import Frame
from panotrack.pipeline.io.tracks_jsonl import run_video


class Recorder:
    """A processor that remembers what it saw and in which thread."""

    def __init__(self, slow_s: float = 0.0):
        self.seen: list[tuple[int, float, int]] = []
        self.threads: set[str] = set()
        self.slow_s = slow_s

    def process(self, image, index, t):
        if self.slow_s:
            time.sleep(self.slow_s)
        self.threads.add(threading.current_thread().name)
        self.seen.append((index, t, int(image[0, 0, 0])))
        return (index, int(image.sum()))


def frames(n: int, log: list | None = None):
    for i in range(n):
        if log is not None:
            log.append(i)
        yield Frame(i, i / 30.0, np.full((4, 6, 3), i % 256, np.uint8))


def reader_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "panotrack-reader"]


@pytest.mark.parametrize("depth", [1, 2, 5])
def test_pipelined_loop_gives_the_serial_loops_results_in_order(depth):
    serial, piped = Recorder(), Recorder()
    out_s, out_p = [], []
    assert run_video(serial, frames(40), out_s.append, prefetch=0) == 40
    assert run_video(piped, frames(40), out_p.append, prefetch=depth) == 40
    assert out_p == out_s == [(i, 4 * 6 * 3 * (i % 256)) for i in range(40)]
    assert piped.seen == serial.seen
    # the model side stays in the caller's thread (one estimator serves one thread)
    assert piped.threads == {threading.current_thread().name}
    assert reader_threads() == []


def test_the_reader_stays_at_most_depth_frames_ahead():
    read: list[int] = []
    pipe = Recorder(slow_s=0.01)
    ahead = []

    def on_frame(result):
        ahead.append(len(read) - (result[0] + 1))

    run_video(pipe, frames(30, read), on_frame, prefetch=2)
    # frames read but not yet processed: the queue (2) + the one the reader holds waiting to put
    assert max(ahead) <= 3 and len(read) == 30


def test_a_source_error_is_raised_in_the_caller_after_the_frames_before_it():
    def broken():
        yield from frames(3)
        raise OSError("disk gone at frame 3")

    pipe = Recorder()
    with pytest.raises(OSError, match="disk gone at frame 3"):
        run_video(pipe, broken(), prefetch=2)
    assert [s[0] for s in pipe.seen] == [0, 1, 2]
    assert reader_threads() == []


def test_max_frames_stops_the_reader_before_returning():
    read: list[int] = []
    pipe = Recorder()
    assert run_video(pipe, frames(1000, read), max_frames=5, prefetch=2) == 5
    assert [s[0] for s in pipe.seen] == [0, 1, 2, 3, 4]
    assert reader_threads() == []
    assert len(read) <= 5 + 3  # the reader got no further than its queue allows


def test_an_exception_of_the_consumer_stops_the_reader():
    pipe = Recorder()

    def fail_at_2(result):
        if result[0] == 2:
            raise RuntimeError("writer failed")

    with pytest.raises(RuntimeError, match="writer failed"):
        run_video(pipe, frames(1000), fail_at_2, prefetch=1)
    assert reader_threads() == []


class PacedRecorder(Recorder):
    """A processor that, like TrackingPipeline, says when the model is done with a frame
    (`model_done`) and prepares frames ahead (`prepare_frame`, on the reader thread)."""

    def __init__(self, log: list, fail_prepare_at: int | None = None):
        super().__init__()
        self.model_done = None
        self.log = log  # indices the source has yielded so far
        self.read_before_done: list[int] = []
        self.prepared: list = []
        self.prepare_threads: set[str] = set()
        self.fail_prepare_at = fail_prepare_at

    def prepare_frame(self, image):
        self.prepare_threads.add(threading.current_thread().name)
        if int(image[0, 0, 0]) == self.fail_prepare_at:
            raise ValueError("cannot prepare this one")
        return ("prepared", int(image[0, 0, 0]))

    def process(self, image, index, t, prepared=None):
        self.prepared.append(prepared)
        time.sleep(0.005)  # the model: the reader must not run ahead meanwhile
        self.read_before_done.append(len(self.log))
        if self.model_done is not None:
            self.model_done()
        return super().process(image, index, t)


@pytest.mark.parametrize("depth", [1, 2])
def test_the_reader_reads_one_more_frame_each_time_the_model_is_done(depth):
    read: list[int] = []
    pipe = PacedRecorder(read)
    out = []
    assert run_video(pipe, frames(12, read), out.append, prefetch=depth) == 12
    # while frame i was on the model, frames 0..i-1 had been released: at most depth + i read
    assert all(n <= depth + i for i, n in enumerate(pipe.read_before_done))
    assert [r[0] for r in out] == list(range(12))
    assert pipe.model_done is None  # the loop's hook is taken off again
    assert reader_threads() == []


def test_prepare_frame_runs_on_the_reader_and_its_result_reaches_process():
    pipe = PacedRecorder([])
    run_video(pipe, frames(6), prefetch=2)
    assert pipe.prepared == [("prepared", i) for i in range(6)]
    assert pipe.prepare_threads == {"panotrack-reader"}


def test_a_failing_prepare_frame_only_means_process_does_that_work_itself():
    pipe = PacedRecorder([], fail_prepare_at=3)
    out = []
    assert run_video(pipe, frames(6), out.append, prefetch=2) == 6
    assert pipe.prepared == [("prepared", 0), ("prepared", 1), ("prepared", 2), None, ("prepared", 4), ("prepared", 5)]
    assert [r[0] for r in out] == list(range(6))


def test_the_serial_loop_prepares_nothing_and_the_clock_adds_up():
    from panotrack.pipeline.io.tracks_jsonl import LoopClock

    pipe, clock = PacedRecorder([]), LoopClock()
    t0 = time.perf_counter()
    run_video(pipe, frames(5), lambda r: time.sleep(0.002), prefetch=0, clock=clock)
    wall = time.perf_counter() - t0
    assert pipe.prepared == [None] * 5
    assert clock.process >= 5 * 0.005 and clock.emit >= 5 * 0.002
    assert clock.read + clock.process + clock.emit <= wall and clock.decode == clock.read


def test_the_reader_thread_runs_at_a_lower_priority_than_the_caller():
    import os

    from panotrack.pipeline.io.tracks_jsonl import READER_NICE

    seen = []

    def source():
        for f in frames(3):
            seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))
            yield f

    mine = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    run_video(Recorder(), source(), prefetch=2)
    assert seen == [min(19, mine + READER_NICE)] * 3
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == mine  # the caller's own is untouched
