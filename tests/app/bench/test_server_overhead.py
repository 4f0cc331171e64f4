"""`panotrack bench-server`'s own parts, without a model or a browser: how it splits the cores
between the tracker and the browser, the pinned Chromium launcher, that a pinning which did not
take is an error, the machine-load readings, and the command's flags."""
from __future__ import annotations

import contextlib
import os
import subprocess
import threading

import pytest

from panotrack.app.bench import cores as bench_cores
from panotrack.app.bench import server_overhead as bench
from panotrack.app.bench.cores import CorePlan, plan_cores
from panotrack.app.cli import main
from panotrack.pipeline.errors import PanotrackError

ALLOWED = sorted(os.sched_getaffinity(0))
two_cores = pytest.mark.skipif(len(ALLOWED) < 2, reason="needs a process allowed on two cores")


def test_two_or_more_cores_give_the_pipeline_one_core_and_one_inference_thread():
    plan = plan_cores({1, 0}, shared=False)
    assert plan == CorePlan(pipeline=(0,), browser=(1,), threads=1) and plan.pinned
    assert plan.params() == {"threads": 1}  # the same session parameter for baselines and server
    assert plan_cores([3, 1, 2, 0], shared=False).browser == (1, 2, 3)
    assert "core 0 with 1 inference thread, Chromium pinned to core 1" in plan.describe()


def test_shared_cores_or_a_single_core_put_everything_everywhere_with_default_threads():
    for plan in (plan_cores({0, 1}, shared=True), plan_cores({2}, shared=False)):
        assert not plan.pinned and plan.pipeline == plan.browser and plan.threads == 0
        assert plan.params() == {}  # DetectorConfig's default: every core the process may use
        assert plan.describe().startswith("shared cores")
    with pytest.raises(PanotrackError):
        plan_cores(set(), shared=False)


def test_cpu_lists_are_read_as_the_kernel_writes_them():
    assert bench_cores.parse_cpus("0-2,5\n") == {0, 1, 2, 5}
    assert bench_cores.parse_cpus("3") == {3}
    status = "Name:\tchromium\nCpus_allowed:\t2\nCpus_allowed_list:\t1\nMems_allowed_list:\t0\n"
    assert bench_cores.cpus_allowed(status) == {1}
    with pytest.raises(ValueError):
        bench_cores.cpus_allowed("Name:\tx\n")


def test_the_chromium_wrapper_starts_the_browser_on_the_given_cores_with_its_arguments(tmp_path):
    fake = tmp_path / "fake browser"  # a space in the path: the wrapper must quote it
    fake.write_text('#!/bin/sh\ngrep Cpus_allowed_list /proc/self/status\nfor a in "$@"; do echo "arg:$a"; done\n')
    fake.chmod(0o755)
    core = ALLOWED[-1]
    script = bench_cores.chromium_wrapper(tmp_path, str(fake), [core], bench_cores.find_taskset())
    out = subprocess.run([str(script), "--headless", "two words"], capture_output=True, text=True, check=True).stdout
    assert bench_cores.cpus_allowed(out) == {core}
    assert out.splitlines()[1:] == ["arg:--headless", "arg:two words"]


def test_a_missing_taskset_is_a_one_line_error_that_names_the_way_out(monkeypatch):
    monkeypatch.setattr(bench_cores.shutil, "which", lambda name: None)
    with pytest.raises(PanotrackError, match="util-linux.*--shared-cores"):
        bench_cores.find_taskset()


@two_cores
def test_pinning_moves_threads_that_already_run_and_is_undone_afterwards():
    stop = threading.Event()
    th = threading.Thread(target=stop.wait, name="early-thread")
    th.start()  # like OpenBLAS's pool, started at import time before the benchmark pins anything
    try:
        with bench_cores.pinned_self([ALLOWED[0]]):
            assert os.sched_getaffinity(th.native_id) == {ALLOWED[0]}
            assert bench_cores.process_cores(os.getpid()) == {ALLOWED[0]}
            late = []
            t2 = threading.Thread(target=lambda: late.append(os.sched_getaffinity(0)))
            t2.start()
            t2.join()
            assert late == [{ALLOWED[0]}]  # new threads inherit it
        assert os.sched_getaffinity(th.native_id) == set(ALLOWED)
    finally:
        stop.set()
        th.join()


