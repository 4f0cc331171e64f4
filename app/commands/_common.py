"""Helpers shared by sub-commands: JSON printing, common options, the progress bar."""
from __future__ import annotations

import argparse
import json
import os
import sys


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print a machine-readable JSON result on stdout")


def add_model_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        metavar="PATH",
        default=None,
        help="ONNX pose model with the YOLO pose output layout (default: $PANOTRACK_MODEL, else the cache)",
    )


def print_json(obj) -> None:
    json.dump(obj, sys.stdout, indent=1)
    sys.stdout.write("\n")


def progress_bar(total: int | None, desc: str, quiet: bool = False):
    """A tqdm bar on stderr (frames done / total, rate, ETA), shown on a terminal or with
    PANOTRACK_PROGRESS=1, never with --json (quiet); `.update(n)` and `.write(text)` as tqdm's."""
    from tqdm import tqdm

    show = not quiet and (sys.stderr.isatty() or os.environ.get("PANOTRACK_PROGRESS") == "1")
    return tqdm(total=total, desc=desc, unit="frame", disable=not show, file=sys.stderr, dynamic_ncols=True,
                mininterval=0.5, smoothing=0.1)
