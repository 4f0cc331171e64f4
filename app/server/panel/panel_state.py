"""`PanelState`: what the annotation panel's routes share within one app (made in the app's
lifespan, kept on app.state and handed to the routes by `deps.get_panel`; never a module global,
so two apps never share it).

It holds the annotation store, the open videos' frame decoders, the tracks files read so far
(read again only when their mtime changes) and the running Track jobs (one per video stem), and
knows which of the server's sessions play which video: what is watched can be annotated.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from panotrack.pipeline.io.tracks_jsonl import TrackLog, read_tracks

from panotrack.app.server.panel.annotation_store import AnnotationStore
from panotrack.app.server.panel.frame_jpegs import FrameJpegs
from panotrack.app.server.panel.track_job import TrackJob

if TYPE_CHECKING:  # pragma: no cover
    from panotrack.app.server.sessions.manager import Session, SessionManager


@dataclass
class PanelState:
    store: AnnotationStore
    sessions: "SessionManager | None" = None  # the app's sessions: the videos they play are annotatable too
    frames: FrameJpegs = field(default_factory=FrameJpegs)
    tracks_cache: dict[Path, tuple[float, TrackLog]] = field(default_factory=dict)  # path -> (mtime, log)
    tracks_lock: threading.Lock = field(default_factory=threading.Lock)
    jobs: dict[str, TrackJob] = field(default_factory=dict)  # video stem -> its Track job
    jobs_lock: threading.Lock = field(default_factory=threading.Lock)

    def watched(self) -> "dict[str, Session]":
        """file name -> the recorded session playing that video file (the first one, by creation)."""
        out: dict[str, Session] = {}
        for sess in self.sessions.list() if self.sessions is not None else []:
            name = getattr(sess, "video", None)
            if name and name not in out:
                out[name] = sess
        return out

    def session_playing(self, path: Path) -> "Session | None":
        """A recorded session of the server playing this very file (its results can prefill)."""
        for sess in self.sessions.list() if self.sessions is not None else []:
            try:
                if getattr(sess, "kind", "") == "recorded" and Path(sess.source).resolve() == path:
                    return sess
            except (OSError, TypeError, ValueError):
                continue
        return None

    def tracks(self, path: Path) -> TrackLog:
        """The tracks file read (pipeline.io.tracks_jsonl.read_tracks; InputError when it cannot be),
        again only when it changes."""
        mtime = path.stat().st_mtime
        with self.tracks_lock:
            hit = self.tracks_cache.get(path)
            if hit and hit[0] == mtime:
                return hit[1]
        log = read_tracks(path, keypoints=True)
        with self.tracks_lock:
            self.tracks_cache[path] = (mtime, log)
        return log

    def job(self, stem: str) -> TrackJob | None:
        with self.jobs_lock:
            return self.jobs.get(stem)

    def close(self) -> None:
        """Stop tracking jobs and release the open videos (the app's shutdown calls this)."""
        with self.jobs_lock:
            jobs = list(self.jobs.values())
        for job in jobs:
            job.cancel()
        self.frames.close()
