"""Fan-out from session worker threads to asyncio WebSocket handlers.

A worker thread calls `publish(msg)`; each subscriber (one per WebSocket, on the server's event
loop) has a small bounded queue. A slow client never slows the worker: when its queue is full
the oldest message is dropped and counted, so a client always catches up on the newest frame.
"""
from __future__ import annotations

import asyncio
import threading
from dataclasses import dataclass, field


@dataclass(eq=False)
class Subscription:
    loop: asyncio.AbstractEventLoop
    queue: asyncio.Queue
    dropped: int = 0
    topics: frozenset = field(default_factory=frozenset)  # empty = everything

    def _put(self, msg) -> None:
        if self.queue.full():
            try:
                self.queue.get_nowait()
                self.dropped += 1
            except asyncio.QueueEmpty:
                pass
        self.queue.put_nowait(msg)


class Broadcaster:
    def __init__(self) -> None:
        self._subs: set[Subscription] = set()
        self._lock = threading.Lock()

    def subscribe(self, maxsize: int = 4) -> Subscription:
        """Call from a coroutine: the subscription delivers on the running loop."""
        sub = Subscription(asyncio.get_running_loop(), asyncio.Queue(maxsize=maxsize))
        with self._lock:
            self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            self._subs.discard(sub)

    @property
    def has_subscribers(self) -> bool:
        return bool(self._subs)

    def publish(self, msg) -> None:
        """Thread-safe; never blocks. Messages to a closed loop are discarded."""
        with self._lock:
            subs = list(self._subs)
        for sub in subs:
            try:
                sub.loop.call_soon_threadsafe(sub._put, msg)
            except RuntimeError:  # loop closed: the client is gone
                self.unsubscribe(sub)
