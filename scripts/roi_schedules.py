#!/usr/bin/env python3
"""ROI schedules compared (docs/detection.md, "Schedules tried"): several pipeline configs on the
same scenes, interleaved frame by frame (so load changes hit all alike), scored as `panotrack
bench` scores them: per scene the target's M1/M3, every person's M1/M3, people M1, frames/s.

    .venv/bin/python scripts/roi_schedules.py indoor_demo,crowd_five 300 \
        '{"paper": {"roi_looks": 0, "roi_zoom_ref_px": 0}, "l1": {}, "l2": {"roi_looks": 2}}' out/schedules

Arguments: scenes of the suite, frames per scene, {label: params by pipeline.config name}, output folder.
"""
import json, sys, time
from pathlib import Path
import numpy as np
from panotrack.pipeline.config import PanotrackConfig, apply_params
from panotrack.pipeline.scenes.cache import ensure_scene
from panotrack.app.bench.paper_comparison import BenchVideo, run_bench, summarise
from panotrack.pipeline.detection.pose import PoseEstimator
from panotrack.pipeline.runner import TrackingPipeline
from panotrack.pipeline.tracking.odometry import CsvOdometry

scenes = sys.argv[1].split(",")
frames = int(sys.argv[2])
variants = json.loads(sys.argv[3])
out = Path(sys.argv[4] if len(sys.argv) > 4 else "/tmp/range_out/exp")
ests = {}
def make(label, video):
    cfg = apply_params(PanotrackConfig(), variants[label])
    est = ests.setdefault(label, PoseEstimator(None))
    odo = video.video.with_name(video.video.stem + ".odometry.csv")
    return TrackingPipeline(cfg, estimator=est, strategy_name="roi", odometry=CsvOdometry(odo) if odo.is_file() else None).process
vids = [BenchVideo(n, *map(Path, ensure_scene(n))) for n in scenes]
labels = list(variants)
t0 = time.time()
runs = run_bench(vids, labels, make, out, frames)
res = summarise(runs, labels)
for lab in labels:
    for n in scenes:
        r = res[lab][n]
        ap = (r["mot"] or {}).get("all_people") or {}
        pp = " ".join(f"{k}:{v['M1']:.2f}/{(v['M3'] or 0):.2f}" for k, v in (ap.get("per_person") or {}).items())
        med = np.median([x.per_frame_ms for x in runs if x.strategy == lab and x.video == n][0])
        print(f"{lab:10s} {n:18s} M1 {r['M1']:.3f} M3 {r['M3'] if r['M3'] is None else round(r['M3'],3)} pM1 {ap.get('M1') and round(ap['M1'],3)} fps {r['fps']:.1f} med {med:.1f}ms | {pp}")
for lab in labels:
    a = res[lab]["average"]
    allms = np.concatenate([x.per_frame_ms for x in runs if x.strategy == lab])
    print(f"== {lab}: M1 {a['M1']:.3f} M2 {a['M2']:.3f} M3 {a['M3']:.3f} people_M1 {a['people_M1'] and round(a['people_M1'],3)} fps {a['fps']:.1f} median_ms {np.median(allms):.1f} params {variants[lab]}")
print(f"wall {time.time()-t0:.0f}s")
