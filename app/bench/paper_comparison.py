"""The paper's comparison, run here: FULL, TILES, ROI and the MPLT baseline on the same videos.

For each video: a fresh tracker per strategy; every decoded frame goes to all of them in turn
(interleaved, so load changes on a shared machine hit every system alike). Each strategy's
FrameResults go to a tracks JSONL (DIR/tracks/<video>.<strategy>.jsonl), scored against the
video's annotation file exactly as `panotrack score` does (over the frames processed). Speed is
frames per second of the per-frame processing alone (decoding is not counted); each strategy has
its own pose model session (same model), so no strategy pays for another's buffer sizes.
"""
from __future__ import annotations

import contextlib
import json
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from panotrack.pipeline.config import ScorerConfig
from panotrack.pipeline.detection import model_store
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import atomic_write_json, atomic_write_text
from panotrack.pipeline.io.sources import open_source
from panotrack.pipeline.io.tracks_jsonl import TracksWriter, read_tracks
from panotrack.pipeline.scoring import plots
from panotrack.pipeline.scoring.evaluate import Evaluation, evaluate_files
from panotrack.pipeline.scoring.paper_metrics import average_scores
from panotrack.pipeline.scoring.report import mot_markdown, ordering_markdown, paper_ordering, table1_markdown
from panotrack.pipeline.types import ProcessFrame


@dataclass(frozen=True)
class BenchVideo:
    name: str
    video: Path
    annotations: Path
    # a ROS bag's panorama and odometry (None: chosen from the bag; docs/robot.md)
    image_topic: str | None = None
    odom_topic: str | None = None
    odom_frame: str = "odom"
    base_frame: str = "base_link"


@dataclass
class RunResult:
    video: str
    strategy: str
    tracks_path: Path
    frames: int
    seconds: float
    evaluation: Evaluation
    per_frame_ms: list[float] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    def to_json(self) -> dict:
        d = self.evaluation.to_json(with_sequence=True)
        d.update(video=self.video, strategy=self.strategy, tracks=str(self.tracks_path), frames_processed=self.frames,
                 fps=round(self.fps, 3), ms_per_frame_median=round(float(np.median(self.per_frame_ms)), 2) if self.per_frame_ms else None)
        return d


def processor_factory(estimator_for: Callable[[str], object], config=None) -> Callable[[str, BenchVideo], ProcessFrame]:
    """(strategy, video) -> a fresh processor for that video, on `estimator_for(strategy)`'s pose
    model session; a moving robot's odometry CSV beside the video (the scene renderer writes it
    there), else a bag's own, goes to the main pipeline (the MPLT baseline has none). `config`:
    the main pipeline's PanotrackConfig (None: the defaults)."""

    def make(strategy: str, video: BenchVideo):
        from panotrack.pipeline.baselines.mplt import MPLTBaseline

        estimator = estimator_for(strategy)
        if strategy == "mplt":
            return MPLTBaseline(estimator=estimator).process
        from panotrack.pipeline.runner import TrackingPipeline
        from panotrack.pipeline.tracking.odometry import CsvOdometry

        odo = video.video.with_name(video.video.stem + ".odometry.csv")
        odometry = CsvOdometry(odo) if odo.is_file() else _bag_odometry(video)
        return TrackingPipeline(config, estimator=estimator, strategy_name=strategy, odometry=odometry).process

    return make


def _bag_odometry(video: BenchVideo):
    """A bag's own odometry, or None for anything else (or a bag without)."""
    from panotrack.pipeline.io.bag_odometry import read_bag_odometry
    from panotrack.pipeline.io.bag_source import BagSource, is_bag

    if not is_bag(video.video):
        return None
    with BagSource(video.video, video.image_topic) as src:
        return read_bag_odometry(video.video, src.clock, odom_topic=video.odom_topic, odom_frame=video.odom_frame,
                                 base_frame=video.base_frame)