@two_cores
def test_a_pinning_that_did_not_take_is_an_error_not_a_number():
    plan = CorePlan(pipeline=(ALLOWED[0],), browser=tuple(ALLOWED[1:]), threads=1)  # but nothing was pinned
    with pytest.raises(PanotrackError, match="pinning did not take"):
        bench_cores.check_pinning(plan, browser_expected=False)
    with pytest.raises(PanotrackError, match="no Chromium process"):
        bench_cores.check_pinning(plan_cores(ALLOWED, shared=True), browser_expected=True)
    with bench_cores.pinned_self(plan.pipeline):
        report = bench_cores.check_pinning(plan, browser_expected=False)
    assert report["mode"] == "pinned" and report["server_process_cores_seen"] == [ALLOWED[0]]
    assert report["inference_threads"] == 1 and report["chromium_processes"] == 0


def test_core_busy_share_counts_everything_but_idle_and_iowait():
    before = bench_cores.core_times("cpu  9 0 9 9 0 0 0 0 0 0\ncpu0 100 0 0 100 0 0 0 0 0 0\ncpu1 0 0 0 200 0 0 0 0 0 0\n")
    after = bench_cores.core_times("cpu  9 0 9 9 0 0 0 0 0 0\ncpu0 150 0 25 125 0 0 0 0 0 0\ncpu1 10 0 0 280 10 0 0 0 0 0\n")
    assert before == {0: (100, 200), 1: (0, 200)}  # the "cpu" total line is not a core
    assert bench_cores.core_busy_pct(before, after) == {0: 75.0, 1: 10.0}


def test_the_load_of_other_processes_is_the_machine_busy_time_less_the_benchmarks_own():
    # (machine busy ticks, machine total ticks, ticks of this process and its children)
    assert bench_cores.others_pct((1000, 4000, 300), (1150, 4200, 400)) == 25.0
    assert bench_cores.others_pct((0, 0, 0), (100, 200, 100)) == 0.0  # the benchmark alone
    assert bench_cores.others_pct((0, 0, 0), (50, 200, 60)) == 0.0  # tick rounding never reads negative
    assert 0.0 <= bench_cores.OthersMonitor().pct() <= 100.0


def test_the_wall_time_ends_when_the_session_ended_not_when_the_harness_looked():
    events = [{"t": 10.0, "state": "paused"}, {"t": 11.0, "state": "ended"}, {"t": 12.0, "state": "playing"},
              {"t": 15.5, "state": "ended"}]
    assert bench.ended_at(events) == 15.5
    with pytest.raises(PanotrackError, match="no end of video"):
        bench.ended_at(events[:1])


FAKE_RESULT = {
    "cores": {"mode": "pinned", "server_process_cores_seen": [0], "chromium_processes": 8, "chromium_cores_seen": [1],
              "inference_threads": 1, "busy_pct_during_server_run": {0: 99.5, 1: 100.0}},
    "baseline_before_after_ms": [100.0, 102.0], "baseline_ms_per_frame": 101.0, "server_ms_per_frame": 105.0,
    "overhead_pct": 4.0, "baseline_cpu_ms_per_frame": 100.0, "server_cpu_ms_per_frame": 104.0, "cpu_overhead_pct": 4.0,
    "tracker_thread_publish_ms": 0.5, "scene_update_ms": 1.5, "cpu_by_thread_ms_per_frame": {"uvicorn": 3.0},
    "scene_updates": 40, "scene_skipped": 0, "frames_in_3d": 40, "frames_processed": 40, "stream_frames": 40,
    "panorama_images": 30, "browser_animation_fps": 9.0, "browser_cpu_ms_per_frame": {"gpu-process": 90.0},
    "other_processes_cpu_pct": [0.5, 0.4, 0.3], "overhead_pct_runs": [6.0, 4.0, 2.0], "cpu_overhead_pct_runs": [5.0, 4.0, 3.0],
    "median_run": 2,
}


