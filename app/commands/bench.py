"""`panotrack bench`: FULL, TILES, ROI and the MPLT baseline on the same videos, the paper's
Table 1 (M1, M2, M3 per video and average, frames per second), Markdown + JSON + PNG plots."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from panotrack.pipeline.config import STRATEGY_NAMES, PanotrackConfig, ScorerConfig
from panotrack.pipeline.io.sources import open_source
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.scoring.ground_truth import GT_SOURCES
from panotrack.pipeline.scoring.report import ordering_markdown, table1_markdown

from ..bench.paper_comparison import BenchVideo, machine, processor_factory, rescore, run_bench, write_report
from ..robot_io import add_bag_input_flags
from ._common import (add_backend_flags, add_json_flag, add_model_flag, add_roi_flags, backend_config, print_json,
                      progress_bar, roi_config)

STRATEGIES = (*STRATEGY_NAMES, "mplt")
DEFAULT_STRATEGIES = ",".join(STRATEGIES)


def register(sub) -> None:
    p = sub.add_parser(
        "bench", help="run FULL, TILES, ROI and the MPLT baseline on videos and score them (paper Table 1)",
        description="The paper's comparison: each strategy (FULL, TILES, ROI) and the MPLT-style baseline tracks the "
                    "same videos -- the rendered scene suite by default, or your own with --video -- and is scored "
                    "against the ground truth: M1 (tracked time), M2 (ID changes), M3 (position error) per video and "
                    "on average, and frames per second, in the layout of the paper's Table 1. Writes bench.md, "
                    "bench.json, plots and every run's tracks JSONL to --out. A progress bar shows the frames done, "
                    "the total and the time left.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scenes", default=None, metavar="A,B,...",
                   help="rendered scenes of the suite to run (none given: the whole suite, unless --video is given)")
    p.add_argument("--video", nargs=2, action="append", default=[], metavar=("VIDEO", "ANNOTATIONS"),
                   help="a recorded video or ROS bag and its annotation file (repeatable); a VIDEO_STEM.odometry.csv "
                        "beside the video, else a bag's own odometry, is given to the main pipeline (the MPLT "
                        "baseline has no odometry)")
    p.add_argument("--strategies", default=DEFAULT_STRATEGIES, metavar="S,...", help=f"subset of {','.join(STRATEGIES)}")
    p.add_argument("--out", default="bench_out", metavar="DIR", help="where bench.md, bench.json, plots and tracks go")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="process only the first N frames of each video (None: all)")
    p.add_argument("--stride", type=int, default=1, metavar="K",
                   help="process every K-th frame only (a slower-than-real-time system dropping frames)")
    p.add_argument("--gt-source", choices=GT_SOURCES, default="keypoints", help="ground truth: annotated keypoints (paper) or exact positions")
    p.add_argument("--rescore", metavar="DIR", default=None,
                   help="score the tracks of an earlier bench in DIR again (no tracking; its FPS are kept)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="videos tracked at once, one per worker process of `panotrack batch`'s pool, each with its "
                        "share of the cores (default 1: one after another, all cores each; the FPS then compare "
                        "with earlier benches)")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="the videos on Ray instead, as `batch --ray` (a cluster's address, or none for a local Ray)")
    add_roi_flags(p)
    add_bag_input_flags(p)
    add_model_flag(p)
    add_backend_flags(p)
    add_json_flag(p)
    p.set_defaults(func=_run)


def _strategies(text: str) -> list[str]:
    out = [s.strip().lower() for s in text.split(",") if s.strip()]
    bad = [s for s in out if s not in STRATEGIES]
    if bad or not out:
        raise InputError(f"--strategies: {', '.join(bad) or 'none given'}: choose from {', '.join(STRATEGIES)}")
    return list(dict.fromkeys(out))


def _videos(args, log) -> list[BenchVideo]:
    vids = []
    for video, ann in args.video:
        for path, what in ((video, "video"), (ann, "annotation file")):
            if not Path(path).exists():
                raise InputError(f"--video: {what} {path} not found")
        vids.append(BenchVideo(Path(video).stem, Path(video), Path(ann), args.image_topic, args.odom_topic,
                               args.odom_frame, args.base_frame))
    if args.scenes is not None or not vids:
        from panotrack.pipeline.scenes.cache import ensure_scene
        from panotrack.pipeline.scenes.suite import SUITE

        names = [n.strip() for n in args.scenes.split(",") if n.strip()] if args.scenes else list(SUITE)
        unknown = [n for n in names if n not in SUITE]
        if unknown:
            raise InputError(f"--scenes: unknown scene {', '.join(unknown)}; known: {', '.join(SUITE)}")
        for n in names:
            log(f"scene {n}: rendering (cached after the first time) ...")
            video, ann = ensure_scene(n)
            vids.append(BenchVideo(n, Path(video), Path(ann)))
    names = [v.name for v in vids]
    if len(set(names)) != len(names):
        raise InputError("bench: two videos share a name; rename one")
    return vids


def _processor_factory(model, args=None, config=None):
    """strategy -> a fresh per-video processor; one pose model session per strategy (same model)."""
    from panotrack.pipeline.detection.pose import PoseEstimator

    sessions: dict[str, PoseEstimator] = {}
    detector = []  # --backend / --precision, resolved when the first model is needed

    def estimator_for(strategy: str):
        if strategy not in sessions:
            if not detector:
                detector.append(backend_config(args))
            sessions[strategy] = PoseEstimator(model, detector[0])
        return sessions[strategy]

    return processor_factory(estimator_for, config)


def _run(args) -> int:
    log = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    if args.rescore:
        return _report(*rescore(Path(args.rescore), args.gt_source, log), args.json)
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError("--max-frames must be >= 1")
    if args.stride < 1:
        raise InputError("--stride must be >= 1")
    strategies = _strategies(args.strategies)
    config = roi_config(args, PanotrackConfig())
    if (args.looks is not None or args.budget_ms is not None) and (args.workers > 1 or args.ray):
        raise InputError("--looks / --budget-ms: only without --workers / --ray (the pool's tasks use the defaults)")
    out = Path(args.out)
    videos = _videos(args, log)
    t0 = time.time()
    if args.workers < 1:
        raise InputError("--workers must be >= 1")
    with progress_bar(_frames_to_do(videos, args.max_frames, args.stride), "bench", quiet=args.json) as bar:
        if args.workers > 1 or args.ray:
            from ..bench.bench_jobs import run_bench_jobs

            runs, plan = run_bench_jobs(videos, strategies, args.model, out, args.max_frames, args.gt_source, args.stride,
                                        args.workers, args.ray, bar.update)
        else:
            runs, plan = run_bench(videos, strategies, _processor_factory(args.model, args, config), out, args.max_frames, args.gt_source,
                                   ScorerConfig(), bar.write if not args.json else log, args.stride, bar.update), None
    meta = {"max_frames": args.max_frames, "stride": args.stride, "gt_source": args.gt_source, "machine": machine(),
            "looks": args.looks, "budget_ms": args.budget_ms,
            "wall_s": round(time.time() - t0, 1), **({"workers": plan} if plan else {})}
    return _report(out, videos, strategies, runs, meta, args.json)


def _frames_to_do(videos: list[BenchVideo], max_frames: int | None, stride: int) -> int | None:
    """Frames the bench will process (each seen by every strategy), for the progress bar's total;
    None when a video does not say how long it is."""
    total = 0
    for v in videos:
        with open_source(v.video) as src:
            n = src.frame_count
        if n is None:
            return None
        n = min(n, max_frames) if max_frames else n
        total += (n + stride - 1) // stride
    return total


def _report(out: Path, videos, strategies, runs, meta: dict, as_json: bool) -> int:
    doc, results, claims = write_report(out, videos, strategies, runs, meta)
    if as_json:
        print_json({k: v for k, v in doc.items() if k != "runs"} | {"out": str(out)})
    else:
        print()
        print(table1_markdown(results, strategies))
        print(ordering_markdown(claims))
        print(f"wrote {out / 'bench.md'}, {out / 'bench.json'}, plots and tracks in {out}")
    return 0
