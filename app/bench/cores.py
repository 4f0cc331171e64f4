"""Core pinning for `panotrack bench-server`: the robot's computer and the viewer's laptop on one machine.

In a deployment the server runs on the robot and the browser on someone's laptop, so the browser's
WebGL never takes CPU from the tracker. On one machine the benchmark emulates that by giving each
side its own cores: this process (baselines and server run alike, every thread) on the first
allowed core with one inference thread, Chromium and the Playwright driver on the rest. Affinity
is inherited by new threads and child processes, so pinning every existing thread at the start is
enough for this process, and a `taskset` wrapper as Chromium's executable covers all its
processes (SwiftShader's workers, which pin themselves, are moved back). `--shared-cores` keeps
the old worst case: everything on every core. Also here: how busy each core was and how much CPU
other processes took meanwhile, which says whether a run was quiet.

Linux only (sched_setaffinity, /proc); the benchmark already reads /proc for its thread breakdown.
"""
from __future__ import annotations

import contextlib
import os
import shlex
import shutil
from dataclasses import dataclass
from pathlib import Path

from panotrack.pipeline.errors import PanotrackError


@dataclass(frozen=True)
class CorePlan:
    pipeline: tuple[int, ...]  # this process: decode, pipeline, server threads (and the baselines)
    browser: tuple[int, ...]  # Chromium and the Playwright driver
    threads: int  # onnxruntime intra-op threads (DetectorConfig.threads); 0 = its default

    @property
    def pinned(self) -> bool:
        return not set(self.pipeline) & set(self.browser)

    def params(self) -> dict:
        """Session parameters that go with the plan (the same for baselines and the server run)."""
        return {"threads": self.threads} if self.threads else {}

    def describe(self) -> str:
        if not self.pinned:
            return f"shared cores: pipeline and browser both on cores {format_cpus(self.pipeline)}"
        return (f"pipeline pinned to core {format_cpus(self.pipeline)} with {self.threads} inference thread"
                f"{'s' if self.threads != 1 else ''}, Chromium pinned to core {format_cpus(self.browser)}")


def plan_cores(allowed, shared: bool) -> CorePlan:
    """The first allowed core for the pipeline, the others for the browser; shared (or one core): all for both."""
    cores = tuple(sorted(set(allowed)))
    if not cores:
        raise PanotrackError("bench: this process may run on no CPU core")
    if shared or len(cores) < 2:
        return CorePlan(cores, cores, 0)
    return CorePlan(cores[:1], cores[1:], 1)


def parse_cpus(text: str) -> set[int]:
    """A kernel CPU list ("0-2,5", as in Cpus_allowed_list) -> {0, 1, 2, 5}."""
    out: set[int] = set()
    for part in text.strip().split(","):
        if not part:
            continue
        lo, _, hi = part.partition("-")
        out.update(range(int(lo), int(hi or lo) + 1))
    return out


def format_cpus(cores) -> str:
    return ",".join(str(c) for c in sorted(cores))


def cpus_allowed(status_text: str) -> set[int]:
    """The Cpus_allowed_list of a /proc/<pid>/status (or task status) text."""
    for line in status_text.splitlines():
        if line.startswith("Cpus_allowed_list:"):
            return parse_cpus(line.split(":", 1)[1])
    raise ValueError("no Cpus_allowed_list line")


def find_taskset() -> str:
    path = shutil.which("taskset")
    if path is None:
        raise PanotrackError("bench: taskset is missing (apt-get install util-linux), or pass --shared-cores")
    return path


def chromium_wrapper(folder: Path, chromium: str, cores, taskset: str) -> Path:
    """An executable script that starts `chromium` on `cores` (Playwright's executable_path)."""
    script = folder / "chromium-pinned"
    script.write_text("#!/bin/sh\n"
                      "# the viewer's cores only; Chromium's child processes inherit the affinity\n"
                      f"exec {shlex.quote(taskset)} -c {format_cpus(cores)} {shlex.quote(chromium)} \"$@\"\n")
    script.chmod(0o755)
    return script