def read_video(path: Path, max_frames: int | None = None, stride: int = 1,
               image_topic: str | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
    """(index, t seconds, BGR frame) of every stride-th of the first max_frames frames."""
    with open_source(path, image_topic=image_topic) as source:
        for fr in source:
            if max_frames is not None and fr.index >= max_frames:
                break
            if fr.index % stride == 0:
                yield fr.index, fr.t, fr.image


def compare_on_video(video: BenchVideo, strategies: list[str], make_processor: Callable[[str, BenchVideo], ProcessFrame],
                     out_dir: Path, max_frames: int | None, gt_source: str, config: ScorerConfig, stride: int = 1,
                     log: Callable[[str], None] = lambda s: None,
                     progress: Callable[[int], None] = lambda n: None) -> list[RunResult]:
    """All strategies on one video, interleaved frame by frame: each frame is decoded once and
    given to every system in turn (the order rotating), so a change in the machine's load
    slows every system alike and the FPS stay comparable."""
    procs = {s: make_processor(s, video) for s in strategies}
    times: dict[str, list[float]] = {s: [] for s in strategies}
    paths = {s: out_dir / "tracks" / f"{video.name}.{s}.jsonl" for s in strategies}
    done: list[int] = []
    with contextlib.ExitStack() as stack:
        writers = {s: stack.enter_context(TracksWriter(paths[s])) for s in strategies}
        for index, t, frame in read_video(video.video, max_frames, stride, video.image_topic):
            k = len(done) % len(strategies)
            done.append(index)
            for s in strategies[k:] + strategies[:k]:
                t0 = time.perf_counter()
                result = procs[s](frame, index, t)
                times[s].append((time.perf_counter() - t0) * 1000.0)
                writers[s].write(result)
            progress(1)
        if not done:
            raise InputError(f"{video.video}: no frames could be read")
    runs = []
    for s in strategies:
        ev = evaluate_files(paths[s], video.annotations, gt_source, config, name=video.name, only_frames=done)
        runs.append(RunResult(video.name, s, paths[s], len(done), sum(times[s]) / 1000.0, ev, times[s]))
    return runs


def run_bench(videos: list[BenchVideo], strategies: list[str], make_processor: Callable[[str, BenchVideo], ProcessFrame],
              out_dir: Path, max_frames: int | None = None, gt_source: str = "keypoints",
              config: ScorerConfig = ScorerConfig(), log: Callable[[str], None] = lambda s: None,
              stride: int = 1, progress: Callable[[int], None] = lambda n: None) -> list[RunResult]:
    """Every video with every strategy (compare_on_video); `progress(n)` after each frame all
    strategies have seen, `log(line)` for each video's scores."""
    runs = []
    for v in videos:
        log(f"{v.name}: {', '.join(strategies)} ...")
        for r in compare_on_video(v, strategies, make_processor, out_dir, max_frames, gt_source, config, stride, log, progress):
            sc = r.evaluation.score
            log(f"{v.name}: {r.strategy}: M1 {sc.m1:.3f}  M2 {sc.m2:.3f}  M3 {'-' if sc.m3 is None else f'{sc.m3:.3f}'}  {r.fps:.2f} fps")
            runs.append(r)
    return runs


def summarise(runs: list[RunResult], strategies: list[str]) -> dict:
    """results[strategy][video] = {M1, M2, M3, fps, ...}, plus results[strategy]['average']."""
    out: dict = {}
    for s in strategies:
        mine = [r for r in runs if r.strategy == s]
        table = {}
        for r in mine:
            sc = r.evaluation.score
            table[r.video] = {"M1": sc.m1, "M2": sc.m2, "M3": sc.m3, "fps": r.fps, "frag": sc.frag,
                              "detection_range_m": sc.detection_range_m, "frames": r.frames,
                              "mot": r.evaluation.mot}
        avg = average_scores([r.evaluation.score for r in mine])
        frames = sum(r.frames for r in mine)
        secs = sum(r.seconds for r in mine)
        avg["fps"] = frames / secs if secs > 0 else None
        # eq. 7-9 over every annotated person, averaged over the multi-person videos
        people = [r.evaluation.mot["all_people"] for r in mine if r.evaluation.mot]
        for key in ("M1", "M2", "M3"):
            vals = [p[key] for p in people if p[key] is not None]
            avg[f"people_{key}"] = float(np.mean(vals)) if vals else None
        avg["people_videos"] = len(people)
        table["average"] = avg
        out[s] = table
    _m3_common(runs, strategies, out)
    return out


def _m3_common(runs: list[RunResult], strategies: list[str], out: dict) -> None:
    """M3 over the frames that every compared system tracked (the paper's three when present):
    eq. 9 averages only tracked frames, so a system that loses far targets gets a smaller M3
    from nearer frames; on common frames the errors compare like with like."""
    group = [s for s in ("tiles", "roi", "mplt") if s in strategies]
    if len(group) < 2:
        group = list(strategies)
    errs: dict[str, list[float]] = {s: [] for s in group}
    for video in dict.fromkeys(r.video for r in runs):
        seqs = {r.strategy: {m.frame: m.error_m for m in r.evaluation.score.sequence if m.tracked}
                for r in runs if r.video == video and r.strategy in group}
        if len(seqs) != len(group):
            continue
        common = set.intersection(*(set(v) for v in seqs.values()))
        for s in group:
            errs[s] += [seqs[s][f] for f in sorted(common)]
    for s in group:
        out[s]["average"]["M3_common"] = float(np.mean(errs[s])) if errs[s] else None
        out[s]["average"]["M3_common_frames"] = len(errs[s])


def machine() -> dict:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count()
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    return {"cpu": platform.processor() or platform.machine(), "cores": cores, "load_1min": load,
            "python": platform.python_version()}


CACHE_PREFIX = "<cache>/"


def portable_path(path: Path, out: Path) -> str:
    """`path` as bench.json holds it, with no machine path where it can: relative to the bench's
    folder `out` (the tracks files), "<cache>/..." inside the panotrack cache (the rendered
    scenes), else absolute."""
    path = Path(path).resolve()
    for base, prefix in ((Path(out), ""), (model_store.cache_dir(), CACHE_PREFIX)):
        try:
            return prefix + path.relative_to(base.resolve()).as_posix()
        except ValueError:
            continue
    return str(path)


def resolve_path(text: str, out: Path) -> Path:
    """The inverse of portable_path."""
    if text.startswith(CACHE_PREFIX):
        return model_store.cache_dir() / text[len(CACHE_PREFIX):]
    path = Path(text)
    return path if path.is_absolute() else Path(out) / path


def rescore(out: Path, gt_source: str, log=lambda s: None):
    """Score the tracks files of an earlier run in `out` again (new scorer or gate), keeping its
    timings -> (out, videos, strategies, runs, meta) for write_report."""
    try:
        old = json.loads((out / "bench.json").read_text())
        videos = [BenchVideo(v["name"], resolve_path(v["video"], out), resolve_path(v["annotations"], out)) for v in old["videos"]]
        strategies = list(old["strategies"])
        meta = {k: old.get(k) for k in ("max_frames", "stride", "machine", "wall_s")}
        old_runs = [(r["video"], r["strategy"], resolve_path(r["tracks"], out), float(r["fps"])) for r in old["runs"]]
    except FileNotFoundError:
        raise InputError(f"--rescore: {out / 'bench.json'} not found") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"--rescore: {out / 'bench.json'} is not a bench result ({exc})") from None
    meta["gt_source"] = gt_source
    by_name = {v.name: v for v in videos}
    runs = []
    for name, strategy, tracks, fps in old_runs:
        frames = sorted(read_tracks(tracks).frames)
        ev = evaluate_files(tracks, by_name[name].annotations, gt_source, ScorerConfig(), name=name, only_frames=frames)
        runs.append(RunResult(name, strategy, tracks, len(frames), len(frames) / fps if fps > 0 else 0.0, ev))
        log(f"{name}: {strategy}: rescored")
    return out, videos, strategies, runs, meta


