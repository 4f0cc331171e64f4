"""Live ROS 2 topics through a rosbridge server (`rosbridge_server`, ws://HOST:9090) with roslibpy.

The same topics and messages as the bag writer (ros_messages.py), advertised and published as
rosbridge JSON (uint8 arrays base64, as rosbridge encodes them). The caller's thread never
waits: `publish(result, image)` puts the frame in a queue of `queue_size` (1-2) and returns;
the newest frame wins, an older one still waiting is dropped and counted. The publisher thread
converts and sends; it drops (and counts) a frame while the bridge is not connected or while
the connection's send buffer is full (a slow link: Twisted pauses its producer, so frames do
not pile up in memory). roslibpy's reconnecting factory retries a lost bridge with exponential
backoff from `initial_delay_s` up to `max_delay_s`; topics are advertised again on each new
connection before anything is published on it.

The image passed to publish() is read later, on the publisher thread: do not modify it after.
"""
from __future__ import annotations

import base64
import threading

import numpy as np
import roslibpy
from twisted.internet import reactor

from ..errors import InputError
from ..types import FrameResult
from .background import LatestQueue
from .people_msgs import ros2_typestore
from .ros_messages import FrameMessages, RosOutputOptions, Topic

CONNECT_WAIT_S = 0.5  # first connection: how long the publisher thread waits before it starts dropping


def to_rosbridge(ts, value):
    """A rosbags message (or field value) -> rosbridge JSON values."""
    msgtype = getattr(value, "__msgtype__", None)
    if msgtype is not None:
        return {name: to_rosbridge(ts, getattr(value, name)) for name, _ in ts.fielddefs[msgtype][1]}
    if isinstance(value, np.ndarray):
        if value.dtype == np.uint8:
            return base64.b64encode(value.tobytes()).decode("ascii")
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [to_rosbridge(ts, v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class _SendWindow:
    """A Twisted push producer on the WebSocket transport: paused while its buffer is full."""

    def __init__(self):
        self.open = threading.Event()
        self.open.set()

    def pauseProducing(self) -> None:  # noqa: N802 (Twisted's names)
        self.open.clear()

    def resumeProducing(self) -> None:  # noqa: N802
        self.open.set()

    def stopProducing(self) -> None:  # noqa: N802
        self.open.set()


class RosbridgePublisher:
    """Publishes FrameResults to a rosbridge server from its own thread (module docstring)."""

    def __init__(self, url: str, options: RosOutputOptions = RosOutputOptions(), *, queue_size: int = 2,
                 initial_delay_s: float = 0.5, max_delay_s: float = 10.0):
        if not url.startswith(("ws://", "wss://")):
            raise InputError(f"rosbridge address {url!r} must be a WebSocket URL such as ws://robot:9090")
        if not 1 <= queue_size <= 2:
            raise InputError(f"rosbridge queue size must be 1 or 2, not {queue_size}")
        self.url = url
        self.ts = ros2_typestore()
        self.encoder = FrameMessages(self.ts, options)
        self.counts = {"queued": 0, "published": 0, "dropped_queue": 0, "dropped_disconnected": 0,
                       "dropped_slow": 0, "connects": 0, "disconnects": 0, "errors": 0}
        self.last_error: str | None = None
        self._queue = LatestQueue(queue_size)
        self._window = _SendWindow()
        # the Twisted transport: its producer API is what tells a slow bridge
        self.ros = roslibpy.Ros(url, transport="twisted")
        f = self.ros.factory
        f.initialDelay, f.maxDelay = float(initial_delay_s), float(max_delay_s)
        f.resetDelay()
        # Ros() has already asked for the connection; once the reactor runs (any earlier publisher
        # in this process started it) the connection can be ready before this line. Attaching on
        # the reactor thread, where 'ready' is emitted, makes "already ready, count it now" and
        # "count it when it comes" exclusive: every connection is counted exactly once.
        reactor.callFromThread(self._attach, f)
        self._topics: dict[str, roslibpy.Topic] = {
            t.name: roslibpy.Topic(self.ros, t.name, t.msgtype, queue_size=1, reconnect_on_close=False)
            for t in self.encoder.enabled()
        }
        self._thread = threading.Thread(target=self._run, name="rosbridge-publisher", daemon=True)
        self._thread.start()

    # -- the caller's side ----------------------------------------------------------------------
    def publish(self, result: FrameResult, image: np.ndarray | None = None) -> None:
        """Queue one frame; never blocks (a full queue drops its oldest frame)."""
        self.counts["dropped_queue"] += self._queue.put((result, image))
        self.counts["queued"] += 1

    @property
    def connected(self) -> bool:
        return bool(self.ros.is_connected)

    def stats(self) -> dict:
        return {**self.counts, "connected": self.connected, "last_error": self.last_error}

    def close(self, timeout: float = 5.0) -> None:
        """Stop the thread, stop reconnecting and close the connection (the reactor keeps running:
        Twisted cannot restart it in this process)."""
        self._queue.stop()  # the thread sends what is queued, then ends
        self._thread.join(timeout)
        reactor.callFromThread(self.ros.factory.stopTrying)
        if self.connected:
            try:
                self.ros.close(timeout)
            except roslibpy.core.RosTimeoutError:
                pass

    def __enter__(self) -> "RosbridgePublisher":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- connection events (on the reactor thread) --------------------------------------------------
    def _attach(self, factory) -> None:
        factory.on("ready", self._on_ready)
        factory.on("close", self._on_close)
        if factory._proto is not None:  # roslibpy keeps the ready protocol there (its on_ready reads it too)
            self._on_ready(factory._proto)

    def _on_ready(self, proto) -> None:
        self.counts["connects"] += 1
        self._window.open.set()
        proto.registerProducer(self._window, True)

    def _on_close(self, proto) -> None:
        self.counts["disconnects"] += 1
        self._window.open.set()

    # -- the publisher thread -------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self.ros.run(timeout=CONNECT_WAIT_S)
        except roslibpy.core.RosTimeoutError:
            pass  # the factory keeps trying; frames are dropped until it connects
        while True:
            item = self._queue.get()
            if item is None:  # stopped, and every queued frame sent
                return
            result, image = item
            if not self.connected:
                self.counts["dropped_disconnected"] += 1
            elif not self._window.open.is_set():
                self.counts["dropped_slow"] += 1
            else:
                self._send(result, image)

    def _send(self, result: FrameResult, image: np.ndarray | None) -> None:
        try:
            _, messages = self.encoder.frame(result, image)
            for topic, msg in messages:
                self._publish(topic, msg)
            self.counts["published"] += 1
        except Exception as exc:  # a bad frame must not end the thread; it is counted and shown
            self.counts["errors"] += 1
            self.last_error = f"{type(exc).__name__}: {exc}"

    def _publish(self, topic: Topic, msg) -> None:
        # Topic.publish advertises first when this connection has not advertised it yet
        self._topics[topic.name].publish(roslibpy.Message(to_rosbridge(self.ts, msg)))

