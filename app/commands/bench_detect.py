"""`panotrack bench-detect`: FULL, TILES and ROI timed on the same 1920x960 frames (per-stage ms,
frames/s, model vs non-model share), optionally with the tile-input-size recall study."""
from __future__ import annotations

import time
from dataclasses import replace

import cv2
import numpy as np

from pipeline.atomic import atomic_write_text
from pipeline.config import DetectorConfig
from pipeline.detection_bench import STAGES, machine, recall_study, scene_recall_study, time_strategy
from pipeline.errors import InputError
from pipeline.pose import PoseEstimator
from pipeline.sources import open_source
from pipeline.strategies import DEFAULT_TILE_INPUT, STRATEGY_NAMES

from ._common import add_json_flag, add_model_flag, print_json
from .detect import parse_size

BENCH_SIZE = (1920, 960)
DEFAULT_TILE_SIZES = "480x320,512x320,544x352,576x352,640x384,640x416,480x416,640x544"


def register(sub) -> None:
    p = sub.add_parser("bench-detect", help="time FULL / TILES / ROI on the same 1920x960 frames")
    p.add_argument("input", nargs="?", default=None, metavar="VIDEO_OR_IMAGE",
                   help="frames to time (resized to 1920x960); default: the project's sample panoramas")
    p.add_argument("--frames", type=int, default=30, metavar="N", help="timed frames per strategy (default 30)")
    p.add_argument("--warmup", type=int, default=3, metavar="N", help="untimed frames first (default 3)")
    p.add_argument("--strategies", default=",".join(STRATEGY_NAMES), metavar="S,...", help="subset of full,tiles,roi")
    p.add_argument("--recall", action="store_true", help="also measure recall and speed of TILES per tile input size")
    p.add_argument("--recall-scenes", type=int, default=0, metavar="N",
                   help="also measure recall per tile input size on N rendered frames per distance band (exact ground truth)")
    p.add_argument("--tile-sizes", default=DEFAULT_TILE_SIZES, metavar="WxH,...", help=f"sizes for --recall (default {DEFAULT_TILE_SIZES})")
    p.add_argument("--threads", type=int, default=0, metavar="N", help="onnxruntime threads (default: all cores)")
    p.add_argument("--no-spinning", action="store_true",
                   help="idle onnxruntime threads sleep instead of busy-waiting (slower alone, faster on a busy CPU)")
    p.add_argument("--tile-input", default=None, metavar="WxH", help=f"TILES model input per tile (default {DEFAULT_TILE_INPUT[0]}x{DEFAULT_TILE_INPUT[1]})")
    p.add_argument("--md", metavar="FILE", default=None, help="also write the tables as Markdown to FILE")
    add_model_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def bench_frames(path: str | None, limit: int) -> tuple[list[np.ndarray], str]:
    if path is None:
        from pipeline.detection_recall import recall_panoramas
        from pipeline.panorama_sample import default_sample

        frames = [default_sample(*BENCH_SIZE).image] + [p.image for p in recall_panoramas(*BENCH_SIZE, hfovs=(20.0, 40.0), offsets=(0.0,), copies=3)]
        return frames, "sample panoramas (bus.jpg / zidane.jpg reprojected)"
    frames = []
    with open_source(path) as src:
        for f in src:
            img = f.image
            if (img.shape[1], img.shape[0]) != BENCH_SIZE:
                img = cv2.resize(img, BENCH_SIZE, interpolation=cv2.INTER_AREA)
            frames.append(img)
            if len(frames) >= limit:
                break
    if not frames:
        raise InputError(f"{path}: no readable frame")
    return frames, str(path)


def run(args) -> int:
    if args.frames <= 0 or args.warmup < 0:
        raise InputError("--frames must be positive and --warmup not negative")
    names = [s.strip() for s in args.strategies.split(",") if s.strip()]
    bad = [s for s in names if s not in STRATEGY_NAMES]
    if bad or not names:
        raise InputError(f"--strategies: {', '.join(bad) or 'none given'}; choose from {', '.join(STRATEGY_NAMES)}")
    sizes = [parse_size(s.strip(), "--tile-sizes") for s in args.tile_sizes.split(",") if s.strip()]
    log = (lambda s: None) if args.json else (lambda s: print(f"[bench-detect] {s}", flush=True))
    config = DetectorConfig(threads=args.threads, thread_spinning=not args.no_spinning)
    if args.tile_input:
        config = replace(config, tile_input_size=parse_size(args.tile_input, "--tile-input"))
    estimator = PoseEstimator(args.model, config)
    frames, described = bench_frames(args.input, max(args.frames, 1))
    before = machine()
    t0 = time.time()
    timings = []
    for name in names:
        log(f"timing {name} on {args.frames} frames")
        timings.append(time_strategy(name, estimator, config, frames, args.frames, args.warmup))
    doc = {
        "input": described,
        "frame_size": list(BENCH_SIZE),
        "distinct_frames": len(frames),
        "tile_input": "x".join(map(str, config.tile_input_size or DEFAULT_TILE_INPUT)),
        "thread_spinning": config.thread_spinning,
        "machine_before": before,
        "strategies": [t.to_json() for t in timings],
    }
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


