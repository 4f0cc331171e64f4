"""`panotrack bench-bag`: frames/s of the tracker on a ROS bag against the same frames as MP4, and
the overhead of --out-bag (with and without images) and of the live Foxglove server
(app/bench/bag_io.py; docs/robot.md, "Measured")."""
from __future__ import annotations

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import atomic_write_json

from ._common import add_json_flag, add_model_flag, print_json


def register(sub) -> None:
    p = sub.add_parser("bench-bag", help="cost of bag input, --out-bag and the Foxglove server on the tracker")
    p.add_argument("--scene", default="robot_turning", help="suite scene to use (default robot_turning; rendered once, cached)")
    p.add_argument("--strategy", choices=STRATEGY_NAMES, default="roi", help="detection strategy (default roi)")
    p.add_argument("--frames", type=int, default=100, metavar="N", help="frames per timed run (default 100)")
    p.add_argument("--repeats", type=int, default=5, metavar="K", help="interleaved runs of each configuration (default 5)")
    p.add_argument("--image-width", type=int, default=960, metavar="PX", help="width of the images in the bag and to Foxglove")
    p.add_argument("--configs", default=None, metavar="A,B", help="subset of mp4,bag,bag+out,bag+out+img,bag+foxglove")
    p.add_argument("--out", metavar="FILE", default=None, help="also write the JSON result to FILE")
    add_model_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from panotrack.app.bench.bag_io import CONFIGS, run_bench
    from panotrack.pipeline.scenes.suite import SUITE

    if args.scene not in SUITE:
        raise InputError(f"--scene: unknown scene {args.scene}; valid: {', '.join(SUITE)}")
    if args.frames < 1 or args.repeats < 1 or args.image_width < 64:
        raise InputError("--frames and --repeats must be >= 1, --image-width >= 64")
    configs = CONFIGS if args.configs is None else tuple(c.strip() for c in args.configs.split(",") if c.strip())
    bad = [c for c in configs if c not in CONFIGS]
    if bad or not configs:
        raise InputError(f"--configs: {', '.join(bad) or 'none given'}; choose from {', '.join(CONFIGS)}")
    log = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    doc = run_bench(args.scene, args.strategy, args.frames, args.repeats, args.image_width, args.model, configs, log)
    if args.out:
        atomic_write_json(args.out, doc)
    if args.json:
        print_json(doc)
    else:
        for key in ("read_ms_per_frame", "fps_median", "overhead_pct", "overhead_pct_paired", "out_bag_mb_per_minute"):
            print(f"{key}: {doc[key]}")
    return 0
