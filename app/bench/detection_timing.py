"""Timing and recall of the detection strategies (what `panotrack bench-detect` reports).

Per strategy, over the same frames after `warmup` untimed ones:
    stage ms     = mean over frames of DetectionResult.timing_ms[stage]
    fps          = 1000 / mean(total ms)          (the detection stage end to end, decode excluded)
    best frame   = the fastest timed frame (on a shared machine, the nearest to an unloaded run)
    model share  = mean(inference) / mean(total); everything else is pre/post-processing + merge
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import DetectorConfig
from panotrack.pipeline.detection.pose import PoseEstimator
from panotrack.pipeline.detection.strategies import make_strategy
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.sources import open_source
from panotrack.pipeline.scenes.photo_panoramas import default_sample

from .photo_recall import recall_panoramas, recalled, reference_people

STAGES = ("preprocess", "inference", "postprocess", "merge", "total")
BENCH_SIZE = (1920, 960)


@dataclass
class StrategyTiming:
    strategy: str
    frames: int
    ms: dict[str, float]
    detections_per_frame: float
    extra: dict = field(default_factory=dict)

    @property
    def fps(self) -> float:
        return 1000.0 / self.ms["total"] if self.ms["total"] > 0 else float("inf")

    @property
    def model_share(self) -> float:
        return self.ms["inference"] / self.ms["total"] if self.ms["total"] > 0 else 0.0

    def to_json(self) -> dict:
        return {
            "strategy": self.strategy,
            "frames": self.frames,
            "ms": {k: round(v, 3) for k, v in self.ms.items()},
            "fps": round(self.fps, 2),
            "fps_best_frame": round(1000.0 / self.ms["total_best"], 2) if self.ms.get("total_best") else None,
            "model_share": round(self.model_share, 4),
            "non_model_share": round(1.0 - self.model_share, 4),
            "detections_per_frame": round(self.detections_per_frame, 2),
            **self.extra,
        }


def time_strategy(
    name: str,
    estimator: PoseEstimator,
    config: DetectorConfig,
    frames: list[np.ndarray],
    n_frames: int,
    warmup: int = 3,
) -> StrategyTiming:
    """Run a fresh strategy over n_frames (cycling through `frames`) after `warmup` untimed frames."""
    strategy = make_strategy(name, estimator, config)
    H, W = frames[0].shape[:2]
    camera = EquirectCamera(W, H)
    rows: list[dict[str, float]] = []
    count = 0
    for k in range(warmup + n_frames):
        r = strategy.detect(frames[k % len(frames)], camera)
        if k >= warmup:
            rows.append(r.timing_ms)
            count += len(r.detections)
    ms = {s: float(np.mean([row.get(s, 0.0) for row in rows])) for s in STAGES}
    ms["total_median"] = float(np.median([row["total"] for row in rows]))
    # The fastest frame: on a machine shared with other jobs, the closest to an unloaded run.
    best = min(rows, key=lambda row: row["total"])
    ms["total_best"] = float(best["total"])
    ms["inference_best"] = float(best.get("inference", 0.0))
    return StrategyTiming(name, n_frames, ms, count / max(1, n_frames))


def time_interleaved(
    runners: list[tuple[dict, str, PoseEstimator]],
    config: DetectorConfig,
    frames: list[np.ndarray],
    n_frames: int,
    warmup: int = 3,
    rounds: int = 1,
) -> list[StrategyTiming]:
    """`time_strategy` for several (label, strategy, estimator) at once, interleaved: frame k goes
    through every runner in turn before frame k + 1, so a load change on a shared machine hits
    all of them alike; `warmup` untimed frames through every runner first (OpenVINO compiles
    each input shape on its first use), then `rounds` rounds of n_frames, the runners' order
    rotating by one from round to round. Each timing's `extra` is its label (e.g. backend and
    precision) plus `fps_rounds`: per round, 1000 / the median frame's total ms (a burst of
    load on a shared machine moves a mean, hardly a median)."""
    strategies = [make_strategy(name, est, config) for _, name, est in runners]
    H, W = frames[0].shape[:2]
    camera = EquirectCamera(W, H)
    for k in range(warmup):
        for strategy in strategies:
            strategy.detect(frames[k % len(frames)], camera)
    rows: list[list[list[dict]]] = [[[] for _ in range(rounds)] for _ in runners]
    counts = [0] * len(runners)
    k = warmup
    for rnd in range(rounds):
        order = list(range(len(runners)))
        order = order[rnd % len(order):] + order[: rnd % len(order)]
        for _ in range(n_frames):
            frame = frames[k % len(frames)]
            k += 1
            for i in order:
                r = strategies[i].detect(frame, camera)
                rows[i][rnd].append(r.timing_ms)
                counts[i] += len(r.detections)
    out = []
    for (label, name, _), per_round, c in zip(runners, rows, counts):
        rr = [row for rnd in per_round for row in rnd]
        ms = {s: float(np.mean([row.get(s, 0.0) for row in rr])) for s in STAGES}
        ms["total_median"] = float(np.median([row["total"] for row in rr]))
        best = min(rr, key=lambda row: row["total"])
        ms["total_best"] = float(best["total"])
        ms["inference_best"] = float(best.get("inference", 0.0))
        fps_rounds = [round(1000.0 / float(np.median([row["total"] for row in rnd])), 2) for rnd in per_round]
        out.append(StrategyTiming(name, n_frames * rounds, ms, c / max(1, n_frames * rounds),
                                  {**label, "rounds": rounds, "fps_rounds": fps_rounds}))
    return out


def backend_rows(timings: list[StrategyTiming], auto: tuple[str, str] | None) -> list[dict]:
    """One row per backend x precision x strategy, with its speed relative to onnxruntime fp32 on
    the same strategy (same run) and whether it is what `auto` picks here:

        ratio_to_onnxruntime_fp32 = median over rounds r of fps_r / fps_r(onnxruntime fp32)
        ratio_spread              = [min, max] of those per-round ratios
        ratio_of_mean_fps         = fps / fps(onnxruntime fp32), fps = 1000 / mean total ms

    (fps_r: 1000 / the median frame of round r, `time_interleaved`)."""
    ref = {t.strategy: t for t in timings if (t.extra.get("backend"), t.extra.get("precision")) == ("onnxruntime", "fp32")}
    rows = []
    for t in timings:
        row = t.to_json()
        key = (row.get("backend"), row.get("precision"))
        base = ref.get(t.strategy)
        row["ratio_to_onnxruntime_fp32"] = row["ratio_spread"] = row["ratio_of_mean_fps"] = None
        if base is not None and base.fps > 0:
            per_round = [a / b for a, b in zip(t.extra.get("fps_rounds", []), base.extra.get("fps_rounds", [])) if b > 0]
            if per_round:
                row["ratio_to_onnxruntime_fp32"] = round(float(np.median(per_round)), 3)
                row["ratio_spread"] = [round(min(per_round), 3), round(max(per_round), 3)]
            row["ratio_of_mean_fps"] = round(t.fps / base.fps, 3)
        row["auto"] = auto is not None and key == tuple(auto)
        rows.append(row)
    return rows


@dataclass
class TileSizeResult:
    size: tuple[int, int]
    recall: float
    recall_by_hfov: dict[float, float]
    references: int
    ms: float

    def to_json(self) -> dict:
        return {
            "size": f"{self.size[0]}x{self.size[1]}",
            "recall": round(self.recall, 4),
            "recall_by_hfov_deg": {f"{k:g}": round(v, 4) for k, v in self.recall_by_hfov.items()},
            "references": self.references,
            "ms": round(self.ms, 2),
            "fps": round(1000.0 / self.ms, 2) if self.ms > 0 else None,
        }


def recall_study(
    estimator: PoseEstimator,
    config: DetectorConfig,
    tile_sizes: list[tuple[int, int]],
    repeats: int = 2,
    log=lambda s: None,
) -> tuple[list[TileSizeResult], dict]:
    """Recall (photo_recall.py) and mean ms of TILES at each tile input size, and of FULL and ROI
    (ROI steered onto each reference person in turn: the recall of the crop around a target)."""
    log("rendering the recall panoramas")
    panos = recall_panoramas()
    refs = [reference_people(estimator, p) for p in panos]
    n_refs = sum(len(r) for r in refs)

    def by_hfov(hits, hfovs):
        out = {}
        for h in sorted(set(hfovs)):
            sel = [x for x, hh in zip(hits, hfovs) if hh == h]
            out[h] = float(np.mean(sel)) if sel else 0.0
        return out

    # Every candidate runs on each panorama in turn (interleaved), so a load change on a shared
    # machine hits all sizes alike; the first pass is also the warm-up and is not timed.
    candidates = [("tiles", replace(config, tile_input_size=size)) for size in tile_sizes] + [("full", config)]
    strategies = [make_strategy(name, estimator, cfg) for name, cfg in candidates]
    hits: list[list[bool]] = [[] for _ in candidates]
    times: list[list[float]] = [[] for _ in candidates]
    hfovs = [r.hfov_deg for rr in refs for r in rr]
    for rep in range(max(2, repeats)):
        log(f"pass {rep + 1} over {len(panos)} panoramas x {len(candidates)} detectors")
        for pano, rr in zip(panos, refs):
            for k, strategy in enumerate(strategies):
                res = strategy.detect(pano.image, pano.camera)
                if rep == 0:
                    hits[k] += recalled(res, rr)
                else:
                    times[k].append(res.timing_ms["total"])
    results = [
        TileSizeResult(size, float(np.mean(hits[k])), by_hfov(hits[k], hfovs), n_refs, float(np.mean(times[k])))
        for k, size in enumerate(tile_sizes)
    ]
    f_hits, f_ms = hits[-1], float(np.mean(times[-1]))
    full = {"recall": round(float(np.mean(f_hits)), 4), "recall_by_hfov_deg": {f"{k:g}": round(v, 4) for k, v in by_hfov(f_hits, hfovs).items()}, "ms": round(f_ms, 2)}

    log("ROI (crop steered onto each reference person)")
    roi_hits, roi_hfovs = [], []
    for pano, rr in zip(panos, refs):
        for r in rr:
            strategy = make_strategy("roi", estimator, config)
            strategy.set_target((r.neck[0], (r.neck[1] + r.ankle[1]) / 2.0))
            res = strategy.detect(pano.image, pano.camera)
            roi_hits += recalled(res, [r])
            roi_hfovs.append(r.hfov_deg)
    roi = {"target_recall": round(float(np.mean(roi_hits)), 4), "recall_by_hfov_deg": {f"{k:g}": round(v, 4) for k, v in by_hfov(roi_hits, roi_hfovs).items()}}
    return results, {"full": full, "roi": roi, "references": n_refs, "panoramas": len(panos)}


def machine() -> dict:
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    from panotrack.pipeline.detection.pose import available_cores

    return {"cores": available_cores(), "load_avg_1_5_15": load}


def scene_recall_study(
    estimator: PoseEstimator,
    config: DetectorConfig,
    tile_sizes: list[tuple[int, int]],
    frames_per_band: int = 8,
    seed: int = 0,
    log=lambda s: None,
) -> dict:
    """Recall of TILES per tile input size (and FULL) on rendered frames with exact ground truth
    (app.bench.scene_recall: 4 people per frame in each distance band), matched
    with that module's rule. Unmatched detections are counted too (duplicates, false positives)."""
    from panotrack.pipeline.scenes.people import scene_people
    from panotrack.pipeline.scenes.render import PreparedCutOut

    from .scene_recall import BANDS, match, render_band_frame

    names = [f"tiles {w}x{h}" for w, h in tile_sizes] + ["full 640x320"]
    strategies = [make_strategy("tiles", estimator, replace(config, tile_input_size=s)) for s in tile_sizes]
    strategies.append(make_strategy("full", estimator, config))
    prepared = [PreparedCutOut.of(c) for c in scene_people()]
    hits = {n: {b: 0 for b in BANDS} for n in names}
    extra = {n: 0 for n in names}
    people = {b: 0 for b in BANDS}
    for band in BANDS:
        log(f"scenes: band {band[0]:g}-{band[1]:g} m, {frames_per_band} frames")
        for k in range(frames_per_band):
            img, cam, truth = render_band_frame(band, k, seed, prepared)
            people[band] += len(truth)
            for n, strategy in zip(names, strategies):
                res = strategy.detect(img, cam)
                found = match(res.detections, truth, cam.width)
                hits[n][band] += len(found)
                extra[n] += max(0, len(res.detections) - len(found))
    total = sum(people.values())
    return {
        "people": total,
        "frames_per_band": frames_per_band,
        "bands_m": [f"{b[0]:g}-{b[1]:g}" for b in BANDS],
        "results": [
            {
                "detector": n,
                "recall": round(sum(hits[n].values()) / max(1, total), 4),
                "recall_by_band": {f"{b[0]:g}-{b[1]:g}": round(hits[n][b] / max(1, people[b]), 4) for b in BANDS},
                "unmatched_detections": extra[n],
            }
            for n in names
        ],
    }


