"""`panotrack track VIDEO`: detect and track people, write the tracks JSONL (DESIGN.md contract)."""
from __future__ import annotations

import os
import sys
import typing
from dataclasses import replace
from pathlib import Path


from panotrack.pipeline.config import STRATEGY_NAMES, AssociationName, EgomotionMode, PanotrackConfig, TargetRuleName
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import writable_target
from panotrack.pipeline.io.tracks_jsonl import READER_DECODE_THREADS

from ..robot_io import (add_bag_input_flags, add_robot_output_flags, csv_odometry, input_odometry,
                        input_summary, open_input, robot_outputs)
from ..tracking_run import track_to_files
from ._common import (add_backend_flags, add_json_flag, add_model_flag, add_roi_flags, backend_config, print_json,
                      progress_bar, roi_config)


def register(sub) -> None:
    p = sub.add_parser("track", help="track people in an equirectangular video and write tracks JSONL")
    p.add_argument("input", metavar="VIDEO", help="video file, folder of frames or ROS bag (rosbag2 folder, .mcap, .db3, .bag)")
    p.add_argument("--strategy", choices=STRATEGY_NAMES, default="roi",
                   help="detection strategy (default: roi, the best at keeping the target and the fastest; "
                        "`serve` defaults to tiles, which shows everyone around the robot at full resolution)")
    p.add_argument("--out", metavar="FILE", required=True, help="tracks JSONL to write (atomically, at the end)")
    p.add_argument("--odometry", metavar="CSV", default=None,
                   help="robot odometry CSV with columns t,x,y,yaw (s, m, m, rad); wins over a bag's own odometry; "
                        "default: a bag's odometry, else yaw from the panorama")
    p.add_argument("--egomotion", choices=typing.get_args(EgomotionMode), default=None,
                   help="without --odometry: estimate the yaw from the panorama (visual, default) or not at all (none)")
    p.add_argument("--association", choices=typing.get_args(AssociationName), default=None, help="data association (default: gnn)")
    p.add_argument("--target-rule", choices=typing.get_args(TargetRuleName), default=None,
                   help="who becomes the target (default: first person detected, as in the paper)")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--detections", action="store_true", help="also write each frame's raw detections")
    p.add_argument("--prefetch", type=int, default=2, metavar="N",
                   help="frames decoded ahead on a reader thread while the model runs (default 2; 0 = serial loop)")
    p.add_argument("--tile-input", default=None, metavar="WxH",
                   help="TILES model input per tile, multiples of 32 (default 800x480; also ROI's first frames)")
    add_roi_flags(p)
    add_bag_input_flags(p)
    add_robot_output_flags(p)
    add_model_flag(p)
    add_backend_flags(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from panotrack.pipeline.detection.pose import PoseEstimator
    from panotrack.pipeline.runner import TrackingPipeline

    if args.max_frames is not None and args.max_frames <= 0:
        raise InputError("--max-frames must be a positive number of frames")
    writable_target(args.out, "--out")  # a folder or a read-only place: said before any work
    if not 0 <= args.prefetch <= 64:
        raise InputError(f"--prefetch must be 0..64 frames, not {args.prefetch}")
    config = PanotrackConfig()
    if args.association:
        config = replace(config, tracker=replace(config.tracker, association=args.association))
    if args.target_rule:
        config = replace(config, target=replace(config.target, rule=args.target_rule))
    if args.tile_input:
        from .detect import parse_size

        config = replace(config, detector=replace(config.detector, tile_input_size=parse_size(args.tile_input, "--tile-input")))
    config = replace(config, detector=backend_config(args, config.detector))
    config = roi_config(args, config)
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    csv = csv_odometry(args)
    src = open_input(args, args.input, decode_threads=READER_DECODE_THREADS if args.prefetch > 0 else None)
    try:
        odo = input_odometry(args, src, csv)
        odometry = odo.odometry
        if odometry is not None and odometry.skipped_rows:
            print(f"panotrack: warning: {odometry.summary()}; first: {odometry.messages[0]}", file=sys.stderr)
        estimator = PoseEstimator(args.model, config.detector)
        pipe = TrackingPipeline(config, estimator, args.strategy, odometry=odometry, egomotion=args.egomotion)
        pipe.prepare()  # the model compiled for every input now, not on the frames that first use them
        # /tf only when odometry or ego-motion gives the robot a pose; an existing --out-bag is refused here
        outputs = robot_outputs(args, src, tf=pipe.egomotion_mode != "none")
    except BaseException:
        src.close()
        raise
    total = src.frame_count
    if total and args.max_frames:
        total = min(total, args.max_frames)
    with src, progress_bar(total, "track", quiet=args.json) as bar:
        run = track_to_files(pipe, src, outputs, args.out, with_detections=args.detections, max_frames=args.max_frames,
                             prefetch=args.prefetch, on_result=lambda res: bar.update(1), name=args.input)
    n, tally = run.frames, run.tally
    summary = {
        "input": str(args.input),
        "out": str(Path(args.out)),
        "strategy": args.strategy,
        "frames": n,
        "skipped_frames": src.skipped,
        **tally.to_json(),
        "fps": run.fps,  # end to end: decode, detection, tracking, writing
        **tally.model_share(run.wall_s * 1000.0),
        "stage_ms_per_frame": tally.stage_breakdown(run.clock, run.wall_s * 1000.0),
        "backend": estimator.describe(),
        "tile_input": tile_input_of(pipe),
        **{k: v for k, v in pipe.summary().items() if k != "frames"},
        **input_summary(src),
        **odo.to_json(),
        **outputs.summary(),
    }
    if args.json:
        print_json(summary)
    else:
        print(f"{args.input}: {n} frames, {len(tally.track_ids)} confirmed tracks, target ids {tally.target_ids}, "
              f"{summary['fps']} fps [{args.strategy}]; tracks written to {os.path.abspath(args.out)}")
        if "out_bag" in summary:
            print(f"ROS 2 bag written to {os.path.abspath(summary['out_bag']['path'])}")
    return 0


def tile_input_of(pipe) -> str | None:
    """"WxH" of the tiles' model input where the run used TILES (the strategy, or ROI's first
    frames before the target is chosen), else None."""
    for strat in (pipe.strategy, pipe.bootstrap):
        size = getattr(strat, "input_size", None) if getattr(strat, "name", None) == "tiles" else None
        if size is not None:
            return f"{size[0]}x{size[1]}"
    return None
