"""Every command over a table of bad inputs (issue 16's probe, items 4, 8 and 10, and the mistakes
that were already handled): exit 2, one line on stderr starting `panotrack: error:`, and no file
created or changed anywhere in the working folder. In-process (fast), plus the cases that only a
real process shows: a closed pipe, a full disk, a server that must not hang at start-up."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from panotrack.app.cli import main

from panel_fixtures import doc_with, make_video, person, write_tracks

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("sweep")
    make_video(d / "clip.mp4", frames=5)
    cv2.imwrite(str(d / "1px.png"), np.zeros((1, 1, 3), np.uint8))
    (d / "notvideo.mp4").write_bytes(b"this is not a video")
    (d / "folder").mkdir()
    (d / "existing.json").write_text('{"keep": true}\n')
    write_tracks(d / "t.jsonl", range(5))
    good = doc_with([person(0)], target_track_id=1)
    (d / "a.json").write_text(json.dumps(good))
    for name, camera in (("cam_neg.json", {"height_m": -1}), ("cam_zero.json", {"height_m": 0}),
                         ("fov_zero.json", {"fov_h_deg": 0}), ("ankle5.json", {"ankle_height_m": 5})):
        (d / name).write_text(json.dumps({**good, "camera": camera}))
    (d / "nan.json").write_text(json.dumps(good).replace('"version": 0', '"version": 0, "camera": {"height_m": NaN}'))
    (d / "tid.json").write_text(json.dumps(doc_with([person(0, track=1, is_target=True)])).replace('"track_id": 1', '"track_id": 1e300'))
    (d / "bad.jsonl").write_text("not json\n")
    (d / "odd.csv").write_text("t,x\n0,1\n")
    return d


BAD = [  # (command line, what its error line must name)
    # detect (issue item 8, and the ones that already passed)
    ("detect --fov -1 0", "fov_h_deg"),
    ("detect --fov nan nan", "finite"),
    ("detect --fov 1e308 1e308", "fov_h_deg"),  # item 10
    ("detect --tile-input 32000x32000", "at most 4096"),  # was 35 s, then a 34 GiB MemoryError
    ("detect --tile-input 100x100", "multiples of 32"),
    ("detect --tile-input big", "must look like"),
    ("detect --overlay o.xyz", "--overlay o.xyz"),
    ("detect --out /proc/nope/d.json", "--out /proc/nope/d.json"),
    ("detect --out folder", "is a folder"),
    ("detect --max-frames 0", "--max-frames"),
    ("detect missing.mp4", "missing.mp4 not found"),
    ("detect notvideo.mp4 --out existing.json", "cannot be opened as a video"),
    ("detect --strategy nope", "--strategy"),
    ("detect --bogus", "--bogus"),
    # track
    ("track clip.mp4 --out folder", "is a folder"),
    ("track clip.mp4 --out /proc/x/t.jsonl", "--out /proc/x/t.jsonl"),
    ("track missing.mp4 --out out.jsonl", "missing.mp4 not found"),
    ("track notvideo.mp4 --out existing.json", "cannot be opened as a video"),
    ("track clip.mp4 --out out.jsonl --max-frames -1", "--max-frames"),
    ("track clip.mp4", "--out"),
    ("track clip.mp4 --out out.jsonl --association nope", "--association"),
    ("track clip.mp4 --out out.jsonl --odometry missing.csv", "missing.csv"),
    ("track clip.mp4 --out out.jsonl --odometry odd.csv", "lacks column"),
    # score (item 10: camera values that gave M1 0.000 without a word)
    ("score t.jsonl", "pairs"),
    ("score t.jsonl missing.json", "missing.json"),
    ("score t.jsonl cam_neg.json", "height_m"),
    ("score t.jsonl cam_zero.json", "height_m"),
    ("score t.jsonl fov_zero.json", "fov_h_deg"),
    ("score t.jsonl ankle5.json", "ankle_height_m"),
    ("score t.jsonl nan.json", "finite"),
    ("score t.jsonl tid.json", "track_id"),
    ("score bad.jsonl a.json", "bad.jsonl: line 1"),
    ("score t.jsonl a.json --gate-bearing -1", "--gate-bearing"),
    ("score t.jsonl a.json --gate-bearing nan", "--gate-bearing"),
    # serve (item 4: these hung or started broken)
    ("serve --viser-port 99999", "--viser-port"),
    ("serve --viser-port -5", "--viser-port"),
    ("serve --port 70000", "--port"),
    ("serve --annotations existing.json", "is a file"),
    ("serve 1px.png", "1x1 px"),
    ("serve missing.mp4", "missing.mp4"),
    ("serve notvideo.mp4", "cannot be opened as a video"),
    ("serve --host 0.0.0.0", "--token"),
    ("serve --allowed-host http://evil.example/", "--allowed-host"),
    ("serve --data-dir missing", "--data-dir"),
    ("serve --foxglove-port 99999", "--foxglove-port"),
    ("serve --strategy nope", "--strategy"),
    # others
    ("nope", "invalid choice: 'nope'"),
    ("model nope", "invalid choice: 'nope'"),
    ("scene --bogus", "--bogus"),
]


def _tree(d: Path) -> dict:
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns, p.read_bytes() if p.is_file() else b"")
            for p in sorted(d.rglob("*"))}


@pytest.mark.parametrize("command, names", BAD)
def test_a_bad_input_is_one_line_exit_2_and_leaves_every_file_alone(command, names, work, capsys, monkeypatch):
    """`names`: what the line must mention (the flag, field or file at fault), so the case fails
    for its own reason and not for another mistake the command line happens to hold."""
    monkeypatch.chdir(work)
    monkeypatch.delenv("PANOTRACK_TOKEN", raising=False)
    before = _tree(work)
    try:
        code = main(command.split())
    except SystemExit as exc:  # argparse
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (command, err)
    assert len(err) == 1 and err[0].startswith("panotrack: error: "), (command, err)
    assert names in err[0], (command, err)
    assert _tree(work) == before, f"{command} changed the folder"


def _cli(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("PANOTRACK_TOKEN", None)
    kw.setdefault("stdout", subprocess.PIPE)
    return subprocess.run([sys.executable, "-m", "panotrack", *args], env=env, stderr=subprocess.PIPE, text=True,
                          timeout=60, **kw)


def test_score_into_a_closed_pipe_stops_quietly(work):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, "-m", "panotrack", "score", "t.jsonl", "a.json", "--json", "--sequence"],
                            cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # `| head -0`: the reader is gone before the first line is written
    err = proc.stderr.read().decode()
    assert proc.wait(60) in (0, 141) and "Traceback" not in err and "Exception ignored" not in err, err


def test_score_onto_a_full_disk_is_one_line(work):
    with open("/dev/full", "w") as full:
        r = _cli(["score", "t.jsonl", "a.json", "--json"], cwd=work, stdout=full)
    errors = [ln for ln in r.stderr.strip().splitlines() if not ln.startswith("panotrack: warning: ")]
    assert r.returncode == 2 and errors == ["panotrack: error: cannot write the output (No space left on device)"], r.stderr


def test_serve_with_a_bad_viser_port_exits_at_once_instead_of_hanging(work):
    r = _cli(["serve", "--viser-port", "99999", "--port", "0"], cwd=work)
    assert r.returncode == 2 and r.stderr.strip() == "panotrack: error: --viser-port must be a port number 0..65535, not 99999"
