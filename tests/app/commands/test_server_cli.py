"""`panotrack serve` as a command: the README's main path (no SOURCE = the default scene) and the
one-line errors for a user's mistakes."""
from __future__ import annotations

import json
import socket
import time
import urllib.request

import cv2
import numpy as np
import pytest

from panotrack.app.cli import main as cli_main

from server_support import start_serve, stop_serve


@pytest.mark.model
def test_serve_without_source_runs_the_default_scene(tmp_path):
    proc, started = start_serve([], cwd=tmp_path)  # the scene is rendered into the cache on first use
    try:
        assert started["url"].startswith("http://127.0.0.1:") and "default scene" in started["source"]
        # the video waits on its first frame until a page (or a client, as here) asks it to play
        deadline = time.monotonic() + 60
        while True:
            with urllib.request.urlopen(started["url"] + "api/sessions", timeout=10) as r:
                sessions = json.loads(r.read())
            if sessions and sessions[0]["frame"] == 0:
                break
            assert time.monotonic() < deadline, sessions
            time.sleep(0.3)
        time.sleep(0.5)
        with urllib.request.urlopen(started["url"] + "api/sessions", timeout=10) as r:
            waiting = json.loads(r.read())[0]
        assert waiting["played"] is False and waiting["state"] == "paused" and waiting["processed"] == 1, waiting
        play = urllib.request.Request(started["url"] + f"api/sessions/{waiting['id']}/control", method="POST",
                                      data=json.dumps({"action": "play"}).encode(), headers={"Content-Type": "application/json"})
        urllib.request.urlopen(play, timeout=10).close()
        while True:
            with urllib.request.urlopen(started["url"] + "api/sessions", timeout=10) as r:
                sessions = json.loads(r.read())
            if sessions and sessions[0]["processed"] >= 2:
                break
            assert time.monotonic() < deadline, sessions
            time.sleep(0.5)
        assert sessions[0]["kind"] == "recorded" and sessions[0]["state"] == "playing"
        with urllib.request.urlopen(started["url"] + f"api/sessions/{sessions[0]['id']}/frames/0", timeout=10) as r:
            first = json.loads(r.read())
        assert first["image_size"] == [1920, 960] and first["strategy"] == "tiles"
    finally:
        code, err = stop_serve(proc)
    assert code == 0 and "Traceback" not in err and "threads still running" not in err, err


def test_serve_reports_user_mistakes_in_one_line(tmp_path, capsys):
    assert cli_main(["serve", str(tmp_path / "missing.mp4")]) == 2
    assert "missing.mp4" in capsys.readouterr().err
    assert cli_main(["serve", str(tmp_path), "--host", "0.0.0.0"]) == 2
    assert "--token is required" in capsys.readouterr().err
    (tmp_path / "junk.mp4").write_bytes(b"not a video")
    assert cli_main(["serve", str(tmp_path / "junk.mp4")]) == 2
    assert "junk.mp4" in capsys.readouterr().err
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        sample = tmp_path / "frames"
        sample.mkdir()
        cv2.imwrite(str(sample / "0000.jpg"), np.zeros((64, 128, 3), np.uint8))
        assert cli_main(["serve", str(sample), "--port", str(port)]) == 2
        assert "already in use" in capsys.readouterr().err
