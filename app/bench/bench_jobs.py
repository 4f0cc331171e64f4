"""`panotrack bench --workers N / --ray`: the bench's videos as jobs of `panotrack batch`'s
machinery (app/batch/pool.py, app/batch/ray_runner.py), one job per video.

A job is compare_on_video on one video (every strategy interleaved on it, as the serial bench
does), in a worker whose pose model sessions (one per strategy) load once and are reused for
the worker's next video; the tracks go to DIR/tracks/ as before. FPS are per-frame processing
times as before, but with `workers` videos at once each worker has cores // workers inference
threads, so they are not comparable with a serial bench's (the report says how many workers).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from panotrack.pipeline.config import DetectorConfig, ScorerConfig
from panotrack.pipeline.detection.pose import available_cores
from panotrack.pipeline.errors import InputError

from .paper_comparison import BenchVideo, RunResult, compare_on_video, processor_factory


@dataclass(frozen=True)
class BenchVideoJob:
    video: BenchVideo
    strategies: tuple[str, ...]
    out: Path
    max_frames: int | None
    gt_source: str
    stride: int

    @property
    def name(self) -> str:
        return self.video.name

    def run(self, ctx) -> list[RunResult]:
        ctx.started(self.name)
        make = processor_factory(lambda strategy: ctx.estimator(DetectorConfig(), key=strategy))
        try:
            return compare_on_video(self.video, list(self.strategies), make, self.out, self.max_frames, self.gt_source,
                                    ScorerConfig(), self.stride, progress=lambda n: ctx.frames(self.name, n))
        finally:
            ctx.frames(self.name, 0, flush=True)


def run_bench_jobs(videos: list[BenchVideo], strategies: list[str], model: str | None, out: Path, max_frames: int | None,
                   gt_source: str, stride: int, workers: int, ray_address: str | None,
                   progress: Callable[[int], None]) -> tuple[list[RunResult], dict]:
    """-> (every run, in the order of `videos` and `strategies`; the plan). A video that fails
    fails the bench (its one-line error), as in the serial bench."""
    from panotrack.app.batch.pool import plan_workers, run_pool

    jobs = [BenchVideoJob(v, tuple(strategies), out, max_frames, gt_source, stride) for v in videos]
    # --ray alone: one worker per core, as `batch --ray`
    plan = plan_workers(workers if workers > 1 or not ray_address else None, len(jobs), available_cores())

    def on_event(kind: str, name: str, value: int) -> None:
        if kind == "frames" and not ray_address:
            progress(value)

    if ray_address:
        from panotrack.app.batch import ray_runner

        started = ray_runner.start_ray(None if ray_address == "local" else ray_address, plan)
        try:
            got = dict((job.name, r) for job, r in ray_runner.run_ray(jobs, plan, model, on_event))
        finally:
            if started:
                import ray

                ray.shutdown()
    else:
        got = dict((job.name, r) for job, r in run_pool(jobs, plan, model, on_event))
    runs: list[RunResult] = []
    for v in videos:
        r = got[v.name]
        if not isinstance(r, list):  # a TaskResult: the job raised or its worker died
            raise InputError(f"bench: {v.name}: {r.error}")
        runs += r
    return runs, plan.to_json() | {"runner": f"ray ({ray_address})" if ray_address else "pool"}