@pytest.mark.parametrize("flags, shared", [([], False), (["--shared-cores"], True)])
def test_bench_server_pins_by_default_and_shares_cores_on_request(monkeypatch, capsys, flags, shared):
    calls = []
    monkeypatch.setattr("panotrack.pipeline.detection.model_store.check_model", lambda path: None)
    monkeypatch.setattr(bench, "run", lambda *a, **kw: calls.append(kw) or FAKE_RESULT)
    assert main(["bench-server", "--frames", "10", *flags]) == 0
    assert calls[0]["shared_cores"] is shared and calls[0]["browser"] is True and calls[0]["repeats"] == 3
    out = capsys.readouterr().out
    assert "cores (pinned): every thread of the server process on 0, 8 Chromium processes on 1" in out
    assert "| overhead, wall time (median run) | 4.0 % |" in out and "40 of 40 processed frames" in out
    assert "6.0 / 5.0 %, 4.0 / 4.0 %, 2.0 / 3.0 %; median 4.0 / 4.0 %" in out
    assert "busy during the server run: core 0 99.5 %, core 1 100.0 %" in out


def test_bench_server_refuses_bad_sizes_in_one_line(capsys):
    assert main(["bench-server", "--size", "big"]) == 2
    err = capsys.readouterr().err
    assert "--size must be WxH" in err and "Traceback" not in err
    assert main(["bench-server", "--repeat", "0"]) == 2
    assert "--repeat must be 1..20" in capsys.readouterr().err


def test_each_server_run_is_compared_with_the_baselines_either_side_of_it():
    # the pipeline drifts from 100 to 120 ms/frame; the server runs add 5 % to their neighbours
    baselines = [100.0, 110.0, 120.0]
    servers = [105.0 * 1.05, 115.0 * 1.05]
    assert bench.paired_overheads(baselines, servers) == pytest.approx([5.0, 5.0])
    # against the first baseline alone the second run would read 20.8 %
    assert 100 * (servers[1] / baselines[0] - 1) == pytest.approx(20.75)
    with pytest.raises(ValueError):
        bench.paired_overheads(baselines, servers[:1])


def test_the_median_run_is_the_middle_one_or_the_lower_middle_one():
    assert bench.median_index([9.0, 2.0, 5.0]) == 2
    assert bench.median_index([9.0, 2.0, 5.0, 1.0]) == 1  # sorted 1, 2, 5, 9: the lower middle, 2.0



def test_thread_roles_include_both_event_loops_executors():
    before = {1: ("bench-uvicorn", 1.0), 2: ("uvloop_0", 0.0), 3: ("asyncio_1", 0.0), 4: ("session-ab", 5.0)}
    after = {1: ("bench-uvicorn", 1.2), 2: ("uvloop_0", 0.1), 3: ("asyncio_1", 0.1), 4: ("session-ab", 9.0)}
    roles = bench.cpu_breakdown(before, after, frames=100)
    assert roles["thread pool: panorama JPEGs, sync routes"] == 2.0  # 0.2 s over 100 frames
    assert roles["uvicorn event loop: HTTP, /ws/tracks, viser proxy"] == 2.0
    assert roles["session worker: decode + pipeline (Python side)"] == 40.0


def test_a_stat_line_splits_at_the_last_parenthesis_of_the_command_name(tmp_path):
    from panotrack.app.bench import cores as bench_cores

    f = tmp_path / "stat"
    f.write_text("4242 (Web Content) x) S 17 4242 4242 0 -1 4194560 100 0 0 0 250 30 0 0 20 0 1 0\n")
    comm, fields = bench_cores.read_stat(f)
    assert comm == "Web Content) x" and fields[1] == "17"  # the parent pid
    assert bench_cores.cpu_ticks(fields) == 280  # user 250 + system 30


