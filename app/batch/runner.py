"""One batch run, from expanded inputs to the dataset report (the `panotrack batch` command and
`bench` call it; the modules beside this one say how each step works):

    inputs -> stamp each, skip the done ones (manifest) -> TrackJobs -> the pool or Ray
      -> results as they finish (progress) -> scores and the report (report.py)

Ctrl-C (or any exception) stops the workers; the temp files of unfinished inputs are removed,
and what finished stays done for the next run.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from panotrack.pipeline.detection import model_store
from panotrack.pipeline.detection.pose import available_cores
from panotrack.pipeline.errors import InputError

from . import manifest
from .inputs import BatchInput
from .pool import WorkerPlan, plan_workers, run_pool
from .report import build_report, score_inputs, write_report
from .settings import BatchSettings
from .task import TaskResult, TrackJob


@dataclass
class Progress:
    """What a display needs: inputs done / total, frames done / expected (None: unknown)."""

    inputs_total: int
    frames_total: int | None
    inputs_done: int = 0
    failed: int = 0
    frames_done: int = 0
    on_change: Callable[["Progress", int], None] = field(default=lambda p, frames: None)

    def frames(self, n: int) -> None:
        self.frames_done += n
        self.on_change(self, n)

    def finished(self, result: TaskResult) -> None:
        self.inputs_done += 1
        self.failed += result.status == "failed"
        self.on_change(self, 0)


@dataclass
class BatchOutcome:
    doc: dict
    markdown: str
    results: dict[str, TaskResult]

    @property
    def failed(self) -> list[TaskResult]:
        return [r for r in self.results.values() if r.status == "failed"]


def frames_expected(inp: BatchInput, max_frames: int | None) -> int | None:
    """The input's frame count as its source declares it (capped by max_frames), None if unknown;
    0 for an input that does not open (its job fails at once and says why)."""
    from panotrack.pipeline.io.sources import open_source

    try:
        with open_source(inp.path) as src:
            n = src.frame_count
    except Exception:
        return 0
    if n is None:
        return max_frames
    return min(n, max_frames) if max_frames else n


def run_batch(inputs: list[BatchInput], out: Path, settings: BatchSettings, *, workers: int | None = None,
              ray: bool = False, ray_address: str | None = None, force: bool = False,
              annotations: Path | None = None, gt_source: str = "keypoints",
              progress: Callable[[Progress, int], None] | None = None,
              on_result: Callable[[TaskResult], None] = lambda r: None,
              on_plan: Callable[[dict], None] = lambda d: None) -> BatchOutcome:
    t0 = time.perf_counter()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file, not a folder")
    if annotations is not None and not Path(annotations).is_dir():
        raise InputError(f"--annotations {annotations} is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    model_path = model_store.check_model(settings.model).path  # a missing model is an error before any work
    fingerprint = settings.fingerprint(model_path)
    manifest.remove_partials(out, [i.name for i in inputs])

    results: dict[str, TaskResult] = {}
    jobs: list[TrackJob] = []
    for inp in inputs:
        stamp = manifest.InputStamp.of(inp.path)
        rec = None if force else manifest.done_record(out, inp.name, stamp, fingerprint)
        if rec is not None:
            results[inp.name] = TaskResult(inp.name, str(inp.path), "skipped", rec.frames, rec.seconds)
        else:
            jobs.append(TrackJob(inp, out, settings, fingerprint, stamp))

    plan, runner, started_ray = WorkerPlan(0, 0), "pool", False
    if jobs:
        if ray:
            from . import ray_runner

            plan = plan_workers(workers, len(jobs), available_cores())
            started_ray = ray_runner.start_ray(ray_address, plan)
            if ray_address and not workers:  # a cluster: one worker per `threads` CPUs it has
                plan = plan_workers(max(1, ray_runner.cluster_cpus() // plan.threads), len(jobs), ray_runner.cluster_cpus())
            runner = f"ray ({ray_address or 'local'})"
        else:
            plan = plan_workers(workers, len(jobs), available_cores())
    on_plan({"plan": plan.to_json(), "runner": runner, "to_do": len(jobs), "skipped": len(inputs) - len(jobs)})

    totals = [frames_expected(j.input, settings.max_frames) for j in jobs] if progress is not None else [None]
    prog = Progress(len(jobs), None if None in totals else sum(totals), on_change=progress or (lambda p, n: None))

    def on_event(kind: str, name: str, value: int) -> None:
        if kind == "frames":
            prog.frames(value)

    try:
        if jobs:
            if ray:
                from .ray_runner import run_ray

                stream = run_ray(jobs, plan, settings.model, on_event)
            else:
                stream = run_pool(jobs, plan, settings.model, on_event)
            for job, result in stream:
                results[job.name] = result
                prog.finished(result)
                on_result(result)
    finally:
        unfinished = [j.name for j in jobs if j.name not in results or results[j.name].status == "failed"]
        manifest.remove_partials(out, unfinished)
        if started_ray:
            import ray as ray_mod

            ray_mod.shutdown()
    tracking_wall = time.perf_counter() - t0
    scored = score_inputs(out, inputs, results, Path(annotations) if annotations else None, gt_source, settings.max_frames)
    meta = {"settings": settings.to_json(), "fingerprint": fingerprint, "plan": plan.to_json(), "runner": runner,
            "gt_source": gt_source, "wall_s": round(time.perf_counter() - t0, 3), "tracking_wall_s": round(tracking_wall, 3)}
    doc, md = build_report(out, inputs, results, scored, settings.strategy, meta)
    write_report(out, doc, md)
    return BatchOutcome(doc, md, results)