def _round(x):
    return None if x is None else round(float(x), 1)


def write_report(out: Path, videos, strategies, runs, meta: dict) -> tuple[dict, dict, list]:
    """bench.md, bench.json and the plots in `out` -> (the JSON document, the results table, the ordering claims)."""
    config = ScorerConfig()
    results = summarise(runs, strategies)
    claims = paper_ordering(results)
    doc = {
        "strategies": strategies,
        "videos": [{"name": v.name, "video": portable_path(v.video, out), "annotations": portable_path(v.annotations, out)}
                   for v in videos],
        **meta,
        "results": results,
        "paper_ordering": claims,
        "runs": [r.to_json() | {"tracks": portable_path(r.tracks_path, out)} for r in runs],
    }
    by_strategy = {s: [m for r in runs if r.strategy == s for m in r.evaluation.score.sequence] for s in strategies}
    by_video = {v.name: {r.strategy: r.evaluation.score.sequence for r in runs if r.video == v.name} for v in videos}
    plots.error_vs_distance(by_strategy, out / "error_vs_distance.png", config.distance_bin_m)
    plots.tracked_bars(by_video, out / "tracked_bars.png")
    m = meta.get("machine") or {}
    mf, stride = meta.get("max_frames"), meta.get("stride") or 1
    md = [
        "# panotrack bench\n",
        f"{len(videos)} videos × {len(strategies)} systems, "
        f"{'all frames' if mf is None else f'first {mf} frames of each'}"
        f"{'' if stride == 1 else f', one frame in {stride} processed'}, "
        f"ground truth from {meta.get('gt_source')}. Machine: {m.get('cores')} cores ({m.get('cpu')}), load {_round(m.get('load_1min'))}; "
        "FPS is per-frame processing time on this CPU (no GPU), video decoding excluded.\n",
        table1_markdown(results, strategies),
        "**The paper's ordering**\n",
        ordering_markdown(claims),
    ]
    mot = mot_markdown(results, strategies)
    if mot:
        md += ["**Multi-person videos: every annotated person (eq. 7-9 with N_v = people) and MOT metrics, "
               "ground-plane matching**\n", mot]
    md += ["![error vs distance](error_vs_distance.png)\n", "![tracked / lost](tracked_bars.png)\n"]
    atomic_write_text(out / "bench.md", "\n".join(md))
    atomic_write_json(out / "bench.json", doc)
    return doc, results, claims
