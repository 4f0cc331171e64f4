"""`panotrack bench-detect`: FULL, TILES and ROI timed on the same 1920x960 frames (per-stage ms,
frames/s, model vs non-model share), optionally with the tile-input-size recall study."""
from __future__ import annotations

import time
from dataclasses import replace

from panotrack.app.bench.detection_timing import (BENCH_SIZE, backend_rows, bench_frames, machine, markdown, recall_study,
                                        scene_recall_study, time_interleaved, time_strategy)
from panotrack.pipeline.config import STRATEGY_NAMES, DetectorConfig
from panotrack.pipeline.detection.pose import PoseEstimator
from panotrack.pipeline.detection.strategies import DEFAULT_TILE_INPUT
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import atomic_write_text

from ._common import add_backend_flags, add_json_flag, add_model_flag, backend_config, print_json
from .detect import parse_size

DEFAULT_TILE_SIZES = "480x320,512x320,544x352,576x352,640x384,640x416,480x416,640x544"


def register(sub) -> None:
    p = sub.add_parser("bench-detect", help="time FULL / TILES / ROI on the same 1920x960 frames")
    p.add_argument("input", nargs="?", default=None, metavar="VIDEO_OR_IMAGE",
                   help="frames to time (resized to 1920x960); default: the project's sample panoramas")
    p.add_argument("--frames", type=int, default=30, metavar="N", help="timed frames per strategy (default 30)")
    p.add_argument("--warmup", type=int, default=3, metavar="N", help="untimed frames first (default 3)")
    p.add_argument("--strategies", default=",".join(STRATEGY_NAMES), metavar="S,...", help=f"subset of {','.join(STRATEGY_NAMES)}")
    p.add_argument("--recall", action="store_true", help="also measure recall and speed of TILES per tile input size")
    p.add_argument("--recall-scenes", type=int, default=0, metavar="N",
                   help="also measure recall per tile input size on N rendered frames per distance band (exact ground truth)")
    p.add_argument("--tile-sizes", default=DEFAULT_TILE_SIZES, metavar="WxH,...", help=f"sizes for --recall (default {DEFAULT_TILE_SIZES})")
    p.add_argument("--threads", type=int, default=0, metavar="N", help="inference threads (default: all cores)")
    p.add_argument("--no-spinning", action="store_true",
                   help="idle onnxruntime threads sleep instead of busy-waiting (slower alone, faster on a busy CPU)")
    p.add_argument("--tile-input", default=None, metavar="WxH", help=f"TILES model input per tile (default {DEFAULT_TILE_INPUT[0]}x{DEFAULT_TILE_INPUT[1]})")
    p.add_argument("--compare-backends", action="store_true",
                   help="time every available backend x precision side by side (interleaved), with the ratio to onnxruntime fp32")
    p.add_argument("--rounds", type=int, default=3, metavar="N",
                   help="with --compare-backends: N rounds of --frames frames each (the ratio is the median of the "
                        "rounds' ratios, with their spread; default 3)")
    p.add_argument("--md", metavar="FILE", default=None, help="also write the tables as Markdown to FILE")
    add_model_flag(p)
    add_backend_flags(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    if args.frames <= 0 or args.warmup < 0:
        raise InputError("--frames must be positive and --warmup not negative")
    if not 1 <= args.rounds <= 100:
        raise InputError(f"--rounds must be 1..100, not {args.rounds}")
    names = [s.strip() for s in args.strategies.split(",") if s.strip()]
    bad = [s for s in names if s not in STRATEGY_NAMES]
    if bad or not names:
        raise InputError(f"--strategies: {', '.join(bad) or 'none given'}; choose from {', '.join(STRATEGY_NAMES)}")
    sizes = [parse_size(s.strip(), "--tile-sizes") for s in args.tile_sizes.split(",") if s.strip()]
    log = (lambda s: None) if args.json else (lambda s: print(f"[bench-detect] {s}", flush=True))
    if args.threads < 0:
        raise InputError("--threads must be >= 0 (0 = every core)")
    config = DetectorConfig(threads=args.threads, thread_spinning=not args.no_spinning)
    if args.tile_input:
        config = replace(config, tile_input_size=parse_size(args.tile_input, "--tile-input"))
    config = backend_config(args, config)
    estimator = PoseEstimator(args.model, config)
    frames, described = bench_frames(args.input, max(args.frames, 1))
    before = machine()
    t0 = time.time()
    timings = []
    for name in names:
        log(f"timing {name} on {args.frames} frames")
        timings.append(time_strategy(name, estimator, config, frames, args.frames, args.warmup))
        timings[-1].extra.update(backend=estimator.describe()["backend"], precision=estimator.describe()["precision"],
                                 **tile_input_field(name, config))
    doc = {
        "input": described,
        "frame_size": list(BENCH_SIZE),
        "distinct_frames": len(frames),
        "tile_input": "x".join(map(str, config.tile_input_size or DEFAULT_TILE_INPUT)),
        "thread_spinning": config.thread_spinning,
        "machine_before": before,
        "backend": estimator.describe(),
        "strategies": [t.to_json() for t in timings],
    }
    if args.compare_backends:
        doc["rounds"] = args.rounds
        doc["auto"], doc["backends"] = compare_backends(args, config, names, frames, log)
    if args.recall:
        results, others = recall_study(estimator, config, sizes, log=log)
        doc["tile_sizes"] = [r.to_json() for r in results]
        doc["recall_context"] = others
    if args.recall_scenes > 0:
        doc["scene_recall"] = scene_recall_study(estimator, config, sizes, args.recall_scenes, log=log)
    doc["machine_after"] = machine()
    doc["wall_s"] = round(time.time() - t0, 1)
    md = markdown(doc)
    if args.md:
        atomic_write_text(args.md, md)
    if args.json:
        print_json(doc)
    else:
        print(md)
        if args.md:
            print(f"tables written to {args.md}")
    return 0


def compare_backends(args, config: DetectorConfig, names: list[str], frames, log) -> tuple[list[str], list[dict]]:
    """Every available backend x precision, all strategies, interleaved frame by frame."""
    from panotrack.pipeline.detection import backend_choice

    runners = []
    for be, prec in backend_choice.candidates(args.model):
        try:
            est = PoseEstimator(args.model, replace(config, backend=be, precision=prec))
        except backend_choice.BackendUnavailable as exc:
            log(f"{be} {prec}: not available ({exc})")
            continue
        label = {"backend": be, "precision": est.describe()["precision"]}
        runners += [({**label, **tile_input_field(name, config)}, name, est) for name in names]
    log(f"timing {len(runners)} backend x strategy runs, interleaved, {args.rounds} rounds of {args.frames} frames")
    auto = backend_choice.resolve("auto", "auto", args.model, config.threads)
    timings = time_interleaved(runners, config, frames, args.frames, args.warmup, rounds=args.rounds)
    return list(auto), backend_rows(timings, auto)


def tile_input_field(strategy: str, config: DetectorConfig) -> dict:
    """{"tile_input": "WxH"} of TILES' model input per tile; None for the strategies without tiles."""
    if strategy != "tiles":
        return {"tile_input": None}
    return {"tile_input": "x".join(map(str, config.tile_input_size or DEFAULT_TILE_INPUT))}
