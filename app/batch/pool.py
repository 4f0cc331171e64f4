"""The local process pool of `panotrack batch` (and `bench --workers`).

`plan_workers(requested, jobs, cores)`: how many worker processes and how many inference threads
each, so that workers x threads <= cores (no oversubscription): by default one worker per core
(at most one per job), each with cores // workers onnxruntime intra-op threads; the worker's
OpenCV and BLAS thread pools get the same count.

`run_pool(jobs, plan, model, on_event)` runs the jobs on a ProcessPoolExecutor with the spawn
start method (no fork of a parent holding threads and a model), one WorkerContext per process
made by the initializer (the model loads once per worker), and yields (job, result) as each job
finishes. Workers ignore SIGINT (the parent decides what Ctrl-C stops) and exit when their parent
is gone. A worker that dies (SIGKILL, out of memory) breaks the executor: the jobs it had not
started go to a new pool; a job that was running when a pool broke runs once more, and fails
with a one-line error if a pool breaks under it a second time.
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import queue as queue_mod
import signal
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable, Iterator

from .task import TaskResult, WorkerContext, one_line, worker_id

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
MAX_ATTEMPTS = 2  # a job running when a pool breaks is tried this many times in all


@dataclass(frozen=True)
class WorkerPlan:
    workers: int
    threads: int  # inference threads per worker

    def to_json(self) -> dict:
        return {"workers": self.workers, "inference_threads_per_worker": self.threads}


def plan_workers(requested: int | None, jobs: int, cores: int) -> WorkerPlan:
    """workers = requested, else min(cores, jobs); threads = max(1, cores // workers).
    A request above the cores is honoured with one thread each (the user asked for it)."""
    cores = max(1, int(cores))
    workers = int(requested) if requested else min(cores, max(1, jobs))
    workers = max(1, min(workers, max(1, jobs)))
    return WorkerPlan(workers, max(1, cores // workers))


# -- the worker side (one per process) ----------------------------------------------------------

# A pool process's own state, made once by the initializer: the process-pool counterpart of a Ray
# actor's attributes. It lives in the worker process only, never in the parent.
_worker: dict = {}


def _init_worker(model: str | None, threads: int, events, parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import cv2

    cv2.setNumThreads(threads)

    def report(kind: str, name: str, value: int) -> None:
        if os.getppid() != parent:  # the batch was killed: do not go on as an orphan
            os._exit(1)
        events.put((kind, name, value))

    _worker["ctx"] = WorkerContext(model, threads, report)


def _run_job(job) -> TaskResult:
    return job.run(_worker["ctx"])


# -- the parent side ----------------------------------------------------------------------------

@contextlib.contextmanager
def _thread_env(threads: int):
    """The BLAS / OpenMP thread counts the spawned workers inherit (read at their numpy import)."""
    old = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update({k: str(threads) for k in THREAD_ENV})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _drain(events, on_event, started: dict, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            kind, name, value = events.get(timeout=0.1)
        except queue_mod.Empty:
            continue
        except (EOFError, OSError):
            return
        if kind == "start":
            started[name] = value
        on_event(kind, name, value)


def _kill(ex: ProcessPoolExecutor) -> None:
    """Stop every worker now (Ctrl-C): the parent cleans up what they leave."""
    procs = list(getattr(ex, "_processes", {}).values())  # the stdlib keeps them here (3.11-3.13)
    for p in procs:
        with contextlib.suppress(Exception):
            p.kill()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(5)
    ex.shutdown(wait=False, cancel_futures=True)


def run_pool(jobs: list, plan: WorkerPlan, model: str | None,
             on_event: Callable[[str, str, int], None] = lambda k, n, v: None) -> Iterator[tuple[object, TaskResult]]:
    """Every job on a pool of plan.workers processes (module docstring); yields (job, result)."""
    ctx = mp.get_context("spawn")
    attempts: dict[str, int] = {}
    todo = list(jobs)
    while todo:
        events = ctx.Queue()
        started: dict[str, int] = {}
        stop = threading.Event()
        drain = threading.Thread(target=_drain, args=(events, on_event, started, stop), daemon=True)
        drain.start()
        broken: list = []
        ex = ProcessPoolExecutor(max_workers=min(plan.workers, len(todo)), mp_context=ctx, initializer=_init_worker,
                                 initargs=(model, plan.threads, events, os.getpid()))
        try:
            # the workers are spawned by submit (one per submit until there are max_workers)
            with _thread_env(plan.threads):
                futures = {ex.submit(_run_job, j): j for j in todo}
            todo = []
            for fut in as_completed(futures):
                job = futures[fut]
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    broken.append(job)
                    continue
                except Exception as exc:  # the job or its result did not pickle, ...
                    result = TaskResult(job.name, str(getattr(getattr(job, "input", None), "path", job.name)), "failed",
                                        error=one_line(exc), worker=worker_id())
                yield job, result
            ex.shutdown(wait=True)
        except BaseException:
            _kill(ex)
            raise
        finally:
            stop.set()
            drain.join(2)
            events.close()
        for job in broken:
            if job.name not in started:
                todo.append(job)  # never began: it was only queued behind the dead worker
                continue
            attempts[job.name] = attempts.get(job.name, 0) + 1
            if attempts[job.name] < MAX_ATTEMPTS:
                todo.append(job)
            else:
                yield job, TaskResult(job.name, str(getattr(getattr(job, "input", None), "path", job.name)), "failed",
                                      error=f"the worker process died while tracking it, {MAX_ATTEMPTS} times "
                                            "(killed, or out of memory)", worker=worker_id())
