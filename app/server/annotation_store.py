"""Versioned, locked, atomic storage of annotation files: `annotations_dir/<video stem>.json`.

A save names the version it was based on. Under the file's lock (a threading lock for this
process and an fcntl lock on `annotations_dir/.locks/<stem>.lock` for other processes) the store
reads the current version; a different base version is a conflict (the caller answers 409 with
the current document); otherwise it writes version + 1 with a temp file + rename, so a reader or
a crash sees the old file or the new one, never a mix. An unchanged document is not rewritten.
"""
from __future__ import annotations

import fcntl
import json
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from pipeline.annotations import AnnotationSet, load_annotations, save_annotations
from pipeline.config import CameraConfig


class VersionConflict(Exception):
    """A save based on a stale version; `current` is the document now on disk."""

    def __init__(self, current: AnnotationSet, base_version: int):
        super().__init__(f"annotation file is at version {current.version}, the save was based on {base_version}")
        self.current = current
        self.base_version = base_version


@dataclass(frozen=True)
class SaveResult:
    document: AnnotationSet
    changed: bool


class AnnotationStore:
    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self._guard = threading.Lock()
        self._locks: dict[str, threading.Lock] = {}

    def path_for(self, stem: str) -> Path:
        return self.directory / f"{stem}.json"

    def exists(self, stem: str) -> bool:
        return self.path_for(stem).is_file()

    def load(self, stem: str, video: str) -> AnnotationSet:
        """The saved document, or an empty one at version 0 (not written until the first save)."""
        path = self.path_for(stem)
        if path.is_file():
            return load_annotations(path)
        return AnnotationSet(video=video, camera=CameraConfig(), version=0)

    def save(self, stem: str, doc: AnnotationSet, base_version: int) -> SaveResult:
        """Write `doc` as version base_version + 1, or raise VersionConflict."""
        path = self.path_for(stem)
        with self._locked(stem):
            current = load_annotations(path) if path.is_file() else AnnotationSet(video=doc.video, version=0)
            if current.version != base_version:
                raise VersionConflict(current, base_version)
            if path.is_file() and _same_content(current, doc):
                return SaveResult(current, False)
            doc.version = base_version + 1
            save_annotations(path, doc)
            return SaveResult(doc, True)

    @contextmanager
    def _locked(self, stem: str):
        with self._guard:
            lock = self._locks.setdefault(stem, threading.Lock())
        with lock:
            lock_dir = self.directory / ".locks"
            lock_dir.mkdir(parents=True, exist_ok=True)
            with open(lock_dir / f"{stem}.lock", "a+b") as fh:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
                try:
                    yield
                finally:
                    fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _same_content(a: AnnotationSet, b: AnnotationSet) -> bool:
    da, db = a.to_json(), b.to_json()
    da.pop("version", None)
    db.pop("version", None)
    return json.dumps(da, sort_keys=True) == json.dumps(db, sort_keys=True)

