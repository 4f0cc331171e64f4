"""`panotrack bench-track`: the tracker's benchmarks on the observation simulator (docs/tracker.md).

(a) seam sweep: the seam_crossings scene over N seeds, ID switches at seam crossings;
(b) timing: the tracking step (predict, associate, update) and re-id for 5 people, both backends;
(c) GNN vs greedy association, and with vs without ego-motion, over the scene suite.
"""
from __future__ import annotations

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import atomic_write_json

from ._common import add_json_flag, print_json


def register(sub) -> None:
    p = sub.add_parser("bench-track", help="tracker benchmarks on the observation simulator")
    p.add_argument("--seeds", type=int, default=100, help="seeds of the seam sweep (default 100)")
    p.add_argument("--compare-seeds", type=int, default=2, help="seeds per scene for the comparisons (default 2)")
    p.add_argument("--scenes", default=None, help="comma-separated scenes for the comparisons (default: the suite)")
    p.add_argument("--skip", default="", help="comma-separated parts to skip: seam,timing,compare")
    p.add_argument("--out", metavar="FILE", default=None, help="also write the JSON result to FILE")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from panotrack.app.bench.tracker_sim import bench_track
    from panotrack.pipeline.scenes.suite import SUITE

    log = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    if args.seeds < 0 or args.compare_seeds < 0:
        raise InputError("--seeds and --compare-seeds must be >= 0")
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    bad = skip - {"seam", "timing", "compare"}
    if bad:
        raise InputError(f"--skip: unknown part(s) {', '.join(sorted(bad))} (seam, timing, compare)")
    scenes = [s.strip() for s in args.scenes.split(",")] if args.scenes else list(SUITE)
    unknown = [s for s in scenes if s not in SUITE]
    if unknown:
        raise InputError(f"--scenes: unknown scene(s) {', '.join(unknown)}; valid: {', '.join(SUITE)}")
    doc = bench_track(args.seeds, args.compare_seeds, scenes, skip, log)
    if args.out:
        atomic_write_json(args.out, doc)
    if args.json:
        print_json(doc)
    return 0
