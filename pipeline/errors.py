"""User-facing errors.

Anything a user can cause (a bad file, a bad value, a missing model) raises a subclass of
PanotrackError with a one-line message that names the file or field; the CLI prints it and exits
non-zero. Everything else is a bug and may show a traceback.
"""


class PanotrackError(Exception):
    """A user's mistake or a missing resource, reported as one line."""


class ModelError(PanotrackError):
    """The pose model is missing, corrupt or has the wrong layout."""


class InputError(PanotrackError):
    """An input file or value is unreadable or invalid."""


class FrameSizeError(InputError):
    """A frame whose size does not fit the configured field of view."""
