"""The server's sessions (create / find / activate / delete).

Recorded and live sessions live in recorded_session.py and live_session.py, their shared base in
session.py; the names are re-exported here for callers that only need "a session".
"""
from __future__ import annotations

import logging
import threading

from panotrack.pipeline.errors import InputError, PanotrackError

from panotrack.app.server.sessions.live_session import LiveSession
from panotrack.app.server.sessions.recorded_session import RecordedSession
from panotrack.app.server.sessions.session import ProcessorFactory, Session, SessionStats, Shown  # noqa: F401  (re-exported)
from panotrack.app.server.settings import Settings

log = logging.getLogger("panotrack.server")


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
        # live robot outputs (robot_outputs.py): each gets the active session's shown frames,
        # `publish(session, result, image)`, and must never block (they queue and drop)
        self.sinks: list = []

    @property
    def factory(self) -> ProcessorFactory:
        if self._factory is None:
            from panotrack.app.server.sessions.processing import pipeline_factory

            self._factory = pipeline_factory(self.settings)
        return self._factory

    def open_startup_session(self) -> Session | None:
        """The session for `panotrack serve [SOURCE]`; a failure is kept and shown, not raised."""
        from panotrack.app.server.sessions.source_open import open_source_spec

        try:
            return self.create(open_source_spec(self.settings.source, self.settings, trusted=True),
                               autoplay=self.settings.autoplay)
        except PanotrackError as exc:
            self.startup_error = str(exc)
            log.error("panotrack: %s", exc)
            return None

    def create(self, opened, strategy: str | None = None, params: dict | None = None,
               autoplay: bool = True, realtime: bool = True) -> Session:
        """opened: source_open.OpenedSource (frames or live reader + label + annotations)."""
        strategy = strategy or self.settings.default_strategy
        if len(self._sessions) >= self.settings.max_sessions:
            _close_opened(opened)
            raise InputError(f"already {len(self._sessions)} sessions (the most this server runs at once); delete one first")
        kw = dict(on_frame=self._on_frame, label=opened.label)
        factory = self.factory
        odometry = getattr(opened, "odometry", None)
        if odometry is not None:  # a bag's own odometry keeps its tracks in the ground frame
            factory = lambda strategy, params, make=factory: make(strategy, params, odometry=odometry)  # noqa: E731
        if opened.live is not None:
            s: Session = LiveSession(opened.spec, opened.live, factory, strategy, params, **kw)
        else:
            s = RecordedSession(opened.spec, opened.frames, factory, strategy, params,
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

    def delete(self, session_id: str) -> bool:
        """Remove the session and stop it; False when its threads were still running after
        session.CLOSE_TIMEOUT_S (they stop, and release everything, after the frame they are on)."""
        s = self.get(session_id)
        with self._lock:
            self._sessions.pop(session_id, None)
            if self.active_id == session_id:
                self.active_id = next(iter(self._sessions), None)
        stopped = s.close()
        if self.scene is not None:
            self.scene.forget(s)
        return stopped

    def close_all(self) -> None:
        for s in self.list():
            s.close()
        with self._lock:
            self._sessions.clear()
            self.active_id = None

    def _on_frame(self, session: Session, shown: Shown) -> None:
        if session.id != self.active_id:
            return
        for sink in self.sinks:
            sink.publish(session, shown.result, shown.image)
        if self.scene is not None:
            self.scene.update(session, shown)


def _close_opened(opened) -> None:
    if opened.frames is not None:
        opened.frames.close()
    if opened.live is not None:
        opened.live.close()
