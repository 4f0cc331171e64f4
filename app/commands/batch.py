"""`panotrack batch INPUTS... --out DIR`: track a whole dataset on a local process pool or on
Ray, resumably, and write the dataset report (app/batch/, docs/batch.md)."""
from __future__ import annotations

import os
import sys
import typing
from pathlib import Path

from panotrack.pipeline.config import STRATEGY_NAMES, AssociationName, EgomotionMode, TargetRuleName
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.scoring.ground_truth import GT_SOURCES

from ..robot_io import add_bag_input_flags
from ._common import add_json_flag, add_model_flag, print_json

RAY_LOCAL = "local"


def register(sub) -> None:
    p = sub.add_parser(
        "batch", help="track a whole dataset (videos, frame folders, bags) on a process pool or Ray, resumably",
        description="Track every input -- videos, frame folders, ROS bags, folders of them, or .txt/.list files naming "
                    "them -- into DIR/<name>.tracks.jsonl and DIR/<name>.summary.json, score the ones with an "
                    "annotation file in --annotations, and write the dataset report DIR/batch_report.md and .json. "
                    "A second run skips the inputs already done with the same settings (size and modification time "
                    "of the input, strategy, configuration, model); a killed run leaves no half-written file. "
                    "Exit status: 0 when every input was tracked, 1 when some failed (the report lists them), "
                    "2 for a usage error.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="video, frame folder, ROS bag, folder of them, or a list file")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder (created; shared by every node with --ray ADDRESS)")
    p.add_argument("--strategy", choices=STRATEGY_NAMES, default="roi", help="detection strategy (default: roi, as `track`)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: one per core, at most one per input); each gets cores // N "
                        "inference threads, so the pool never oversubscribes the cores")
    p.add_argument("--ray", nargs="?", const=RAY_LOCAL, default=None, metavar="ADDRESS",
                   help="run on Ray: a cluster's address (e.g. auto, ray://head:10001) or none for a local Ray "
                        "(needs `pip install 'panotrack[ray]'`)")
    p.add_argument("--annotations", metavar="DIR", default=None,
                   help="annotation files <name>.json: each input with one is scored (M1-M3, MOT metrics)")
    p.add_argument("--gt-source", choices=GT_SOURCES, default="keypoints", help="ground truth for the scores (default: keypoints, as the paper)")
    p.add_argument("--force", action="store_true", help="track every input again, done or not")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop each input after N frames")
    p.add_argument("--association", choices=typing.get_args(AssociationName), default=None, help="data association (default: gnn)")
    p.add_argument("--target-rule", choices=typing.get_args(TargetRuleName), default=None, help="who becomes the target")
    p.add_argument("--egomotion", choices=typing.get_args(EgomotionMode), default=None,
                   help="without odometry (a bag's own, or <stem>.odometry.csv beside a video): visual yaw (default) or none")
    p.add_argument("--detections", action="store_true", help="also write each frame's raw detections")
    p.add_argument("--out-bags", action="store_true",
                   help="also write DIR/<name>.rosbag2, the ROS 2 bag (MCAP) `track --out-bag` writes (docs/robot.md)")
    p.add_argument("--bag-images", action="store_true", help="with --out-bags: also /panotrack/image, the frame with overlays")
    add_bag_input_flags(p)
    add_model_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from panotrack.app.batch.inputs import expand_inputs
    from panotrack.app.batch.runner import run_batch
    from panotrack.app.batch.settings import BatchSettings

    from ._common import progress_bar

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers must be >= 1")
    if args.bag_images and not args.out_bags:
        raise InputError("--bag-images needs --out-bags")
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError("--max-frames must be a positive number of frames")
    inputs = expand_inputs(args.inputs)
    out = Path(args.out)
    settings = BatchSettings(strategy=args.strategy, model=args.model, max_frames=args.max_frames,
                             association=args.association, target_rule=args.target_rule, egomotion=args.egomotion,
                             detections=args.detections, out_bags=args.out_bags, bag_images=args.bag_images,
                             image_topic=args.image_topic, odom_topic=args.odom_topic,
                             odom_frame=args.odom_frame, base_frame=args.base_frame)
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    say = (lambda s: None) if args.json else (lambda s: print(s, file=sys.stderr, flush=True))
    bar_holder: dict = {}

    def on_plan(d: dict) -> None:
        if d["skipped"]:
            say(f"batch: {d['skipped']} of {len(inputs)} inputs already done with these settings: skipped (--force redoes them)")
        if d["to_do"]:
            p = d["plan"]
            say(f"batch: {d['to_do']} inputs on {d['runner']}, {p['workers']} workers × {p['inference_threads_per_worker']} inference threads")

    def progress(p, frames: int) -> None:
        bar = bar_holder.get("bar")
        if bar is None:
            bar = bar_holder["bar"] = progress_bar(p.frames_total, "batch", quiet=args.json)
        if frames:
            bar.update(frames)
        bar.set_postfix_str(f"inputs {p.inputs_done}/{p.inputs_total}" + (f", {p.failed} failed" if p.failed else ""), refresh=False)

    def on_result(r) -> None:
        if r.status == "failed":
            line = f"batch: {r.name}: failed: {r.error}"
            bar = bar_holder.get("bar")
            bar.write(line, file=sys.stderr) if bar is not None and not args.json else say(line)

    try:
        outcome = run_batch(inputs, out, settings, workers=args.workers, ray=args.ray is not None,
                            ray_address=None if args.ray in (None, RAY_LOCAL) else args.ray, force=args.force,
                            annotations=Path(args.annotations) if args.annotations else None, gt_source=args.gt_source,
                            progress=progress, on_result=on_result, on_plan=on_plan)
    finally:
        if "bar" in bar_holder:
            bar_holder["bar"].close()
    doc = outcome.doc
    if args.json:
        print_json(doc)
    else:
        c = doc["counts"]
        print(f"{len(inputs)} inputs: {c['done']} tracked, {c['skipped']} skipped (already done), {c['failed']} failed; "
              f"{doc['frames_tracked_this_run']} frames at {doc['throughput_fps'] or 0:.2f} frames/s over the run; "
              f"report: {os.path.abspath(out / 'batch_report.md')}")
        for f in doc["failed"]:
            print(f"  failed: {f['input']}: {f['error']}")
    return 1 if outcome.failed else 0
