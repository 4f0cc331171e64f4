"""Live robot outputs of the server: the shown session's frames to Foxglove and to rosbridge.

Each is a sink of SessionManager (`publish(session, result, image)`, called on the session's
3D-publisher thread with the frame the viewer shows, so Foxglove shows the same run as the viser
view); both only queue and return (pipeline.io.foxglove_live, pipeline.io.rosbridge).

Stamps: a ROS bag's own header stamps (its clock origin) for a bag session, else the wall clock
at the session's first frame plus the frame time t; they restart with each session shown.

Token rule: foxglove-sdk's WebSocket server cannot check a token, so it listens on 127.0.0.1
unless `--host` is loopback too; with `--host` off loopback (where the rest of the server needs
a token) it is refused with that reason. Reach it from another machine through an SSH tunnel.
"""
from __future__ import annotations

import logging
import threading
import time
from dataclasses import replace

from panotrack.pipeline.errors import InputError

from panotrack.app.server.settings import Settings, is_loopback

log = logging.getLogger("panotrack.server")


class SessionClock:
    """Stamp (ns) of a session's frame time t (module docstring), fixed per session."""

    def __init__(self):
        self._session_id: str | None = None
        self._origin = 0
        self._lock = threading.Lock()

    def origin_ns(self, session, result) -> tuple[int, bool]:
        """-> (origin, True when this is a new session)."""
        with self._lock:
            if session.id == self._session_id:
                return self._origin, False
            frames = getattr(session, "frames", None)
            clock = getattr(getattr(frames, "source", None), "clock", None)
            self._origin = int(clock.origin_ns) if clock is not None else time.time_ns() - round(float(result.t) * 1e9)
            self._session_id = session.id
            return self._origin, True


class FoxgloveSink:
    def __init__(self, settings: Settings):
        from panotrack.pipeline.io.foxglove_live import FoxglovePublisher

        host = foxglove_host(settings)
        self.publisher = FoxglovePublisher(host, int(settings.foxglove_port))
        self.host = host
        self.clock = SessionClock()

    def publish(self, session, result, image) -> None:
        origin, _ = self.clock.origin_ns(session, result)
        self.publisher.publish(result, image, origin + round(float(result.t) * 1e9))

    def stats(self) -> dict:
        return {"url": f"ws://{self.host}:{self.publisher.port}", **self.publisher.stats()}

    def close(self) -> None:
        self.publisher.close()


class RosbridgeSink:
    def __init__(self, settings: Settings):
        from panotrack.pipeline.io.ros_messages import RosOutputOptions
        from panotrack.pipeline.io.rosbridge import RosbridgePublisher

        self.options = RosOutputOptions()
        self.publisher = RosbridgePublisher(settings.rosbridge, self.options)
        self.clock = SessionClock()

    def publish(self, session, result, image) -> None:
        origin, new = self.clock.origin_ns(session, result)
        if new:
            # the encoder is read on the publisher thread; swapping the frozen options is one store
            self.publisher.encoder.options = replace(self.options, time_origin_ns=origin)
        self.publisher.publish(result, None)

    def stats(self) -> dict:
        return {"url": self.publisher.url, **self.publisher.stats()}

    def close(self) -> None:
        self.publisher.close()


def foxglove_host(settings: Settings) -> str:
    """Where the Foxglove server may listen (module docstring: the token rule)."""
    if is_loopback(settings.host):
        return settings.host
    raise InputError(
        f"--foxglove-port with --host {settings.host}: foxglove-sdk's WebSocket server cannot check the access token, "
        "so it only runs on loopback; serve with --host 127.0.0.1 and reach it through an SSH tunnel "
        f"(ssh -L {settings.foxglove_port}:127.0.0.1:{settings.foxglove_port} ROBOT)")


def start_sinks(settings: Settings) -> list:
    """The sinks the settings ask for (each InputError is a one-line start-up error)."""
    sinks: list = []
    try:
        if settings.foxglove_port is not None:
            sinks.append(FoxgloveSink(settings))
        if settings.rosbridge:
            sinks.append(RosbridgeSink(settings))
    except BaseException:
        close_sinks(sinks)
        raise
    return sinks


def close_sinks(sinks: list) -> None:
    for sink in sinks:
        try:
            sink.close()
        except Exception:  # shutting down: one sink failing to close must not keep the others open
            log.exception("closing a robot output failed")
