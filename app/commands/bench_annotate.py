"""`panotrack bench-annotate`: keys, clicks and seconds to annotate a video's target in the panel
to the paper's protocol, by the workflows of app/bench/annotation_throughput.py (docs/panel.md)."""
from __future__ import annotations

import argparse
from pathlib import Path

from panotrack.pipeline.errors import InputError

from ._common import add_json_flag, add_model_flag, print_json, progress_bar


def register(sub) -> None:
    p = sub.add_parser(
        "bench-annotate", help="time annotating a video's target in the panel: manual, prefill and assisted workflows",
        description="Annotates the target of a rendered scene (or your video with its ground truth) in the annotation "
                    "panel, in headless Chromium, to the paper's protocol: neck and ankles every --every frames, then "
                    "interpolation. Three workflows: clicking every joint, accepting the tracker's proposal frame by "
                    "frame, and accepting the tracker's track over a range then reviewing by playback. Reports the "
                    "keys, clicks and drags, the scripted run's seconds and a keystroke-level estimate of a person's.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--scene", default="indoor_demo", help="rendered scene of the suite (ignored with --video)")
    p.add_argument("--video", default=None, metavar="VIDEO", help="your video instead (needs --truth)")
    p.add_argument("--truth", default=None, metavar="ANNOTATIONS", help="the video's ground truth: the target's every frame")
    p.add_argument("--tracks", default=None, metavar="TRACKS.jsonl",
                   help="the tracker's output for the video (None: run the tracker, ROI, once; kept in --out)")
    p.add_argument("--every", type=int, default=15, help="frames between keyframes (the paper: 10-20)")
    p.add_argument("--frames", type=int, default=None, help="only the first N frames (None: all)")
    p.add_argument("--fix-px", type=float, default=6.0,
                   help="the annotator drags an accepted joint this far (px at 1920 wide) from the truth")
    p.add_argument("--out", default="bench_annotate_out", metavar="DIR", help="work folder (tracks, annotations)")
    add_model_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def _tracks(video: Path, out: Path, model: str | None, quiet: bool) -> Path:
    """The tracker's output for `video` in `out` (tracked once, then reused)."""
    from panotrack.pipeline.io.sources import open_source
    from panotrack.pipeline.io.tracks_jsonl import TracksWriter, run_video
    from panotrack.pipeline.runner import TrackingPipeline

    path = out / f"{video.stem}.tracker.jsonl"
    if path.is_file() and path.stat().st_mtime >= video.stat().st_mtime:
        return path
    with open_source(video) as src, TracksWriter(path) as writer, progress_bar(src.frame_count, "tracking", quiet) as bar:
        pipe = TrackingPipeline(strategy_name="roi", model_path=model)
        run_video(pipe, src, lambda r: (writer.write(r), bar.update(1)))
    return path


def run(args) -> int:
    from panotrack.app.bench.annotation_throughput import bench_annotate

    if args.every < 2:
        raise InputError("--every must be >= 2 frames")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.video:
        if not args.truth:
            raise InputError("--video needs --truth (its ground truth: where the target is in every frame)")
        video, truth = Path(args.video), Path(args.truth)
        for path, what in ((video, "video"), (truth, "ground truth")):
            if not path.is_file():
                raise InputError(f"--{'video' if what == 'video' else 'truth'}: {what} {path} not found")
    else:
        from panotrack.pipeline.scenes.cache import ensure_scene

        video, truth = (Path(p) for p in ensure_scene(args.scene))
    tracks = Path(args.tracks) if args.tracks else _tracks(video, out, args.model, args.json)
    result = bench_annotate(video, truth, tracks, args.every, out, args.frames, args.fix_px)
    if args.json:
        print_json(result)
        return 0
    print(f"{result['video']}: {result['frames']} frames, a keyframe every {result['every']}, joints more than "
          f"{result['fix_px_at_1920']:g} px off dragged (seconds: scripted run / keystroke-level estimate of a person)")
    print(f"{'workflow':<10} {'keyframes':>9} {'keys':>5} {'clicks':>6} {'drags':>5} {'actions':>7} {'run s':>6} "
          f"{'person s':>8} {'joint err px':>12}")
    for w in result["workflows"]:
        print(f"{w['workflow']:<10} {w['keyframes']:>9} {w['keys']:>5} {w['clicks']:>6} {w['drags']:>5} {w['actions']:>7} "
              f"{w['wall_s']:>6.1f} {w['klm_s']:>8.1f} {w['joint_error_px'] if w['joint_error_px'] is not None else '-':>12}")
    return 0
