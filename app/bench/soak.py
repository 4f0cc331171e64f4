"""Session soak: create, play to the end and delete a session, many times over, and watch the
server's memory and threads (issue 16, item 7: a server on a robot runs for days).

`run_soak(client, source, cycles)` drives the sessions REST API of a running app (a TestClient or
anything with .post/.get/.delete) and samples the process's resident memory (VmRSS) and its
threads -- the operating system's count, which includes onnxruntime's native pools, and
Python's -- before the first cycle, after the warm-up cycles and at the end. The figures go to
README "Reliability" from `pytest -m soak -s tests/app/server/test_soak.py`.
"""
from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field


END_IDLE_S = 3.0


@dataclass
class Sample:
    cycle: int
    rss_mb: float
    os_threads: int
    py_threads: int


@dataclass
class SoakReport:
    cycles: int
    frames_per_cycle: int
    seconds: float
    samples: list[Sample] = field(default_factory=list)

    def at(self, cycle: int) -> Sample:
        return next(s for s in self.samples if s.cycle == cycle)

    def to_json(self) -> dict:
        return {"cycles": self.cycles, "frames_per_cycle": self.frames_per_cycle, "seconds": round(self.seconds, 1),
                "samples": [asdict(s) for s in self.samples]}

    def summary(self) -> str:
        s = self.samples
        return (f"{self.cycles} create/play/delete cycles ({self.frames_per_cycle} frames each) in {self.seconds:.0f} s: "
                + "; ".join(f"cycle {x.cycle}: RSS {x.rss_mb:.0f} MB, {x.os_threads} threads ({x.py_threads} Python)" for x in s))


def process_status() -> tuple[float, int]:
    """(VmRSS in MB, OS threads) of this process, from /proc/self/status (Linux)."""
    rss, threads = 0.0, 0
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1]) / 1024.0
            elif line.startswith("Threads:"):
                threads = int(line.split()[1])
    return rss, threads


def sample(cycle: int) -> Sample:
    rss, threads = process_status()
    return Sample(cycle, round(rss, 1), threads, threading.active_count())


def run_soak(client, source: str, cycles: int = 200, warmup: int = 20, every: int = 50,
             timeout_s: float = 60.0) -> SoakReport:
    """Each cycle: POST /api/sessions (played at once, as fast as processing allows), wait for
    the end of the source, DELETE it (204 required). Samples at 0, `warmup`, every `every` (each
    after 0.5 s idle) and at the end (after END_IDLE_S idle)."""
    t0 = time.perf_counter()
    report = SoakReport(cycles, 0, 0.0, [sample(0)])
    for i in range(1, cycles + 1):
        r = client.post("/api/sessions", json={"source": source, "autoplay": True, "realtime": False})
        if r.status_code != 201:
            raise RuntimeError(f"cycle {i}: create answered {r.status_code}: {r.text}")
        sid = r.json()["id"]
        deadline = time.monotonic() + timeout_s
        while True:
            info = client.get(f"/api/sessions/{sid}").json()
            if info["state"] in ("ended", "error"):
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"cycle {i}: session {sid} still {info['state']} after {timeout_s} s")
            time.sleep(0.01)
        if info["state"] == "error":
            raise RuntimeError(f"cycle {i}: session failed: {info['message']}")
        report.frames_per_cycle = info["processed"]
        r = client.delete(f"/api/sessions/{sid}")
        if r.status_code != 204:
            raise RuntimeError(f"cycle {i}: delete answered {r.status_code}: {r.text}")
        if i < cycles and (i == warmup or i % every == 0):
            time.sleep(0.5)  # idle pool workers wind down, as between a robot's runs
            report.samples.append(sample(i))
    report.seconds = time.perf_counter() - t0
    time.sleep(END_IDLE_S)  # the end: the server idle, as after a robot's day
    report.samples.append(sample(cycles))
    return report
