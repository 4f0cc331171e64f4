"""`panotrack bench-panel`: how fast the annotation panel's API answers (docs/panel.md); the
harness is app/bench/panel_api.py."""
from __future__ import annotations

from ._common import add_json_flag, print_json


def register(sub) -> None:
    p = sub.add_parser("bench-panel", help="time the annotation panel's API (frames, saves, interpolation)")
    p.add_argument("--width", type=int, default=1920)
    p.add_argument("--height", type=int, default=960)
    p.add_argument("--frames", type=int, default=300, help="video length (default 300 = 10 s at 30 fps)")
    p.add_argument("--repeat", type=int, default=15, help="samples per measurement")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from panotrack.app.bench.panel_api import bench_panel
    from panotrack.pipeline.errors import InputError

    if args.frames < 20 or args.width < 64 or args.height < 32:
        raise InputError("--frames must be >= 20 and the size at least 64x32")
    result = bench_panel(args.width, args.height, args.frames, args.repeat)
    if args.json:
        print_json(result)
    else:
        for k, v in result.items():
            print(f"{k:24s} {v}")
    return 0