def _tasks(pid: int) -> list[int]:
    try:
        return [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return []


def pin_process(pid: int, cores) -> None:
    """Every thread of `pid` onto `cores` (threads that exit meanwhile are skipped)."""
    for tid in _tasks(pid):
        with contextlib.suppress(ProcessLookupError):
            os.sched_setaffinity(tid, set(cores))


@contextlib.contextmanager
def pinned_self(cores):
    """This process, every thread, on `cores`; the old affinity comes back afterwards."""
    before = os.sched_getaffinity(0)
    pin_process(os.getpid(), cores)
    try:
        yield
    finally:
        pin_process(os.getpid(), before)


def process_cores(pid: int) -> set[int]:
    """The union of the cores the threads of `pid` may run on (empty if it is gone)."""
    out: set[int] = set()
    for tid in _tasks(pid):
        with contextlib.suppress(OSError, ValueError):
            out |= cpus_allowed(Path(f"/proc/{pid}/task/{tid}/status").read_text())
    return out


def read_stat(path: str | Path) -> tuple[str, list[str]]:
    """A /proc/<pid>/stat or /proc/<pid>/task/<tid>/stat -> (command name, the fields after it).

    The name is in parentheses and may itself hold spaces or ')': split at the last ')'.
    fields[1] is the parent pid, fields[11] and fields[12] user and system clock ticks."""
    stat = Path(path).read_text()
    return stat[stat.index("(") + 1 : stat.rindex(")")], stat[stat.rindex(")") + 2 :].split()


def cpu_ticks(fields: list[str]) -> int:
    """User + system clock ticks from read_stat's fields."""
    return int(fields[11]) + int(fields[12])


def descendants(pid: int) -> list[tuple[int, str]]:
    """(pid, command name) of every process below `pid`, from /proc."""
    children: dict[int, list[tuple[int, str]]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            comm, fields = read_stat(f"/proc/{entry}/stat")
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append((int(entry), comm))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child[0])
    return out


def is_chromium(comm: str) -> bool:
    return comm.startswith(("chromium", "chrome"))


def core_times(stat_text: str) -> dict[int, tuple[int, int]]:
    """core -> (busy, total) clock ticks from a /proc/stat text (idle and iowait are not busy)."""
    out = {}
    for line in stat_text.splitlines():
        name, *vals = line.split()
        if name.startswith("cpu") and name[3:].isdigit():
            ticks = [int(v) for v in vals[:8]]  # user nice system idle iowait irq softirq steal
            out[int(name[3:])] = (sum(ticks) - ticks[3] - ticks[4], sum(ticks))
    return out


def core_busy_pct(before: dict, after: dict) -> dict[int, float]:
    """How busy each core was between two core_times readings, in % (whoever ran on it)."""
    out = {}
    for core, (busy, total) in after.items():
        b0, t0 = before.get(core, (0, 0))
        out[core] = round(100.0 * (busy - b0) / (total - t0), 1) if total > t0 else 0.0
    return out


def tree_ticks(pid: int) -> int:
    """CPU clock ticks (user + system) of `pid` and every process below it, alive now."""
    total = 0
    for p in [pid] + [d for d, _ in descendants(pid)]:
        with contextlib.suppress(OSError, ValueError, IndexError):
            total += cpu_ticks(read_stat(f"/proc/{p}/stat")[1])
    return total


class OthersMonitor:
    """How much of the machine processes outside this benchmark used over a window, in %: the
    benchmark's own numbers mean little when this is more than a few per cent."""

    def __init__(self) -> None:
        self._start = self._snapshot()

    @staticmethod
    def _snapshot() -> tuple[int, int, int]:
        cores = core_times(Path("/proc/stat").read_text())
        return sum(b for b, _ in cores.values()), sum(t for _, t in cores.values()), tree_ticks(os.getpid())

    def pct(self) -> float:
        return others_pct(self._start, self._snapshot())


def others_pct(start: tuple[int, int, int], end: tuple[int, int, int]) -> float:
    """(machine busy, machine total, this process tree) ticks at two times -> % used by the rest."""
    (busy0, total0, own0), (busy1, total1, own1) = start, end
    if total1 <= total0:
        return 0.0
    return round(max(0.0, 100.0 * ((busy1 - busy0) - (own1 - own0)) / (total1 - total0)), 1)


def repin_browser(plan: CorePlan) -> int:
    """Chromium's threads that left the browser's cores, put back; returns how many.

    SwiftShader (Chromium's software WebGL) pins its worker threads to cores of its own choosing
    (here: core 0, the pipeline's), overriding the inherited affinity. On a real viewer's laptop
    those threads would be on another machine, so they are moved back once the 3D view is up."""
    moved = 0
    for pid, comm in descendants(os.getpid()):
        if not is_chromium(comm):
            continue
        for tid in _tasks(pid):
            with contextlib.suppress(OSError, ValueError):
                if cpus_allowed(Path(f"/proc/{pid}/task/{tid}/status").read_text()) != set(plan.browser):
                    os.sched_setaffinity(tid, set(plan.browser))
                    moved += 1
    return moved


def check_pinning(plan: CorePlan, browser_expected: bool) -> dict:
    """What the kernel says about this process and the browser now; a pinned plan that did not
    take is an error, not a number."""
    own = process_cores(os.getpid())
    browser = [(pid, process_cores(pid)) for pid, comm in descendants(os.getpid()) if is_chromium(comm)]
    seen = set().union(*(c for _, c in browser)) if browser else set()
    report = {"mode": "pinned" if plan.pinned else "shared", "pipeline_cores": sorted(plan.pipeline),
              "browser_cores": sorted(plan.browser), "inference_threads": plan.threads or "default",
              "server_process_cores_seen": sorted(own), "chromium_processes": len(browser),
              "chromium_cores_seen": sorted(seen)}
    if browser_expected and not browser:
        raise PanotrackError("bench: no Chromium process found under the benchmark: cannot check its cores")
    if plan.pinned:
        if own != set(plan.pipeline):
            raise PanotrackError(f"bench: the server process runs on cores {format_cpus(own)}, "
                                 f"not {format_cpus(plan.pipeline)}: pinning did not take")
        if seen & set(plan.pipeline):
            raise PanotrackError(f"bench: Chromium runs on cores {format_cpus(seen)}, "
                                 f"which include the pipeline's core: pinning did not take")
    return report
