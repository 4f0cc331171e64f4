"""The local process pool of `panotrack batch` (and `bench --workers`).

`plan_workers(requested, jobs, cores)`: how many worker processes and how many inference threads
each, so that workers x threads <= cores (no oversubscription): by default one worker per core
(at most one per job), each with cores // workers onnxruntime intra-op threads; the worker's
OpenCV and BLAS thread pools get the same count.

`run_pool(jobs, plan, model, on_event)` runs the jobs on a ProcessPoolExecutor with the spawn
start method (no fork of a parent holding threads and a model), one WorkerContext per process
made by the initializer (the model loads once per worker), and yields (job, result) as each job
finishes. Workers ignore SIGINT (the parent decides what Ctrl-C stops) and exit when their parent
is gone. A worker that dies (SIGKILL, out of memory) breaks the executor: the jobs that were
running then run again one at a time, each alone (so one that kills its worker again is known to
be the culprit, fails with a one-line error, and takes no innocent input with it), and the jobs
not started yet go on in a new pool.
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


def _round(jobs: list, workers: int, plan: WorkerPlan, model: str | None, events, on_event) -> Iterator[tuple]:
    """One executor over `jobs`: yields ("result", job, TaskResult) as each finishes, then, if a
    worker died, ("broken", job, started) for each job the broken executor did not finish."""
    started: dict[str, int] = {}
    stop = threading.Event()
    drain = threading.Thread(target=_drain, args=(events, on_event, started, stop), daemon=True)
    drain.start()
    broken: list = []
    ex = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn"),
                             initializer=_init_worker, initargs=(model, plan.threads, events, os.getpid()))
    try:
        # the workers are spawned by submit (one per submit until there are max_workers)
        with _thread_env(plan.threads):
            futures = {ex.submit(_run_job, j): j for j in jobs}
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                result = fut.result()
            except BrokenProcessPool:
                broken.append(job)
                continue
            except Exception as exc:  # the job or its result did not pickle, ...
                result = _failed(job, one_line(exc))
            yield "result", job, result
        ex.shutdown(wait=True)
    except BaseException:
        _kill(ex)
        raise
    finally:
        stop.set()
        drain.join(2)
    for job in broken:
        yield "broken", job, job.name in started


def _failed(job, error: str) -> TaskResult:
    return TaskResult(job.name, str(getattr(getattr(job, "input", None), "path", job.name)), "failed", error=error,
                      worker=worker_id())


def run_pool(jobs: list, plan: WorkerPlan, model: str | None,
             on_event: Callable[[str, str, int], None] = lambda k, n, v: None) -> Iterator[tuple[object, TaskResult]]:
    """Every job on a pool of plan.workers processes (module docstring); yields (job, result).

    When a worker dies, the executor stops every worker: the jobs that had started are suspects,
    each run again alone in a pool of one (one that dies again is the culprit and fails); the
    jobs that had not started go on in a new pool."""
    ctx = mp.get_context("spawn")
    # a manager's queue: a put is a call to the manager process, finished before put returns, so a
    # worker killed right after reporting "start" has reported it; and a killed worker holds no
    # lock that the others need (an mp.Queue's feeder thread or a SimpleQueue's lock would)
    with ctx.Manager() as manager:
        events = manager.Queue()
        todo = list(jobs)
        while todo:
            suspects, requeue = [], []
            for kind, job, x in _round(todo, plan.workers, plan, model, events, on_event):
                if kind == "result":
                    yield job, x
                else:
                    (suspects if x else requeue).append(job)
            for job in suspects:
                for kind, j, x in _round([job], 1, plan, model, events, on_event):
                    yield j, (x if kind == "result" else _failed(
                        j, "the worker process died while tracking it, twice (killed, or out of memory)"))
            if requeue and not suspects and len(requeue) == len(todo):
                for job in requeue:  # no job started and none finished: never loop on it
                    yield job, _failed(job, "the worker processes died before starting it")
                requeue = []
            todo = requeue
