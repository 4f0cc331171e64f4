"""`panotrack bench-batch`: dataset throughput of `batch` (1 and 2 workers, Ray) against serial
`track` runs, and Ray's per-input overhead against the pool (app/bench/batch_throughput.py)."""
from __future__ import annotations

import tempfile
from pathlib import Path

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import atomic_write_json

from ._common import add_json_flag, print_json


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size {text}: expected WIDTHxHEIGHT, e.g. 1920x960") from None
    if w <= 0 or h <= 0:
        raise InputError(f"--size {text}: both sides must be positive")
    return w, h


def register(sub) -> None:
    p = sub.add_parser("bench-batch", help="dataset throughput of `batch` vs serial `track`; Ray's overhead vs the pool")
    p.add_argument("--size", default="1920x960", help="frame size of the rendered set (default 1920x960)")
    p.add_argument("--duration", type=float, default=3.0, help="seconds per scene (default 3)")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second of the scenes (default 10)")
    p.add_argument("--scenes", type=int, default=4, help="how many scenes of the suite (default 4)")
    p.add_argument("--tiny", type=int, default=16, help="tiny inputs for the overhead part (0 skips it; default 16)")
    p.add_argument("--strategy", choices=STRATEGY_NAMES, default="roi")
    p.add_argument("--no-ray", action="store_true", help="leave Ray out")
    p.add_argument("--work", metavar="DIR", default=None, help="where the set and the outputs go (default: a temp folder)")
    p.add_argument("--out", metavar="FILE", default=None, help="also write the JSON result to FILE")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from panotrack.app.bench.batch_throughput import DEFAULT_SCENES, bench_batch

    if not 1 <= args.scenes <= len(DEFAULT_SCENES):
        raise InputError(f"--scenes must be 1..{len(DEFAULT_SCENES)}")
    if args.tiny < 0 or args.tiny == 1:
        raise InputError("--tiny must be 0 or >= 2")
    if not (args.duration > 0 and args.fps > 0):
        raise InputError("--duration and --fps must be > 0")
    log = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    with tempfile.TemporaryDirectory(prefix="panotrack-bench-batch-") as tmp:
        work = Path(args.work) if args.work else Path(tmp)
        doc = bench_batch(work, DEFAULT_SCENES[: args.scenes], _size(args.size), args.duration, args.fps, args.tiny,
                          args.strategy, not args.no_ray, log)
    if args.out:
        atomic_write_json(args.out, doc)
    if args.json:
        print_json(doc)
    return 0