def test_every_baseline_is_also_run_with_the_browser_drawing_a_recording_of_the_first(monkeypatch, tmp_path):
    """The order is B C S B C S B C (B: pipeline alone, C: the same with the browser alone drawing
    a recording, S: the server run); each S is compared with the B and the C either side of it."""
    order, recorded = [], []
    walls = iter([100.0, 104.0, 100.0, 104.0, 100.0, 104.0])  # B C B C B C: the browser alone costs 4 %
    servers = iter([110.0, 109.2])

    def fake_baseline(video, strategy, model_path, params, limit=None, keep_results=False):
        if limit is not None:
            order.append("warm-up")
            return {}
        order.append("C" if order and order[-1] == "B" else "B")
        w = next(walls)
        out = {"frames": 100, "wall_ms_per_frame": w, "cpu_ms_per_frame": w}
        if keep_results:
            out["results"] = ["frame results of the first baseline"]
        return out

    class FakeViewer:
        def __init__(self, folder, plan, results, fps, panoramas):
            recorded.append((results, fps, panoramas))

        @contextlib.contextmanager
        def playing(self):
            drawn = {"box": [700, 732]}
            yield drawn
            drawn.update(updates=70, animation_fps=10.0, images=30)

        def close(self):
            order.append("closed")

    def fake_server(video, strategy, model_path, browser, plan):
        order.append("S")
        w = next(servers)
        return {"wall_ms_per_frame": w, "cpu_ms_per_frame": w, "other_processes_cpu_pct": 0.0, "cores": {},
                "session_params": {}, "server_ms_ema": 0.1, "scene_ms_ema": 1.0, "process_ms_ema": 90.0,
                "scene_updates": 100, "scene_skipped": 0, "cpu_by_thread_ms_per_frame": {}, "frames_in_3d": 80,
                "frames": 100, "stream_frames": 100, "images_shown": 30, "browser_animation_fps": 10.0,
                "browser_settle_s": 5.0, "browser_cpu_ms_per_frame": {}, "viewer_3d_box": [700, 732]}

    monkeypatch.setattr(bench, "make_video", lambda out, frames, size: tmp_path / "bench.mp4")
    monkeypatch.setattr(bench, "run_baseline", fake_baseline)
    monkeypatch.setattr(bench, "run_server", fake_server)
    monkeypatch.setattr(bench, "RecordingViewer", FakeViewer)
    monkeypatch.setattr(bench, "viewer_panoramas", lambda video, results: [b"jpeg"])
    r = bench._run(100, (1920, 960), "roi", None, True, CorePlan(pipeline=(0,), browser=(1,), threads=1),
                   lambda s: None, repeats=2)
    assert order == ["warm-up", "B", "C", "S", "B", "C", "S", "B", "C", "closed"]
    assert recorded == [(["frame results of the first baseline"], bench.BENCH_FPS, [b"jpeg"])]  # made once
    assert r["overhead_pct_runs"] == [10.0, 9.2]  # against the pipeline alone
    assert r["overhead_vs_viewer_pct_runs"] == pytest.approx([5.8, 5.0], abs=0.05)  # 110 / 104, 109.2 / 104
    assert r["viewer_alone_cost_pct_runs"] == [4.0, 4.0, 4.0]
    assert r["viewer_alone_3d"][0] == {"updates": 70, "frames": 100, "animation_fps": 10.0, "images": 30}
    assert r["viewer_alone_3d_box"] == r["viewer_3d_box"] == [700, 732]


def test_bench_server_prints_what_the_server_adds_beside_what_the_browser_alone_costs(monkeypatch, capsys):
    viewer_keys = {
        "overhead_vs_viewer_pct_runs": [1.5, 2.5], "cpu_overhead_vs_viewer_pct_runs": [2.0, 3.0],
        "overhead_vs_viewer_pct": 1.5, "cpu_overhead_vs_viewer_pct": 2.0,
        "viewer_alone_cost_pct_runs": [4.0, 6.0, 5.0], "viewer_alone_cost_pct": 5.0,
        "viewer_alone_3d_box": [700, 732], "viewer_3d_box": [700, 732],
        "viewer_alone_3d": [{"updates": 70, "images": 30}, {"updates": 71, "images": 31}, {"updates": 72, "images": 29}],
    }
    monkeypatch.setattr("panotrack.pipeline.detection.model_store.check_model", lambda path: None)
    monkeypatch.setattr(bench, "run", lambda *a, **kw: {**FAKE_RESULT, **viewer_keys})
    assert main(["bench-server", "--frames", "10"]) == 0
    out = capsys.readouterr().out
    assert "(what the server itself adds; wall / CPU): 1.5 / 2.0 %, 2.5 / 3.0 %; median 1.5 / 2.0 %" in out
    assert "slowed the pipeline by 4.0 %, 6.0 %, 5.0 %; median 5.0 %" in out
    assert "recorded frames drawn: 70, 71, 72, panoramas shown: 30, 31, 29" in out
