"""The batch machinery without the model: input expansion, the worker plan, the manifest's
resume rule, temp-file clean-up, the settings' fingerprint, and the process pool under SIGKILL."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from batch_jobs import AlwaysKillJob, KillOnceJob, RaiseJob, SleepJob

from panotrack.app.batch import manifest
from panotrack.app.batch.inputs import expand_inputs
from panotrack.app.batch.pool import WorkerPlan, plan_workers, run_pool
from panotrack.app.batch.settings import BatchSettings
from panotrack.app.batch.task import one_line
from panotrack.app.cli import main
from panotrack.pipeline.errors import InputError


def touch(p: Path, data: bytes = b"x") -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(data)
    return p


# -- inputs ---------------------------------------------------------------------------------------

def test_a_dataset_folder_gives_its_videos_bags_and_frame_folders_in_name_order(tmp_path):
    d = tmp_path / "set"
    touch(d / "b.mp4"), touch(d / "a.MKV"), touch(d / "a.json"), touch(d / "b.odometry.csv"), touch(d / "notes.txt")
    touch(d / "run1.mcap"), touch(d / ".hidden.mp4")
    touch(d / "frames_x" / "000.png"), touch(d / "frames_x" / "001.png")
    touch(d / "bag2" / "metadata.yaml"), touch(d / "bag2" / "bag2_0.db3")
    touch(d / "deeper" / "c.avi")
    got = [(i.name, i.kind) for i in expand_inputs([str(d)])]
    assert got == [("a", "video"), ("b", "video"), ("bag2", "bag"), ("c", "video"), ("frames_x", "folder"), ("run1", "bag")]


def test_a_folder_of_images_is_one_input_and_a_list_file_names_inputs_relative_to_itself(tmp_path):
    touch(tmp_path / "f" / "0.jpg")
    touch(tmp_path / "v" / "x.mp4")
    lst = tmp_path / "sets" / "list.txt"
    lst.parent.mkdir()
    lst.write_text("# my dataset\n\n../f\n../v/x.mp4\n../v/x.mp4\n")
    assert [(i.name, i.kind) for i in expand_inputs([str(tmp_path / "f")])] == [("f", "folder")]
    assert [(i.name, i.kind) for i in expand_inputs([str(lst)])] == [("f", "folder"), ("x", "video")]


@pytest.mark.parametrize("layout,argv,message", [
    ({}, ["missing.mp4"], "missing.mp4 not found"),
    ({"empty/readme.md": b"x"}, ["empty"], "holds no videos"),
    ({"a/clip.mp4": b"x", "b/clip.mp4": b"x"}, ["a", "b"], "share the name 'clip'"),
    ({"l.txt": b"nothere.mp4\n"}, ["l.txt"], "l.txt: line 1: "),
])
def test_bad_inputs_are_one_error_before_any_work(tmp_path, layout, argv, message):
    for rel, data in layout.items():
        touch(tmp_path / rel, data)
    with pytest.raises(InputError, match=message):
        expand_inputs([str(tmp_path / a) for a in argv])


def test_bad_command_lines_are_one_line_and_exit_2(tmp_path, capsys):
    touch(tmp_path / "x.mp4")
    touch(tmp_path / "file")
    for argv in (["batch", str(tmp_path / "nope.mp4"), "--out", str(tmp_path / "o")],
                 ["batch", str(tmp_path / "x.mp4"), "--out", str(tmp_path / "o"), "--workers", "0"],
                 ["batch", str(tmp_path / "x.mp4"), "--out", str(tmp_path / "file")],
                 ["batch", str(tmp_path / "x.mp4"), "--out", str(tmp_path / "o"), "--annotations", str(tmp_path / "none")],
                 ["batch", str(tmp_path / "x.mp4"), "--out", str(tmp_path / "o"), "--model", str(tmp_path / "no.onnx")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("panotrack: error: ") and "\n" not in err, err
    assert not (tmp_path / "file").is_dir()


# -- the plan ------------------------------------------------------------------------------------

@pytest.mark.parametrize("requested,jobs,cores,plan", [
    (None, 10, 2, WorkerPlan(2, 1)),   # one worker per core, one thread each
    (None, 1, 2, WorkerPlan(1, 2)),    # one input: one worker with both cores
    (1, 10, 2, WorkerPlan(1, 2)),
    (None, 3, 16, WorkerPlan(3, 5)),   # 3 x 5 = 15 <= 16
    (4, 10, 2, WorkerPlan(4, 1)),      # asked for more workers than cores: one thread each
    (8, 2, 16, WorkerPlan(2, 8)),      # never more workers than inputs
])
def test_workers_times_threads_never_exceed_the_cores(requested, jobs, cores, plan):
    got = plan_workers(requested, jobs, cores)
    assert got == plan
    assert got.workers * got.threads <= max(cores, got.workers)


# -- manifest -------------------------------------------------------------------------------------

def test_an_input_is_done_only_with_its_record_its_stamp_its_settings_and_its_outputs(tmp_path):
    out, video = tmp_path / "out", touch(tmp_path / "v.mp4", b"12345")
    out.mkdir()
    stamp = manifest.InputStamp.of(video)
    assert stamp.size == 5
    touch(out / "v.tracks.jsonl"), touch(out / "v.summary.json")
    manifest.write_record(out, manifest.Record("v", str(video), "video", stamp, "abc", ["v.tracks.jsonl", "v.summary.json"], 7, 1.0))
    assert manifest.done_record(out, "v", stamp, "abc").frames == 7
    assert manifest.done_record(out, "v", stamp, "other settings") is None
    os.utime(video, ns=(stamp.mtime_ns + 10**9, stamp.mtime_ns + 10**9))
    assert manifest.done_record(out, "v", manifest.InputStamp.of(video), "abc") is None
    (out / "v.summary.json").unlink()
    assert manifest.done_record(out, "v", stamp, "abc") is None
    manifest.forget(out, "v")
    assert manifest.read_record(out, "v") is None
    (out / "x.batch.json").write_text("{not json")
    assert manifest.read_record(out, "x") is None


def test_a_folder_stamp_changes_when_a_file_in_it_changes(tmp_path):
    touch(tmp_path / "f" / "0.png", b"ab"), touch(tmp_path / "f" / "1.png", b"cde")
    s = manifest.InputStamp.of(tmp_path / "f")
    assert s.size == 5
    touch(tmp_path / "f" / "1.png", b"cdef")
    assert manifest.InputStamp.of(tmp_path / "f") != s


def test_partials_of_the_named_inputs_are_removed_and_nothing_else(tmp_path):
    names = [".a.tracks.partial.jsonl", ".a.tracks.partial-4242-0a1b2c3d.jsonl", ".a.summary.json.k2j3.tmp", ".a.batch.json.zz.tmp", ".ab.tracks.partial.jsonl",
             "a.tracks.jsonl", ".b.tracks.partial.jsonl"]
    for n in names:
        touch(tmp_path / n)
    touch(tmp_path / ".a.rosbag2.x8y.partial" / "a.rosbag2" / "a.rosbag2_0.mcap")  # the bag writer's temp folder
    names.append(".a.rosbag2.x8y.partial")
    gone = {p.name for p in manifest.remove_partials(tmp_path, ["a"])}
    assert gone == {".a.tracks.partial.jsonl", ".a.tracks.partial-4242-0a1b2c3d.jsonl", ".a.summary.json.k2j3.tmp", ".a.batch.json.zz.tmp", ".a.rosbag2.x8y.partial"}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(set(names) - gone)


def test_the_fingerprint_follows_what_decides_the_tracks_not_how_fast_they_come(tmp_path):
    model = touch(tmp_path / "m.onnx", b"model")
    base = BatchSettings().fingerprint(model)
    assert BatchSettings(strategy="tiles").fingerprint(model) != base
    assert BatchSettings(max_frames=5).fingerprint(model) != base
    other = [a for a in _associations() if a != "gnn"][0]
    assert BatchSettings(association=other).fingerprint(model) != base
    assert BatchSettings().config(threads=1).detector.threads == 1
    assert BatchSettings().fingerprint(model) == base
    touch(model, b"other model")
    assert BatchSettings().fingerprint(model) != base


def _associations():
    import typing

    from panotrack.pipeline.config import AssociationName
    return typing.get_args(AssociationName)


def test_one_line_keeps_a_user_error_as_it_is_and_names_a_bug():
    assert one_line(InputError("clip.mp4 is truncated")) == "clip.mp4 is truncated"
    assert one_line(ValueError("bad\nvalue")) == "ValueError: bad"
    assert one_line(MemoryError()) == "MemoryError"


# -- the pool ---------------------------------------------------------------------------------

def test_the_pool_gives_each_worker_its_thread_share_and_streams_frames(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    events = []
    results = {r.name: r for _, r in run_pool([SleepJob(f"j{i}") for i in range(4)], WorkerPlan(2, 1), None,
                                               lambda k, n, v: events.append((k, n, v)))}
    assert sorted(results) == ["j0", "j1", "j2", "j3"]
    for r in results.values():
        assert r.status == "done" and r.inference_threads == 1 and r.extra["cv2_threads"] == 1
        assert r.extra["env"] == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    assert len({r.extra["pid"] for r in results.values()}) <= 2 and os.getpid() not in {r.extra["pid"] for r in results.values()}
    assert sum(v for k, _, v in events if k == "frames") == 12
    assert {n for k, n, _ in events if k == "start"} == set(results)
    assert "OMP_NUM_THREADS" not in os.environ  # the parent's own environment is as it was


def test_a_sigkilled_worker_costs_a_retry_not_the_batch(tmp_path):
    jobs = [SleepJob("a", 20), KillOnceJob("victim", tmp_path / "marker"), SleepJob("b", 20), SleepJob("c")]
    results = {r.name: r for _, r in run_pool(jobs, WorkerPlan(2, 1), None)}
    assert (tmp_path / "marker").exists()  # it really was killed once
    assert {n: r.status for n, r in results.items()} == {"a": "done", "victim": "done", "b": "done", "c": "done"}


def test_an_input_that_kills_its_worker_every_time_fails_alone(tmp_path):
    results = {r.name: r for _, r in run_pool([AlwaysKillJob("bad"), SleepJob("ok1"), SleepJob("ok2"), RaiseJob("raises")],
                                               WorkerPlan(2, 1), None)}
    assert results["bad"].status == "failed" and "worker process died" in results["bad"].error
    assert results["ok1"].status == results["ok2"].status == "done"
    assert results["raises"].status == "failed" and results["raises"].error == "RuntimeError: boom"


def test_serve_refuses_a_tracks_dir_that_is_not_a_folder(tmp_path):
    from panotrack.app.server.settings import Settings

    with pytest.raises(InputError, match="--tracks-dir .* is not a folder"):
        Settings(data_dirs=(tmp_path,), tracks_dirs=(tmp_path / "none",), enable_viser=False, open_default_session=False)
    assert Settings(data_dirs=(tmp_path,), tracks_dirs=(tmp_path,)).tracks_dirs == (tmp_path.resolve(),)


def test_a_ray_address_where_nothing_listens_is_one_line_at_once(tmp_path, capsys):
    import socket

    from panotrack.app.batch.ray_runner import probe_address

    with socket.socket() as s:  # a port that was free a moment ago, and nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
        with pytest.raises(InputError, match=f"nothing answers at 127.0.0.1:{port}"):
            probe_address(address)
    probe_address("auto")  # not a host:port: left to Ray


def test_ray_is_imported_only_with_ray():
    import subprocess
    import sys

    code = ("import sys; from panotrack.app.cli import build_parser; build_parser(); import panotrack.app.batch.runner, panotrack.app.batch.pool, "
            "panotrack.app.bench.bench_jobs; assert 'ray' not in sys.modules, 'ray imported'")
    res = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[3], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
