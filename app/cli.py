"""The `panotrack` command.

Each sub-command lives in its own module under app/commands and exposes
`register(subparsers)`, which adds its parser and sets `func` (args -> exit code). A user's
mistake (PanotrackError) is printed as one line and exits 2; nothing a user does shows a traceback,
and a reader that closes the pipe early (`--json | head`) ends the command quietly (exit 141).
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from pipeline.errors import PanotrackError

from . import commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="panotrack",
        description="People detection and tracking in 360° equirectangular video for guiding robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        importlib.import_module(f"{commands.__name__}.{mod.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # here, so that a closed pipe is caught below, not at exit
        return code
    except BrokenPipeError:
        # `panotrack ... --json | head`: the reader has what it wanted; stop quietly, as a
        # command killed by SIGPIPE would (128 + 13), with nothing left to flush at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except PanotrackError as exc:
        print(f"panotrack: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("panotrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
