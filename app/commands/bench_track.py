"""`panotrack bench-track`: the tracker's benchmarks on the observation simulator (docs/tracker.md).

(a) seam sweep: the seam_crossings scene over N seeds, ID switches at seam crossings;
(b) timing: the tracking step (predict, associate, update) and re-id for 5 people, both backends;
(c) GNN vs greedy association, and with vs without ego-motion, over the scene suite.
"""
from __future__ import annotations

import os
import platform
import time
from dataclasses import replace

from pipeline.atomic import atomic_write_json
from pipeline.config import TrackerConfig
from pipeline.errors import InputError

from ._common import add_json_flag, print_json

VARIANTS = {
    "gnn (default)": dict(association="gnn"),
    "greedy (ref code)": dict(association="greedy"),
    "gnn, ref birth rule": dict(association="gnn", birth_rule="ref"),
}
# A harder observation model for the association comparison: 8 px keypoint noise, 15 % misses,
# a false positive in 20 % of frames.
NOISY = dict(noise_px=8.0, p_miss=0.15, p_false=0.2)


def register(sub) -> None:
    p = sub.add_parser("bench-track", help="tracker benchmarks on the observation simulator")
    p.add_argument("--seeds", type=int, default=100, help="seeds of the seam sweep (default 100)")
    p.add_argument("--compare-seeds", type=int, default=2, help="seeds per scene for the comparisons (default 2)")
    p.add_argument("--scenes", default=None, help="comma-separated scenes for the comparisons (default: the suite)")
    p.add_argument("--skip", default="", help="comma-separated parts to skip: seam,timing,compare")
    p.add_argument("--out", metavar="FILE", default=None, help="also write the JSON result to FILE")
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from pipeline.scenes.suite import SUITE
    from pipeline.tracking.simbench import run_sim, step_timing, summarise, textured_background

    log = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    if args.seeds < 0 or args.compare_seeds < 0:
        raise InputError("--seeds and --compare-seeds must be >= 0")
    skip = {s.strip() for s in args.skip.split(",") if s.strip()}
    bad = skip - {"seam", "timing", "compare"}
    if bad:
        raise InputError(f"--skip: unknown part(s) {', '.join(sorted(bad))} (seam, timing, compare)")
    scenes = [s.strip() for s in args.scenes.split(",")] if args.scenes else list(SUITE)
    unknown = [s for s in scenes if s not in SUITE]
    if unknown:
        raise InputError(f"--scenes: unknown scene(s) {', '.join(unknown)}; valid: {', '.join(SUITE)}")
    doc: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load": _load()}}
    t_all = time.time()
    if "seam" not in skip:
        t0 = time.time()
        runs = [run_sim("seam_crossings", s, appearance=False) for s in range(args.seeds)]
        doc["seam_sweep"] = summarise(runs) | {"wall_s": round(time.time() - t0, 1),
                                               "seeds_with_seam_switch": [r.seed for r in runs if r.seam_switches]}
        s = doc["seam_sweep"]
        log(f"(a) seam sweep, {args.seeds} seeds: {s['seam_crossings']} clear crossings, {s['seam_switches']} ID switches "
            f"at the seam (seeds {s['seeds_with_seam_switch'] or 'none'}); crossings while hidden by someone: "
            f"{s['seam_crossings_occluded']}, {s['seam_switches_occluded']} switched; {s['id_switches']} ID switches in all")
    if "timing" not in skip:
        img = textured_background()
        doc["timing"] = [step_timing(5, backend=b, image=img) for b in ("batched", "filterpy")]
        for t in doc["timing"]:
            log(f"(b) 5 people, {t['backend']}: track step median {t['track_step_ms']['median']:.3f} ms, "
                f"re-id {t['reid_ms']['median']:.3f} ms, together {t['total_ms']['median']:.3f} ms")
    if "compare" not in skip:
        table = {}
        for name, v in VARIANTS.items():
            cfg = replace(TrackerConfig(), association=v["association"], birth_rule=v.get("birth_rule", "gated"))
            runs = [run_sim(sc, seed, cfg) for sc in scenes for seed in range(args.compare_seeds)]
            table[name] = t = summarise(runs)
            log(f"(c) {name:22s}: ID switches {t['id_switches']:4d}, target tracked {t['target_tracked_mean']:.3f}, "
                f"target one ID {t['target_one_id_fraction']:.2f}, target error {t['target_error_m_mean']} m")
        doc["compare"] = {"scenes": scenes, "seeds": args.compare_seeds, "variants": table}
        crowded = [sc for sc in scenes if len(SUITE[sc].people) >= 3]
        noisy = {}
        for a in ("gnn", "greedy") if crowded else ():
            cfg = replace(TrackerConfig(), association=a)
            runs = [run_sim(sc, seed, cfg, appearance=False, sim_kwargs=NOISY)
                    for sc in crowded for seed in range(args.compare_seeds)]
            noisy[a] = t = summarise(runs)
            log(f"(c) noisy, 3-5 people, {a:6s}: ID switches {t['id_switches']:4d}, "
                f"target error {t['target_error_m_mean']} m")
        doc["compare_noisy"] = {"scenes": crowded, "sim": NOISY, "variants": noisy}
        moving = [sc for sc in scenes if SUITE[sc].robot.moves]
        ego = {}
        for name, use_pose in (("with ego-motion (odometry)", True), ("without (paper)", False)) if moving else ():
            runs = [run_sim(sc, seed, use_pose=use_pose) for sc in moving for seed in range(args.compare_seeds)]
            ego[name] = t = summarise(runs)
            log(f"(c) moving robot, {name:26s}: ID switches {t['id_switches']:3d}, velocity error "
                f"{t['velocity_error_ms_mean']} m/s, target tracked {t['target_tracked_mean']:.3f}")
        doc["egomotion_moving_scenes"] = {"scenes": moving, "variants": ego}
    doc["wall_s"] = round(time.time() - t_all, 1)
    if args.out:
        atomic_write_json(args.out, doc)
    if args.json:
        print_json(doc)
    return 0


def _load():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None
