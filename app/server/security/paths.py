"""Safe resolution of a user-given file name to a file under the configured data dirs.

Used by every route that opens a file by name (sessions, annotations). The contract:
`name` is relative (no drive, no leading "/"), has no ".." part, and after resolving symlinks the
file lies inside one of `settings.data_dirs`. Anything else is an InputError naming the field.
"""
from __future__ import annotations

import os
from pathlib import Path, PurePosixPath, PureWindowsPath

from panotrack.pipeline.errors import InputError

from panotrack.app.server.settings import Settings


NAME_MAX = 255  # bytes in one file name (Linux, macOS); longer is ENAMETOOLONG, never a file
MAX_PATH_CHARS = 4096


class PathNotAllowed(InputError):
    """The name points outside the data dirs (or is absolute / has '..')."""


class DataFileNotFound(InputError):
    """A well-formed name that is in no data dir."""


def resolve_data_path(name: str, settings: Settings, *, must_exist: bool = True, field: str = "path") -> Path:
    """`name` relative to a data dir -> absolute resolved Path inside that dir.

    The first data dir where the file exists wins; with must_exist=False the first data dir is
    used for a new file. Symlinks are resolved before the containment check, so a link pointing
    out of the data dirs is refused.
    """
    if not isinstance(name, str) or not name.strip():
        raise PathNotAllowed(f"{field}: empty file name")
    if "\x00" in name:
        raise PathNotAllowed(f"{field}: invalid character in file name")
    if len(name) > MAX_PATH_CHARS or any(len(os.fsencode(part)) > NAME_MAX for part in PurePosixPath(name).parts):
        raise PathNotAllowed(f"{field}: {name[:40]!r}... is too long (a file name is at most {NAME_MAX} bytes)")
    posix, win = PurePosixPath(name), PureWindowsPath(name)
    if posix.is_absolute() or win.is_absolute() or win.drive or name.startswith(("/", "\\")):
        raise PathNotAllowed(f"{field}: {name!r} must be relative to a data folder, not absolute")
    if ".." in posix.parts or ".." in win.parts:
        raise PathNotAllowed(f"{field}: {name!r} may not contain '..'")
    try:
        return _resolve(name, settings, must_exist, field)
    except OSError as exc:  # a loop of symlinks, a path too long once resolved
        raise PathNotAllowed(f"{field}: {name!r} cannot be opened ({exc.strerror or exc})") from None


def _resolve(name: str, settings: Settings, must_exist: bool, field: str) -> Path:
    for root in settings.data_dirs:
        candidate = (root / name).resolve()
        if not _inside(candidate, root):
            continue
        if candidate.exists() or not must_exist:
            return candidate
    if must_exist:
        # distinguish "outside" (a symlink escaping) from "not found" for a clear message
        for root in settings.data_dirs:
            if (root / name).exists() and not _inside((root / name).resolve(), root):
                raise PathNotAllowed(f"{field}: {name!r} points outside the data folders")
        raise DataFileNotFound(f"{field}: {name!r} not found in the data folders")
    raise PathNotAllowed(f"{field}: {name!r} points outside the data folders")


def _inside(path: Path, root: Path) -> bool:
    try:
        path.relative_to(root)
        return True
    except ValueError:
        return False
