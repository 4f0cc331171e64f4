"""`panotrack bench-server`: what the server adds to the pipeline's per-frame time (docs/server.md)."""
from __future__ import annotations

from pipeline.errors import InputError

from ._common import add_json_flag, add_model_flag, print_json


def register(sub) -> None:
    p = sub.add_parser("bench-server", help="measure the server's overhead per frame with one headless browser connected")
    p.add_argument("--frames", type=int, default=40, help="frames in the test video (default 40)")
    p.add_argument("--size", default="1920x960", help="frame size WxH (default 1920x960)")
    p.add_argument("--strategy", default="tiles", choices=("full", "tiles", "roi"))
    p.add_argument("--no-browser", action="store_true", help="no Chromium on the page (server alone)")
    add_model_flag(p)
    add_json_flag(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from app.server import bench
    from pipeline import model_store

    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise InputError(f"--size must be WxH, e.g. 1920x960, not {args.size!r}") from None
    if args.frames < 5:
        raise InputError(f"--frames must be at least 5, not {args.frames}")
    model_store.check_model(args.model)
    r = bench.run(args.frames, (w, h), args.strategy, args.model, browser=not args.no_browser,
                  log=(lambda s: None) if args.json else print)
    if args.json:
        print_json(r)
        return 0
    print(f"\n| per frame | ms |\n|---|---|")
    print(f"| pipeline alone (mean of before/after, spread {r['baseline_spread_ms']} ms) | {r['baseline_ms_per_frame']} |")
    print(f"| through the server{'' if args.no_browser else ', one browser connected'} | {r['server_ms_per_frame']} |")
    print(f"| overhead, wall time | {r['overhead_pct']} % |")
    print(f"| CPU of the server process per frame: pipeline alone / through the server | "
          f"{r['baseline_cpu_ms_per_frame']} / {r['server_cpu_ms_per_frame']} |")
    print(f"| overhead, CPU time | {r['cpu_overhead_pct']} % |")
    print(f"| publish step on the tracker's thread (EMA) | {r['tracker_thread_publish_ms']} |")
    print(f"| one 3D scene update, on its own thread (EMA) | {r['scene_update_ms']} |")
    print("\nCPU of the server process by thread, ms per frame:")
    for role, ms in r["cpu_by_thread_ms_per_frame"].items():
        print(f"- {role}: {ms}")
    if "frames_in_3d" in r:
        print(f"\n3D view: {r['scene_updates']} updates sent ({r['scene_skipped']} skipped); "
              f"{r['frames_in_3d']} of {r['frames_processed']} processed frames reached the browser's scene; "
              f"/ws/tracks delivered {r['stream_frames']}; {r['panorama_images']} panorama images shown")
    return 0
