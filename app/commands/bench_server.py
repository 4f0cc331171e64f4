"""`panotrack bench-server`: what the server adds to the pipeline's per-frame time (docs/server.md)."""
from __future__ import annotations

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError

from ._common import add_json_flag, add_model_flag, print_json


def register(sub) -> None:
    p = sub.add_parser("bench-server", help="measure the server's overhead per frame with one headless browser connected")
    p.add_argument("--frames", type=int, default=40, help="frames in the test video (default 40)")
    p.add_argument("--size", default="1920x960", help="frame size WxH (default 1920x960)")
    p.add_argument("--strategy", default="tiles", choices=STRATEGY_NAMES)
    p.add_argument("--no-browser", action="store_true", help="no Chromium on the page (server alone)")
    p.add_argument("--shared-cores", action="store_true",
                   help="pipeline and browser on every core (worst case); default with 2+ cores: the pipeline on "
                        "core 0 with 1 inference thread, Chromium on the others, as on a robot and a laptop")
    p.add_argument("--repeat", type=int, default=3,
                   help="server runs, each between two baselines; the median overhead is reported (default 3)")
    add_model_flag(p)
    add_json_flag(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    from panotrack.app.bench import server_overhead as bench
    from panotrack.app.bench.cores import format_cpus
    from panotrack.pipeline.detection import model_store

    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise InputError(f"--size must be WxH, e.g. 1920x960, not {args.size!r}") from None
    if args.frames < 5:
        raise InputError(f"--frames must be at least 5, not {args.frames}")
    if not 1 <= args.repeat <= 20:
        raise InputError(f"--repeat must be 1..20, not {args.repeat}")
    model_store.check_model(args.model)
    r = bench.run(args.frames, (w, h), args.strategy, args.model, browser=not args.no_browser,
                  shared_cores=args.shared_cores, repeats=args.repeat, log=(lambda s: None) if args.json else print)
    if args.json:
        print_json(r)
        return 0
    c = r["cores"]
    print(f"\ncores ({c['mode']}): every thread of the server process on {format_cpus(c['server_process_cores_seen'])}"
          + (f", {c['chromium_processes']} Chromium processes on {format_cpus(c['chromium_cores_seen'])}"
             if c["chromium_processes"] else "")
          + f"; inference threads: {c['inference_threads']}; busy during the server run: "
          + ", ".join(f"core {k} {v} %" for k, v in c["busy_pct_during_server_run"].items()))
    print(f"\noverhead per server run against the baselines either side (wall / CPU): "
          + ", ".join(f"{w} / {c} %" for w, c in zip(r["overhead_pct_runs"], r["cpu_overhead_pct_runs"]))
          + f"; median {r['overhead_pct']} / {r['cpu_overhead_pct']} %. Details of the median run ({r['median_run']}):")
    if "overhead_vs_viewer_pct" in r:
        print("against the controls either side, the pipeline alone while the browser does the viewer's drawing "
              "from a recording, no server (what the server itself adds; wall / CPU): "
              + ", ".join(f"{w} / {c} %" for w, c in zip(r["overhead_vs_viewer_pct_runs"], r["cpu_overhead_vs_viewer_pct_runs"]))
              + f"; median {r['overhead_vs_viewer_pct']} / {r['cpu_overhead_vs_viewer_pct']} %")
        print(f"the browser alone, drawing the recording, slowed the pipeline by "
              + ", ".join(f"{v} %" for v in r["viewer_alone_cost_pct_runs"]) + f"; median {r['viewer_alone_cost_pct']} %"
              + f" (3D view {r['viewer_alone_3d_box'][0]}x{r['viewer_alone_3d_box'][1]} px there, "
              + (f"{r['viewer_3d_box'][0]}x{r['viewer_3d_box'][1]} px" if r.get("viewer_3d_box") else "?")
              + " in the viewer; per baseline, recorded frames drawn: "
              + ", ".join(f"{d['updates']}" for d in r["viewer_alone_3d"]) + ", panoramas shown: "
              + ", ".join(f"{d['images']}" for d in r["viewer_alone_3d"]) + ")")
    print(f"\n| per frame | ms |\n|---|---|")
    b1, b2 = r["baseline_before_after_ms"]
    print(f"| pipeline alone (mean of before {b1} / after {b2}) | {r['baseline_ms_per_frame']} |")
    print(f"| through the server{'' if args.no_browser else ', one browser connected'} | {r['server_ms_per_frame']} |")
    print(f"| overhead, wall time (median run) | {r['overhead_pct']} % |")
    print(f"| CPU of the server process per frame: pipeline alone / through the server | "
          f"{r['baseline_cpu_ms_per_frame']} / {r['server_cpu_ms_per_frame']} |")
    print(f"| overhead, CPU time (median of the runs) | {r['cpu_overhead_pct']} % |")
    print(f"| publish step on the tracker's thread (EMA) | {r['tracker_thread_publish_ms']} |")
    print(f"| one 3D scene update, on its own thread (EMA) | {r['scene_update_ms']} |")
    print("\nCPU of the server process by thread, ms per frame:")
    for role, ms in r["cpu_by_thread_ms_per_frame"].items():
        print(f"- {role}: {ms}")
    if "frames_in_3d" in r:
        print(f"\n3D view: {r['scene_updates']} updates sent ({r['scene_skipped']} skipped); "
              f"{r['frames_in_3d']} of {r['frames_processed']} processed frames drawn in the browser's scene "
              f"(its page got {r['browser_animation_fps']} animation frames/s); "
              f"/ws/tracks delivered {r['stream_frames']}; {r['panorama_images']} panorama images shown")
        print("Browser CPU, ms per frame: " + ", ".join(f"{k} {v}" for k, v in r["browser_cpu_ms_per_frame"].items()))
    order = "baseline, baseline with the browser alone, server run, ..." if "overhead_vs_viewer_pct" in r else "baseline, server run, ..."
    print(f"Other processes on the machine ({order} in order): "
          f"{' / '.join(str(v) for v in r['other_processes_cpu_pct'])} % of its CPU")
    return 0
