"""`panotrack scene-recall`: detector recall per distance band on rendered scenes (FULL, TILES, ROI)."""
from __future__ import annotations

import sys

from panotrack.pipeline.errors import InputError

from ._common import add_backend_flags, add_json_flag, add_model_flag, backend_config, print_json


def register(sub) -> None:
    p = sub.add_parser(
        "scene-recall",
        help="recall of FULL / TILES / ROI per distance band (1-15 m) on rendered frames with exact ground truth",
    )
    p.add_argument("--frames", metavar="N", default="8", help="rendered frames per distance band (4 people each; default 8)")
    p.add_argument("--seed", metavar="N", default="0", help="random seed of the placements (default 0)")
    p.add_argument("--against-fp32", action="store_true",
                   help="also run onnxruntime fp32 on the same frames and report the boxes' and keypoints' agreement with it")
    p.add_argument("--tile-input", metavar="WxH", default=None, help="TILES model input (default: the strategy's, 800x480)")
    p.add_argument("--bands", metavar="A-B,...", default=None,
                   help="distance bands in metres (default: 1-2,2-4,4-6,6-8,8-10,10-12,12-15)")
    p.add_argument("--views", metavar="V,...", default=None,
                   help="the per-view study: recall per view (front, side, back, sitting) and band "
                        "(default bands 2-4,4-6,6-8), every person of a frame drawn in that view")
    add_model_flag(p)
    add_backend_flags(p)
    add_json_flag(p)
    p.set_defaults(func=_run)


def _int(text: str, what: str, lo: int) -> int:
    try:
        v = int(text)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be an integer, got {text!r}") from None
    if v < lo:
        raise InputError(f"{what} must be >= {lo}, got {v}")
    return v


def _bands(text: str) -> tuple[tuple[float, float], ...]:
    out = []
    for part in text.split(","):
        try:
            a, b = (float(x) for x in part.strip().split("-"))
        except ValueError:
            raise InputError(f"--bands: {part.strip()!r} is not A-B (metres)") from None
        if not (0.5 <= a < b <= 50.0):
            raise InputError(f"--bands: {part.strip()!r} must have 0.5 <= A < B <= 50")
        out.append((a, b))
    return tuple(out)


def _run(args) -> int:
    from panotrack.app.bench.scene_recall import run_recall

    frames = _int(args.frames, "--frames", 1)
    seed = _int(args.seed, "--seed", 0)
    progress = None
    if not args.json and sys.stderr.isatty():
        progress = lambda i, n: print(f"\rframes {i}/{n}", end="" if i < n else "\n", file=sys.stderr)
    from dataclasses import replace

    from .detect import parse_size

    detector = backend_config(args)
    if args.tile_input:
        detector = replace(detector, tile_input_size=parse_size(args.tile_input, "--tile-input"))
    kwargs = {"bands": _bands(args.bands)} if args.bands else {}
    if args.views is not None:
        from panotrack.app.bench.scene_recall import VIEW_BANDS, VIEW_STYLES

        views = tuple(v.strip() for v in args.views.split(",") if v.strip())
        bad = [v for v in views if v not in VIEW_STYLES]
        if not views or bad:
            raise InputError(f"--views: unknown view {', '.join(bad) or repr(args.views)}; valid: {', '.join(VIEW_STYLES)}")
        kwargs = {"bands": kwargs.get("bands", VIEW_BANDS), "views": views}
    report = run_recall(frames_per_band=frames, seed=seed, model_path=args.model, progress=progress, detector=detector,
                        against_reference=args.against_fp32, **kwargs)
    if args.json:
        print_json(report.to_json())
    else:
        print(report.table())
        if report.agreement:
            a = report.agreement
            print(f"\nagainst onnxruntime fp32: {a['paired']} of {a['reference_detections']} / {a['candidate_detections']} detections paired, "
                  f"median box {a['box_median_px']} px, keypoints {a['keypoint_median_px']} px")
        print(f"\nrender {report.render_ms:.0f} ms/frame; detect ms/frame: "
              + ", ".join(f"{k} {v:.0f}" for k, v in report.detect_ms.items()))
    return 0
