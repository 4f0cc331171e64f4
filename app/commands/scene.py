"""`panotrack scene NAME --out DIR`: render a suite scene to mp4 + ground truth; `--list` the suite."""
from __future__ import annotations

import sys
from dataclasses import replace

from panotrack.pipeline.errors import InputError

from ._common import add_json_flag, print_json


def register(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="render a synthetic 360° scene (real person pixels, exact ground truth) or list the suite",
        description="Render a named scene to DIR/NAME.mp4 with DIR/NAME.json (annotations) and, for a moving "
        "robot, DIR/NAME.odometry.csv; with --bag also as a ROS bag (the frames on an image topic, the robot's "
        "odometry on /odom), as a robot would have recorded it.",
    )
    p.add_argument("name", nargs="?", metavar="NAME", help="scene name (see --list)")
    p.add_argument("--out", metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--seed", metavar="N", default=None, help="random seed for statures, looks and small offsets (default: the scene's own)")
    p.add_argument("--duration", metavar="S", default=None, help="override the scene length in seconds")
    p.add_argument("--size", metavar="WxH", default=None, help="frame size, 2:1 (default 1920x960)")
    p.add_argument("--fps", metavar="F", default=None, help="frame rate (default 30)")
    p.add_argument("--list", action="store_true", help="print one scene name a line with its description")
    p.add_argument("--bag", choices=("mcap", "sqlite3", "rosbag1"), default=None,
                   help="also write the scene as a ROS bag: DIR/NAME_mcap, DIR/NAME_sqlite3 (rosbag2 folders) or DIR/NAME.bag")
    p.add_argument("--bag-image-format", choices=("jpeg", "png", "bgr8", "rgb8", "mono8"), default="jpeg",
                   help="how the bag carries the frames: CompressedImage jpeg/png or raw Image (default jpeg)")
    add_json_flag(p)
    p.set_defaults(func=_run)


def _number(text, what: str, kind):
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a{'n integer' if kind is int else ' number'}, got {text!r}") from None
    return value


def _run(args) -> int:
    from panotrack.pipeline.scenes.suite import SUITE, get_scene

    if args.list:
        if args.json:
            print_json([{"name": n, "description": s.description, "duration_s": s.duration_s, "environment": s.environment,
                         "people": len(s.people), "robot_moves": s.robot.moves} for n, s in SUITE.items()])
        else:
            for n, s in SUITE.items():
                print(f"{n}\t{s.description}")
        return 0
    if not args.name:
        raise InputError("give a scene NAME (or --list); valid scenes: " + ", ".join(SUITE))
    seed = None if args.seed is None else _number(args.seed, "--seed", int)
    if seed is not None and seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {seed}")
    scene = get_scene(args.name, seed)
    if args.duration is not None:
        d = _number(args.duration, "--duration", float)
        if not (0 < d <= 600):
            raise InputError(f"--duration must be in (0, 600] seconds, got {args.duration}")
        scene = replace(scene, duration_s=d)
    if args.size is not None:
        try:
            w, h = (int(v) for v in args.size.lower().split("x"))
        except ValueError:
            raise InputError(f"--size must look like 960x480, got {args.size!r}") from None
        if not (16 <= w <= 8192 and w == 2 * h):
            raise InputError(f"--size must be 2:1 and 16..8192 pixels wide, got {args.size}")
        scene = replace(scene, width=w, height=h)
    if args.fps is not None:
        fps = _number(args.fps, "--fps", float)
        if not (0 < fps <= 120):
            raise InputError(f"--fps must be in (0, 120], got {args.fps}")
        scene = replace(scene, fps=fps)
    if not args.out:
        raise InputError("--out DIR is required to render a scene")

    from panotrack.pipeline.scenes.video import check_output_dir, render_scene

    check_output_dir(args.out)
    bag_path = None
    if args.bag:
        from panotrack.pipeline.io.camera_bag import bag_target

        bag_path = bag_target(args.out, scene.name, args.bag)
        if bag_path.exists():
            raise InputError(f"--bag: {bag_path} exists already; remove it or choose another --out")
    progress = None
    if not args.json and sys.stderr.isatty():
        progress = lambda i, n: print(f"\rrendering {scene.name}: {i}/{n} frames", end="" if i < n else "\n", file=sys.stderr)
    result = render_scene(scene, args.out, progress=progress)
    bag = None
    if bag_path is not None:
        from panotrack.pipeline.io.camera_bag import video_to_bag

        # the bag's frames are the MP4's (decoded), so both inputs give the tracker the same pixels
        bag = video_to_bag(result.video, bag_path, args.bag, poses=scene.robot.pose, image_format=args.bag_image_format,
                           tf=args.bag != "rosbag1")
    if args.json:
        print_json({"scene": scene.name, "seed": scene.seed, "duration_s": scene.duration_s, **result.to_json(),
                    **({"bag": bag} if bag else {})})
    else:
        print(f"{result.video}  ({result.frames} frames, {result.seconds:.1f} s, {result.timing_ms['total']:.0f} ms/frame)")
        print(f"{result.annotations}")
        if result.odometry:
            print(f"{result.odometry}")
        if bag:
            print(f"{bag['path']}  ({bag['images']} images on {bag['image_topic']}, {bag['odometry']} poses on /odom)")
    return 0
