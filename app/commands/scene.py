"""`panotrack scene NAME --out DIR`: render a suite scene to mp4 + ground truth; `--list` the suite."""
from __future__ import annotations

import sys
from dataclasses import replace

from pipeline.errors import InputError

from ._common import add_json_flag, print_json


def register(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="render a synthetic 360° scene (real person pixels, exact ground truth) or list the suite",
        description="Render a named scene to DIR/NAME.mp4 with DIR/NAME.json (annotations) and, for a moving "
        "robot, DIR/NAME.odometry.csv.",
    )
    p.add_argument("name", nargs="?", metavar="NAME", help="scene name (see --list)")
    p.add_argument("--out", metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--seed", metavar="N", default=None, help="random seed for statures, looks and small offsets (default: the scene's own)")
    p.add_argument("--duration", metavar="S", default=None, help="override the scene length in seconds")
    p.add_argument("--list", action="store_true", help="print one scene name a line with its description")
    add_json_flag(p)
    p.set_defaults(func=_run)


def _number(text, what: str, kind):
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a{'n integer' if kind is int else ' number'}, got {text!r}") from None
    return value


def _run(args) -> int:
    from pipeline.scenes.suite import SUITE, get_scene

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
    if not args.out:
        raise InputError("--out DIR is required to render a scene")

    from pipeline.scenes.video import check_output_dir, render_scene

    check_output_dir(args.out)
    progress = None
    if not args.json and sys.stderr.isatty():
        progress = lambda i, n: print(f"\rrendering {scene.name}: {i}/{n} frames", end="" if i < n else "\n", file=sys.stderr)
    result = render_scene(scene, args.out, progress=progress)
    if args.json:
        print_json({"scene": scene.name, "seed": scene.seed, "duration_s": scene.duration_s, **result.to_json()})
    else:
        print(f"{result.video}  ({result.frames} frames, {result.seconds:.1f} s, {result.timing_ms['total']:.0f} ms/frame)")
        print(f"{result.annotations}")
        if result.odometry:
            print(f"{result.odometry}")
    return 0
