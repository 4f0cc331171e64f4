"""User-facing errors.

Anything a user can cause (a bad file, a bad value, a missing model) raises a subclass of
PanotrackError with a one-line message that names the file or field; the CLI prints it and exits
non-zero. Everything else is a bug and may show a traceback.
"""


from pathlib import Path


class PanotrackError(Exception):
    """A user's mistake or a missing resource, reported as one line."""


class ModelError(PanotrackError):
    """The pose model is missing, corrupt or has the wrong layout."""


class InputError(PanotrackError):
    """An input file or value is unreadable or invalid."""


class FrameSizeError(InputError):
    """A frame whose size does not fit the configured field of view."""


def first_line(exc: BaseException, limit: int = 160) -> str:
    """An exception's message as one line for a user error: its first line (at most `limit`
    characters), or its type's name when it has no message."""
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:limit]


def read_user_text(path: str | Path, what: str) -> str:
    """A user's text file -> its contents; InputError naming the file for every way reading fails."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a {what}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file ({what} expected)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
