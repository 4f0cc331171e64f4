"""`panotrack bench`: FULL, TILES, ROI and the MPLT baseline on the same videos, the paper's
Table 1 (M1, M2, M3 per video and average, frames per second), Markdown + JSON + PNG plots."""
from __future__ import annotations

import json
import time
from pathlib import Path

from pipeline.atomic import atomic_write_json, atomic_write_text
from pipeline.config import ScorerConfig
from pipeline.errors import InputError
from pipeline.scoring import plots
from pipeline.scoring.evaluate import evaluate_files
from pipeline.scoring.tracks_io import load_tracks
from pipeline.scoring.ground_truth import GT_SOURCES
from pipeline.scoring.report import mot_markdown, ordering_markdown, paper_ordering, table1_markdown

from ..benchmark import BenchVideo, RunResult, machine, run_bench, summarise
from ._common import add_json_flag, add_model_flag, print_json

STRATEGIES = ("full", "tiles", "roi", "mplt")
DEFAULT_STRATEGIES = "full,tiles,roi,mplt"


def register(sub) -> None:
    p = sub.add_parser("bench", help="run FULL, TILES, ROI and the MPLT baseline on videos and score them (paper Table 1)")
    p.add_argument("--scenes", default=None, metavar="A,B,...",
                   help="rendered scenes of the suite to run (default: the whole suite, unless --video is given)")
    p.add_argument("--video", nargs=2, action="append", default=[], metavar=("VIDEO", "ANNOTATIONS"),
                   help="a recorded video and its annotation file (repeatable); a VIDEO_STEM.odometry.csv beside "
                        "the video is given to the main pipeline (the MPLT baseline has no odometry)")
    p.add_argument("--strategies", default=DEFAULT_STRATEGIES, metavar="S,...", help=f"subset of {','.join(STRATEGIES)}")
    p.add_argument("--out", default="bench_out", metavar="DIR", help="where bench.md, bench.json, plots and tracks go")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="process only the first N frames of each video")
    p.add_argument("--stride", type=int, default=1, metavar="K",
                   help="process every K-th frame only (a slower-than-real-time system dropping frames); default 1")
    p.add_argument("--gt-source", choices=GT_SOURCES, default="keypoints", help="ground truth: annotated keypoints (paper) or exact positions")
    p.add_argument("--rescore", metavar="DIR", default=None,
                   help="score the tracks of an earlier bench in DIR again (no tracking; its FPS are kept)")
    add_model_flag(p)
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
        vids.append(BenchVideo(Path(video).stem, Path(video), Path(ann)))
    if args.scenes is not None or not vids:
        from pipeline.scenes.cache import ensure_scene
        from pipeline.scenes.suite import SUITE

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


def _processor_factory(model):
    """strategy -> a fresh per-video processor; one pose model session per strategy (same model)."""
    from pipeline.baselines.mplt import MPLTBaseline
    from pipeline.pose import PoseEstimator

    sessions: dict[str, PoseEstimator] = {}

    def make(strategy: str, video: BenchVideo):
        if strategy not in sessions:
            sessions[strategy] = PoseEstimator(model)
        estimator = sessions[strategy]
        if strategy == "mplt":
            return MPLTBaseline(estimator=estimator).process
        from pipeline.runner import TrackingPipeline
        from pipeline.tracking.odometry import CsvOdometry

        # a moving robot's odometry sits beside the video (the scene renderer writes it there)
        odo = video.video.with_name(video.video.stem + ".odometry.csv")
        odometry = CsvOdometry(odo) if odo.is_file() else None
        return TrackingPipeline(estimator=estimator, strategy_name=strategy, odometry=odometry).process

    return make


def _run(args) -> int:
    log = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    if args.rescore:
        return _rescore(args, log)
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError("--max-frames must be >= 1")
    if args.stride < 1:
        raise InputError("--stride must be >= 1")
    strategies = _strategies(args.strategies)
    out = Path(args.out)
    videos = _videos(args, log)
    t0 = time.time()
    runs = run_bench(videos, strategies, _processor_factory(args.model), out, args.max_frames, args.gt_source,
                     ScorerConfig(), log, args.stride)
    meta = {"max_frames": args.max_frames, "stride": args.stride, "gt_source": args.gt_source, "machine": machine(),
            "wall_s": round(time.time() - t0, 1)}
    return _report(out, videos, strategies, runs, meta, args.json)


