"""`panotrack batch --ray [ADDRESS]`: the same jobs on Ray (imported only with --ray; the
optional extra `pip install 'panotrack[ray]'`).

`ray.init(address=ADDRESS)` joins a running cluster ("auto", "ray://head:10001", ...); with no
address a local Ray instance starts with plan.workers x plan.threads CPUs. One actor per worker
holds a WorkerContext, so each worker loads the pose model once; each actor reserves
`plan.threads` CPUs, which is how Ray keeps a node from being oversubscribed. One task per input:
every actor gets one input, and the next one as soon as it answers (`ray.wait`), so results
stream back in the order they finish and a slow input never holds up the others.

Fault tolerance is Ray's own: an actor whose process or node is lost is restarted
(max_restarts) and the input it was on is tried again (max_task_retries); an input lost twice
fails with a one-line error, the others go on.

Chunks: one task per input, never per chunk of an input. The tracker is a filter: chunk k + 1
needs the tracks, the target and ROI's crop position at the end of chunk k, so handing the
state over makes the chunks of one input run one after another anyway -- no speed-up, only
transfers. Chunks tracked from a fresh state in parallel would give other tracks than `track`
(new ids at every boundary, a new target choice, the UKF warming up again). A dataset has many
more inputs than workers, so inputs keep every worker busy; only one input much longer than all
the others would bound the run (docs/batch.md).

Files: the jobs write their outputs themselves, so on a cluster --out must be a folder every
node sees at the same path (NFS, a shared volume); inputs likewise.
"""
from __future__ import annotations

from typing import Callable, Iterator

from panotrack.pipeline.errors import InputError

from .pool import WorkerPlan
from .task import TaskResult, WorkerContext, one_line, worker_id

MAX_RETRIES = 1


class _Worker:
    """The actor: one WorkerContext (the model sessions) for the actor's lifetime."""

    def __init__(self, model: str | None, threads: int):
        import cv2

        cv2.setNumThreads(threads)
        self.ctx = WorkerContext(model, threads)

    def run(self, job) -> TaskResult:
        return job.run(self.ctx)


def import_ray():
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs Ray: pip install 'panotrack[ray]'") from None
    return ray


PROBE_TIMEOUT_S = 5.0


def probe_address(address: str) -> None:
    """InputError at once when nothing listens at a `host:port` or `ray://host:port` address (Ray
    itself retries for minutes, printing warnings); "auto" and other forms go to Ray as they are."""
    import socket

    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_TIMEOUT_S).close()
    except OSError as exc:
        raise InputError(f"--ray {address}: nothing answers at {host}:{port} ({exc.strerror or exc})") from None


def start_ray(address: str | None, plan: WorkerPlan) -> bool:
    """Connect to the cluster at `address`, or start a local instance; -> True if this call
    started it (then the caller shuts it down). A Ray already initialised in this process (a
    test's ray.init(num_cpus=2)) is used as it is."""
    ray = import_ray()
    if ray.is_initialized():
        return False
    kwargs = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address:
        probe_address(address)
    try:
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=plan.workers * plan.threads, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise InputError(f"--ray {address or ''}: cannot start or reach Ray ({one_line(exc)})".replace("  ", " ")) from None
    return True


def cluster_cpus() -> int:
    ray = import_ray()
    return int(ray.cluster_resources().get("CPU", 1))


def run_ray(jobs: list, plan: WorkerPlan, model: str | None,
            on_event: Callable[[str, str, int], None] = lambda k, n, v: None) -> Iterator[tuple[object, TaskResult]]:
    """Every job on plan.workers actors (module docstring); yields (job, result) as they finish."""
    ray = import_ray()
    Actor = ray.remote(num_cpus=plan.threads, max_restarts=MAX_RETRIES, max_task_retries=MAX_RETRIES)(_Worker)
    actors = [Actor.remote(model, plan.threads) for _ in range(min(plan.workers, len(jobs)))]
    todo = list(jobs)
    running: dict = {}  # ObjectRef -> (actor, job)

    def give(actor) -> None:
        if todo:
            job = todo.pop(0)
            running[actor.run.remote(job)] = (actor, job)
            on_event("start", job.name, 0)

    for a in actors:
        give(a)
    try:
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            ref = ready[0]
            actor, job = running.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as exc:  # the actor died twice under it, or the job raised
                result = TaskResult(job.name, str(getattr(getattr(job, "input", None), "path", job.name)), "failed",
                                    error=f"lost on Ray: {one_line(exc)}", worker=worker_id())
            on_event("frames", job.name, result.frames)
            yield job, result
            give(actor)
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        for a in actors:
            ray.kill(a)
