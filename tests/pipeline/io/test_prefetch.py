"""The pipelined frame loop (run_video with a reader thread): the same results in the same order
as the serial loop, no frame lost, the source's errors raised in the caller, the reader stopped."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from pipeline.io.sources import Frame
from pipeline.io.tracks_jsonl import run_video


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