def bench_frames(path: str | None, limit: int) -> tuple[list[np.ndarray], str]:
    if path is None:
        frames = [default_sample(*BENCH_SIZE).image] + [p.image for p in recall_panoramas(*BENCH_SIZE, hfovs=(20.0, 40.0), offsets=(0.0,), copies=3)]
        return frames, "sample panoramas (bus.jpg / zidane.jpg reprojected)"
    frames = []
    with open_source(path) as src:
        for f in src:
            img = f.image
            if (img.shape[1], img.shape[0]) != BENCH_SIZE:
                img = cv2.resize(img, BENCH_SIZE, interpolation=cv2.INTER_AREA)
            frames.append(img)
            if len(frames) >= limit:
                break
    if not frames:
        raise InputError(f"{path}: no readable frame")
    return frames, str(path)


def markdown(doc: dict) -> str:
    m0, m1 = doc["machine_before"], doc["machine_after"]
    lines = [
        f"Frames: {doc['input']}, {doc['frame_size'][0]}x{doc['frame_size'][1]} ({doc['distinct_frames']} distinct); "
        + (f"model on {doc['backend']['backend']} {doc['backend']['precision']}, {doc['backend']['threads']} threads; " if "backend" in doc else "")
        + f"TILES input {doc['tile_input']} per tile; onnxruntime thread spinning {'on' if doc['thread_spinning'] else 'off'}; "
        f"{m0['cores']} cores, load average (1/5/15 min) "
        f"{m0['load_avg_1_5_15']} before, {m1['load_avg_1_5_15']} after.",
        "",
        *_table_head(["strategy", *(f"{s} ms" for s in STAGES), "frames/s", "model share", "non-model share",
                      "best frame ms (model ms)", "frames/s at best", "people/frame"]),
    ]
    for t in doc["strategies"]:
        lines.append(
            f"| {t['strategy'].upper()} | " + " | ".join(f"{t['ms'][s]:.1f}" for s in STAGES)
            + f" | {t['fps']:.1f} | {100 * t['model_share']:.1f} % | {100 * t['non_model_share']:.1f} % "
            + f"| {t['ms']['total_best']:.1f} ({t['ms']['inference_best']:.1f}) | {t['fps_best_frame']:.1f} | {t['detections_per_frame']:.1f} |"
        )
    if "backends" in doc:
        lines += [
            "",
            f"Backends side by side (interleaved frame by frame, same frames, {doc.get('rounds', 1)} rounds; "
            f"auto = {' '.join(doc['auto'])} here):",
            "",
            *_table_head(["backend", "precision", "strategy", "model ms", "total ms", "frames/s", "frames/s per round",
                          "x onnxruntime fp32 (median of rounds)", "spread of rounds", "non-model share"]),
        ]
        for r in doc["backends"]:
            ratio, spread = r["ratio_to_onnxruntime_fp32"], r.get("ratio_spread")
            lines.append(f"| {r['backend']}{' (auto)' if r['auto'] else ''} | {r['precision']} | {r['strategy'].upper()} | "
                         f"{r['ms']['inference']:.1f} | {r['ms']['total']:.1f} | {r['fps']:.1f} | "
                         f"{' / '.join(f'{x:.1f}' for x in r.get('fps_rounds', []))} | "
                         f"{'-' if ratio is None else f'{ratio:.2f}'} | {'-' if not spread else f'{spread[0]:.2f}-{spread[1]:.2f}'} | "
                         f"{100 * r['non_model_share']:.1f} % |")
    if "tile_sizes" in doc:
        ctx = doc["recall_context"]
        hf = list(doc["tile_sizes"][0]["recall_by_hfov_deg"])
        lines += [
            "",
            f"Recall on {ctx['panoramas']} panoramas, {ctx['references']} reference people (bus.jpg at photo fields of view "
            f"{', '.join(hf)} deg: smaller = smaller people):",
            "",
            *_table_head(["detector", "recall", *(f"recall @{h}°" for h in hf), "ms/frame", "frames/s"]),
        ]
        for r in doc["tile_sizes"]:
            lines.append(
                f"| TILES {r['size']} | {100 * r['recall']:.1f} % | " + " | ".join(f"{100 * r['recall_by_hfov_deg'][h]:.0f} %" for h in hf)
                + f" | {r['ms']:.1f} | {r['fps']:.1f} |"
            )
        f = ctx["full"]
        lines.append(f"| FULL 640x320 | {100 * f['recall']:.1f} % | " + " | ".join(f"{100 * f['recall_by_hfov_deg'][h]:.0f} %" for h in hf) + f" | {f['ms']:.1f} | {1000 / f['ms']:.1f} |")
        r = ctx["roi"]
        lines.append(f"| ROI, target only | {100 * r['target_recall']:.1f} % | " + " | ".join(f"{100 * r['recall_by_hfov_deg'][h]:.0f} %" for h in hf) + " | | |")
    if "scene_recall" in doc:
        sc = doc["scene_recall"]
        lines += [
            "",
            f"Recall on rendered scenes with exact ground truth ({sc['frames_per_band']} frames x 4 people per distance band, "
            f"{sc['people']} people):",
            "",
            *_table_head(["detector", "recall", *(f"{b} m" for b in sc["bands_m"]), "unmatched detections"]),
        ]
        for r in sc["results"]:
            lines.append(f"| {r['detector']} | {100 * r['recall']:.1f} % | "
                         + " | ".join(f"{100 * r['recall_by_band'][b]:.0f} %" for b in sc["bands_m"]) + f" | {r['unmatched_detections']} |")
    return "\n".join(lines) + "\n"


def _table_head(columns: list[str]) -> list[str]:
    """A Markdown table's header and rule: the first column left-aligned, the numbers right-aligned."""
    return ["| " + " | ".join(columns) + " |", "|---|" + "---:|" * (len(columns) - 1)]
