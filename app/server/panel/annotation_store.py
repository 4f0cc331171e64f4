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

from panotrack.pipeline.config import CameraConfig
from panotrack.pipeline.io.annotations import AnnotationSet, load_annotations
from panotrack.pipeline.io.atomic import atomic_write_text


class VersionConflict(Exception):
    """A save based on a stale version; `current` is the document now on disk."""

    def __init__(self, current: AnnotationSet, base_version: int):
        super().__init__(f"annotation file is at version {current.version}, the save was based on {base_version}")
        self.current = current
        self.base_version = base_version


@dataclass(frozen=True)
class SaveResult:
    document: dict  # the saved document as JSON (version included)
    changed: bool


@dataclass(frozen=True)
class _Known:
    """What a save needs to know of the file on disk, valid while its stat signature holds."""

    signature: tuple
    version: int
    content: str  # canonical JSON of the document without its version


class AnnotationStore:
    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self._guard = threading.Lock()
        self._locks: dict[str, threading.Lock] = {}
        self._known: dict[str, _Known] = {}

    def path_for(self, stem: str) -> Path:
        return self.directory / f"{stem}.json"

    def exists(self, stem: str) -> bool:
        try:
            return self.path_for(stem).is_file()
        except OSError:  # a name too long for the file system has no document
            return False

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
            known = self._current(stem, path)
            current_version = 0 if known is None else known.version
            if current_version != base_version:
                raise VersionConflict(load_annotations(path), base_version)
            body = doc.to_json()
            body.pop("version", None)
            content = _canonical(body)
            if known is not None and content == known.content:
                return SaveResult({"format": body.get("format"), "version": base_version, **body}, False)
            out = {"format": body.pop("format", None), "version": base_version + 1, **body}
            atomic_write_text(path, format_document(out))
            doc.version = base_version + 1
            self._known[stem] = _Known(_signature(path), base_version + 1, content)
            return SaveResult(out, True)

    def _current(self, stem: str, path: Path) -> _Known | None:
        """Version and content of the file on disk; parsed again only when the file changed."""
        if not path.is_file():
            return None
        sig = _signature(path)
        known = self._known.get(stem)
        if known is not None and known.signature == sig:
            return known
        cur = load_annotations(path)
        body = cur.to_json()
        body.pop("version", None)
        known = _Known(sig, cur.version, _canonical(body))
        self._known[stem] = known
        return known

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


def format_document(doc: dict) -> str:
    """JSON with one image / annotation per line: diff-friendly, and written by the C encoder
    (json's indent= falls back to the pure-Python one, ten times slower on a long video)."""
    lines = []
    items = list(doc.items())
    for i, (key, value) in enumerate(items):
        end = "," if i < len(items) - 1 else ""
        if isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            inner = ",\n".join("  " + json.dumps(x, allow_nan=False) for x in value)
            lines.append(f" {json.dumps(key)}: [\n{inner}\n ]{end}")
        else:
            lines.append(f" {json.dumps(key)}: {json.dumps(value, allow_nan=False)}{end}")
    return "{\n" + "\n".join(lines) + "\n}\n"


def _canonical(body: dict) -> str:
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _signature(path: Path) -> tuple:
    st = path.stat()
    return (st.st_ino, st.st_size, st.st_mtime_ns)