def markdown(doc: dict) -> str:
    m0, m1 = doc["machine_before"], doc["machine_after"]
    lines = [
        f"Frames: {doc['input']}, {doc['frame_size'][0]}x{doc['frame_size'][1]} ({doc['distinct_frames']} distinct); "
        f"TILES input {doc['tile_input']} per tile; onnxruntime thread spinning {'on' if doc['thread_spinning'] else 'off'}; "
        f"{m0['cores']} cores, load average (1/5/15 min) "
        f"{m0['load_avg_1_5_15']} before, {m1['load_avg_1_5_15']} after.",
        "",
        "| strategy | " + " | ".join(f"{s} ms" for s in STAGES) + " | frames/s | model share | non-model share | best frame ms (model ms) | frames/s at best | people/frame |",
        "|---|" + "---:|" * (len(STAGES) + 6),
    ]
    for t in doc["strategies"]:
        lines.append(
            f"| {t['strategy'].upper()} | " + " | ".join(f"{t['ms'][s]:.1f}" for s in STAGES)
            + f" | {t['fps']:.1f} | {100 * t['model_share']:.1f} % | {100 * t['non_model_share']:.1f} % "
            + f"| {t['ms']['total_best']:.1f} ({t['ms']['inference_best']:.1f}) | {t['fps_best_frame']:.1f} | {t['detections_per_frame']:.1f} |"
        )
    if "tile_sizes" in doc:
        ctx = doc["recall_context"]
        hf = list(doc["tile_sizes"][0]["recall_by_hfov_deg"])
        lines += [
            "",
            f"Recall on {ctx['panoramas']} panoramas, {ctx['references']} reference people (bus.jpg at photo fields of view "
            f"{', '.join(hf)} deg: smaller = smaller people):",
            "",
            "| detector | recall | " + " | ".join(f"recall @{h}°" for h in hf) + " | ms/frame | frames/s |",
            "|---|---:|" + "---:|" * (len(hf) + 2),
        ]
        for r in doc["tile_sizes"]:
            lines.append(
                f"| TILES {r['size']} | {100 * r['recall']:.1f} % | " + " | ".join(f"{100 * r['recall_by_hfov_deg'][h]:.0f} %" for h in hf)
                + f" | {r['ms']:.1f} | {r['fps']:.1f} |"
            )
        f = ctx["full"]
        lines.append(f"| FULL 640x320 | {100 * f['recall']:.1f} % | " + " | ".join(f"{100 * f['recall_by_hfov_deg'][h]:.0f} %" for h in hf) + f" | {f['ms']:.1f} | {1000 / f['ms']:.1f} |")
        r = ctx["roi"]
        lines.append(f"| ROI, target only | {100 * r['target_recall']:.1f} % | " + " | ".join(f"{100 * r['recall_by_hfov_deg'][h]:.0f} %" for h in hf) + " | | |")
    if "scene_recall" in doc:
        sc = doc["scene_recall"]
        lines += [
            "",
            f"Recall on rendered scenes with exact ground truth ({sc['frames_per_band']} frames x 4 people per distance band, "
            f"{sc['people']} people):",
            "",
            "| detector | recall | " + " | ".join(f"{b} m" for b in sc["bands_m"]) + " | unmatched detections |",
            "|---|---:|" + "---:|" * (len(sc["bands_m"]) + 1),
        ]
        for r in sc["results"]:
            lines.append(f"| {r['detector']} | {100 * r['recall']:.1f} % | "
                         + " | ".join(f"{100 * r['recall_by_band'][b]:.0f} %" for b in sc["bands_m"]) + f" | {r['unmatched_detections']} |")
    return "\n".join(lines) + "\n"
