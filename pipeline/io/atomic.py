"""Atomic file writes: a temp file in the same folder, fsync, then os.replace.

A reader (or a crash) sees either the old file or the new one, never half of either. Temp names
are unique per write (`.NAME.<pid>-<random>.tmp`, `.STEM.partial-<pid>-<random>.SUFFIX`), so two
runs writing the same file never share one; a temp file is removed on any exit that Python sees
(an error, Ctrl+C, SIGTERM through the CLI), and one left by a killed process (kill -9: its pid is
gone) is removed by the next write to the same file. A path that cannot be written (a folder, a
read-only place) is an InputError naming it, raised before any work is done where possible.
"""
from __future__ import annotations

import json
import os
import re
import secrets
import tempfile
from pathlib import Path
from typing import Any

from ..errors import InputError


def writable_target(path: str | os.PathLike, what: str = "output") -> Path:
    """`path` as a file that can be created or replaced; its folder is created. InputError otherwise."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path}: is a folder, not a file name")
    if len(os.fsencode(path.name)) > 255:
        raise InputError(f"{what} {path.name[:40]}...: the file name is over 255 bytes")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot create its folder ({exc.strerror or exc})") from None
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise InputError(f"{what} {path}: its folder {path.parent} is not writable")
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def clean_stale_temps(path: Path) -> list[Path]:
    """Remove the temp files of earlier writes to `path` whose process is gone (kill -9)."""
    removed = []
    pat = re.compile(r"^\." + re.escape(path.stem) + r"\.partial-(\d+)-[0-9a-f]+" + re.escape(path.suffix) + r"$|^\."
                     + re.escape(path.name) + r"\.(\d+)-[^.]+\.tmp$")
    try:
        names = os.listdir(path.parent)
    except OSError:
        return removed
    for name in names:
        m = pat.match(name)
        if m and not _pid_alive(int(m.group(1) or m.group(2))):
            try:
                os.unlink(path.parent / name)
                removed.append(path.parent / name)
            except OSError:
                pass
    return removed


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    path = writable_target(path)
    clean_stale_temps(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}-", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        # mkstemp makes the file 0600; a saved annotation or output is a normal user file
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):  # a full disk, a vanished folder: the old file is intact
            raise InputError(f"{path}: cannot write ({exc.strerror or exc}); the file is unchanged") from None
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> Path:
    """NaN and Infinity are never written (ValueError: a bug upstream, not a file to read back)."""
    return atomic_write_text(path, json.dumps(obj, indent=indent, allow_nan=False) + "\n")


class AtomicOutput:
    """A path to write to under a temp name; `commit()` renames it onto the final name.

    For writers that need a filename (cv2.VideoWriter): a half-written file never sits under the
    final name. Use as a context manager: an exception removes the temp file.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = writable_target(path)
        clean_stale_temps(self.path)
        # keep the suffix: writers such as cv2.VideoWriter choose the container from it
        self.tmp = self.path.with_name(f".{self.path.stem}.partial-{os.getpid()}-{secrets.token_hex(4)}{self.path.suffix}")

    def commit(self) -> Path:
        try:
            os.replace(self.tmp, self.path)
        except OSError as exc:
            self.discard()
            raise InputError(f"{self.path}: cannot write ({exc.strerror or exc})") from None
        return self.path

    def discard(self) -> None:
        try:
            self.tmp.unlink()
        except FileNotFoundError:
            pass

    def __enter__(self) -> "AtomicOutput":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.discard()
