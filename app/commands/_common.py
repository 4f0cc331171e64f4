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


def add_roi_flags(parser: argparse.ArgumentParser) -> None:
    """ROI's bystander looks (docs/detection.md, "Bystanders in ROI")."""
    parser.add_argument("--looks", type=int, default=None, metavar="N",
                        help="ROI: extra crops per frame on bystanders and scan strips (0 = the paper's ROI; default 1)")
    parser.add_argument("--budget-ms", type=float, default=None, metavar="MS",
                        help="ROI: per-frame time budget of the whole pipeline; as many looks as fit (at most "
                             "detector.roi_looks_max) instead of a fixed number")


def roi_config(args, config):
    """`config` with the --looks / --budget-ms of `args`; InputError for bad values."""
    from dataclasses import replace

    from panotrack.pipeline.errors import InputError

    det = config.detector
    if args.looks is not None:
        if not 0 <= args.looks <= 16:
            raise InputError(f"--looks must be 0..16, got {args.looks}")
        det = replace(det, roi_looks=args.looks, roi_looks_max=max(det.roi_looks_max, args.looks))
    if args.budget_ms is not None:
        if not (args.budget_ms > 0 and args.budget_ms <= 10000):
            raise InputError(f"--budget-ms must be > 0 and <= 10000 ms, got {args.budget_ms}")
        det = replace(det, roi_budget_ms=float(args.budget_ms))
    return replace(config, detector=det)


# -- inference backend (README, Speed) ------------------------------------------------------------


def add_backend_flags(parser: argparse.ArgumentParser) -> None:
    from panotrack.pipeline.detection.backends import BACKEND_NAMES, PRECISION_NAMES

    # plain strings checked in backend_config: a bad value is one `panotrack: error:` line
    parser.add_argument("--backend", default=None, metavar="{" + ",".join(BACKEND_NAMES) + "}",
                        help="inference runtime (default: $PANOTRACK_BACKEND, else auto = the fastest that agrees with "
                             "onnxruntime fp32 on this machine, measured once and cached)")
    parser.add_argument("--precision", default="auto", metavar="{" + ",".join(PRECISION_NAMES) + "}",
                        help="inference precision where the backend has a choice (default auto; int8: OpenVINO on the model that "
                             "`panotrack model fetch` / `model check` quantised)")


def backend_config(args, detector=None):
    """`detector` (a DetectorConfig) with the --backend / --precision / $PANOTRACK_BACKEND choice;
    with auto, the choice is measured now if this machine and model have none cached yet (the
    check frames are rendered scenes), so every estimator the command builds finds it."""
    from dataclasses import replace

    from panotrack.pipeline.config import DetectorConfig
    from panotrack.pipeline.detection import backend_choice
    from panotrack.pipeline.detection.backends import BACKEND_NAMES, PRECISION_NAMES
    from panotrack.pipeline.errors import InputError

    from ..backend_check import check_frames

    detector = detector or DetectorConfig()
    backend = getattr(args, "backend", None) or detector.backend
    precision = getattr(args, "precision", None) or detector.precision
    if backend not in BACKEND_NAMES:
        raise InputError(f"--backend must be one of {', '.join(BACKEND_NAMES)}, not {backend!r}")
    if precision not in PRECISION_NAMES:
        raise InputError(f"--precision must be one of {', '.join(PRECISION_NAMES)}, not {precision!r}")
    backend_choice.resolve(backend, precision, getattr(args, "model", None), detector.threads, frames_fn=check_frames)
    return replace(detector, backend=backend, precision=precision)
