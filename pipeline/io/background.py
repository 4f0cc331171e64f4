"""Helpers for the outputs that run beside the tracker (bag writers, recorder, live publishers)."""
from __future__ import annotations

import os
import threading
from collections import deque


def lowest_priority() -> None:
    """The calling thread at nice 19 (Linux gives each thread its own priority), where the
    platform allows it: on a robot whose cores the tracker keeps busy, an output thread then
    takes their idle moments instead of the tracker's time."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass


class LatestQueue:
    """The frames a live publisher has yet to send: at most `size`; `put` never blocks and drops
    the oldest when full (-> True); `get` waits for one, and after `stop()` returns what is still
    queued, then None (so closing drains)."""

    def __init__(self, size: int):
        self.size = size
        self._items: deque = deque()
        self._cond = threading.Condition()
        self._stopped = False

    def put(self, item) -> bool:
        with self._cond:
            dropped = len(self._items) >= self.size
            if dropped:
                self._items.popleft()
            self._items.append(item)
            self._cond.notify()
            return dropped

    def get(self):
        with self._cond:
            while not self._items and not self._stopped:
                self._cond.wait()
            return self._items.popleft() if self._items else None

    def stop(self) -> None:
        with self._cond:
            self._stopped = True
            self._cond.notify_all()


class ClosesOrAborts:
    """`with` for a writer: `close()` when the block ends normally, `abort()` when it raises."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
