"""Atomic writes under concurrency and kills (issue 16, item 9): two writers of the same file
never share a temp name, a failed write leaves the old file and no temp behind, and the temp
file of a killed process is cleaned by the next write."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import pytest

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import AtomicOutput, atomic_write_json, atomic_write_text, clean_stale_temps
from panotrack.pipeline.io.tracks_jsonl import TracksWriter
from panotrack.pipeline.types import FrameResult


def _result(i: int) -> FrameResult:
    return FrameResult(frame=i, t=i / 10, image_size=(64, 32), strategy="roi", target_id=None, tracks=[])


def test_two_writers_of_one_file_have_their_own_temp_names(tmp_path):
    out = tmp_path / "t.jsonl"
    a, b = AtomicOutput(out), AtomicOutput(out)
    assert a.tmp != b.tmp and a.tmp.parent == b.tmp.parent == tmp_path  # same folder: the rename stays atomic


def test_concurrent_track_writers_each_commit_a_whole_file_of_their_own(tmp_path):
    out = tmp_path / "t.jsonl"
    barrier = threading.Barrier(2)
    errors = []

    def write(n):
        try:
            with TracksWriter(out) as w:
                barrier.wait()
                for i in range(n):
                    w.write(_result(i))
        except Exception as exc:  # noqa: BLE001 (the test reports any)
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(n,)) for n in (3, 5)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    lines = out.read_text().splitlines()
    assert len(lines) in (3, 5) and [json.loads(x)["frame"] for x in lines] == list(range(len(lines)))
    assert [p.name for p in tmp_path.iterdir()] == ["t.jsonl"]  # no temp left


def test_an_error_while_writing_keeps_the_old_file_and_no_temp(tmp_path):
    out = tmp_path / "t.jsonl"
    out.write_text("old\n")
    with pytest.raises(RuntimeError):
        with TracksWriter(out) as w:
            w.write(_result(0))
            raise RuntimeError("stopped")
    assert out.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["t.jsonl"]


def test_nan_is_never_written(tmp_path):
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "x.json", {"a": float("nan")})
    assert list(tmp_path.iterdir()) == []


def test_a_killed_writers_temp_is_removed_by_the_next_write(tmp_path):
    out = tmp_path / "t.jsonl"
    # a process that died (its pid is gone) left its temps; a live one's are left alone
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    stale = [tmp_path / f".t.partial-{pid}-0a1b2c3d.jsonl", tmp_path / f".t.jsonl.{pid}-abc123.tmp"]
    live = tmp_path / f".t.partial-{os.getpid()}-deadbeef.jsonl"
    for p in (*stale, live):
        p.write_text("half")
    with TracksWriter(out) as w:
        w.write(_result(0))
    assert not any(p.exists() for p in stale) and live.exists()
    live.unlink()
    assert clean_stale_temps(out) == []


def test_unwritable_targets_are_input_errors_before_any_work(tmp_path):
    for bad in (tmp_path, "/proc/nope/x.json"):
        with pytest.raises(InputError):
            AtomicOutput(bad)
        with pytest.raises(InputError):
            atomic_write_text(bad, "x")