def _rescore(args, log) -> int:
    """Score the tracks files of an earlier run again (new scorer or gate), keeping its timings."""
    out = Path(args.rescore)
    try:
        old = json.loads((out / "bench.json").read_text())
        videos = [BenchVideo(v["name"], Path(v["video"]), Path(v["annotations"])) for v in old["videos"]]
        strategies = list(old["strategies"])
        meta = {k: old.get(k) for k in ("max_frames", "stride", "machine", "wall_s")}
        old_runs = [(r["video"], r["strategy"], Path(r["tracks"]), float(r["fps"])) for r in old["runs"]]
    except FileNotFoundError:
        raise InputError(f"--rescore: {out / 'bench.json'} not found") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"--rescore: {out / 'bench.json'} is not a bench result ({exc})") from None
    meta["gt_source"] = args.gt_source
    by_name = {v.name: v for v in videos}
    runs = []
    for name, strategy, tracks, fps in old_runs:
        frames = sorted(load_tracks(tracks).frames)
        ev = evaluate_files(tracks, by_name[name].annotations, args.gt_source, ScorerConfig(), name=name, only_frames=frames)
        runs.append(RunResult(name, strategy, tracks, len(frames), len(frames) / fps if fps > 0 else 0.0, ev))
        log(f"{name}: {strategy}: rescored")
    return _report(out, videos, strategies, runs, meta, args.json)


def _round(x):
    return None if x is None else round(float(x), 1)


def _report(out: Path, videos, strategies, runs, meta: dict, as_json: bool) -> int:
    config = ScorerConfig()
    results = summarise(runs, strategies)
    claims = paper_ordering(results)
    doc = {
        "strategies": strategies,
        "videos": [{"name": v.name, "video": str(v.video), "annotations": str(v.annotations)} for v in videos],
        **meta,
        "results": results,
        "paper_ordering": claims,
        "runs": [r.to_json() for r in runs],
    }
    by_strategy = {s: [m for r in runs if r.strategy == s for m in r.evaluation.score.sequence] for s in strategies}
    by_video = {v.name: {r.strategy: r.evaluation.score.sequence for r in runs if r.video == v.name} for v in videos}
    plots.error_vs_distance(by_strategy, out / "error_vs_distance.png", config.distance_bin_m)
    plots.tracked_bars(by_video, out / "tracked_bars.png")
    m = meta.get("machine") or {}
    mf, stride = meta.get("max_frames"), meta.get("stride") or 1
    md = [
        "# panotrack bench\n",
        f"{len(videos)} videos × {len(strategies)} systems, "
        f"{'all frames' if mf is None else f'first {mf} frames of each'}"
        f"{'' if stride == 1 else f', one frame in {stride} processed'}, "
        f"ground truth from {meta.get('gt_source')}. Machine: {m.get('cores')} cores ({m.get('cpu')}), load {_round(m.get('load_1min'))}; "
        "FPS is per-frame processing time on this CPU (no GPU), video decoding excluded.\n",
        table1_markdown(results, strategies),
        "**The paper's ordering**\n",
        ordering_markdown(claims),
    ]
    mot = mot_markdown(results, strategies)
    if mot:
        md += ["**Multi-person videos: every annotated person (eq. 7-9 with N_v = people) and MOT metrics, "
               "ground-plane matching**\n", mot]
    md += ["![error vs distance](error_vs_distance.png)\n", "![tracked / lost](tracked_bars.png)\n"]
    atomic_write_text(out / "bench.md", "\n".join(md))
    atomic_write_json(out / "bench.json", doc)
    if as_json:
        print_json({k: v for k, v in doc.items() if k != "runs"} | {"out": str(out)})
    else:
        print()
        print(table1_markdown(results, strategies))
        print(ordering_markdown(claims))
        print(f"wrote {out / 'bench.md'}, {out / 'bench.json'}, plots and tracks in {out}")
    return 0
