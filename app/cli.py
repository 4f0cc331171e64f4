"""The `panotrack` command.

Each sub-command lives in its own module under app/commands and exposes
`register(subparsers)`, which adds its parser and sets `func` (args -> exit code). A user's
mistake (PanotrackError, a bad flag) is printed as one line `panotrack: error: ...` and exits 2;
nothing a user does shows a traceback, and a reader that closes the pipe early (`--json | head`)
ends the command quietly (exit 141). A bug is one line too (exit 1; PANOTRACK_DEBUG=1 shows its
traceback). SIGTERM ends a command like Ctrl+C, so its temp files are removed (pipeline/io/atomic.py).
"""
from __future__ import annotations

import os

# FFmpeg's and OpenCV's own chatter about a damaged frame or a missing codec goes nowhere by default
# (panotrack reports skipped frames itself); set before cv2 is first imported, and only if unset.
os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

import argparse  # noqa: E402
import importlib  # noqa: E402
import pkgutil  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402

from panotrack.pipeline.errors import PanotrackError  # noqa: E402

from . import commands  # noqa: E402


class Parser(argparse.ArgumentParser):
    """argparse with its mistakes said in one line like every other (the usage stays in --help)."""

    def error(self, message: str):
        self.exit(2, f"panotrack: error: {self.prog.removeprefix('panotrack ')}: {message} (see {self.prog} --help)\n"
                  if self.prog != "panotrack" else f"panotrack: error: {message} (see panotrack --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="panotrack",
        description="People detection and tracking in 360° equirectangular video for guiding robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for mod in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        importlib.import_module(f"{commands.__name__}.{mod.name}").register(sub)
    return parser


def _terminate(signum, frame):  # SIGTERM: unwind like Ctrl+C (temp files removed, outputs untouched)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (a test calling main): leave signals alone
        previous = None
    try:
        return _run(args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args) -> int:
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, so that a closed pipe or a full disk is caught below, not at exit
        return code
    except BrokenPipeError:
        # `panotrack ... --json | head`: the reader has what it wanted; stop quietly, as a
        # command killed by SIGPIPE would (128 + 13), with nothing left to flush at exit
        _quiet_stdout()
        return 141
    except PanotrackError as exc:
        print(f"panotrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("panotrack: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # stdout on a full disk (> /dev/full), a file vanishing under us
        _quiet_stdout()
        where = f" {exc.filename}" if getattr(exc, "filename", None) else " the output"
        print(f"panotrack: error: cannot write{where} ({exc.strerror or exc})", file=sys.stderr)
        return 2
    except MemoryError:
        print("panotrack: error: out of memory (a smaller input size, fewer frames or --max-frames)", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: still one line, the traceback on request
        if os.environ.get("PANOTRACK_DEBUG"):
            raise
        print(f"panotrack: error: internal error ({type(exc).__name__}: {exc}); PANOTRACK_DEBUG=1 shows where",
              file=sys.stderr)
        return 1


def _quiet_stdout() -> None:
    """Nothing left in stdout's buffer to fail again when the interpreter flushes it at exit."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
