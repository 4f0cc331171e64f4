"""Live sources: newest frame only, drops counted, stalls and disconnects survived with backoff.

Two levels: LiveSource with a scripted fake capture (exact, no timing luck needed for the
newest-frame rule), and a real local MJPEG-over-HTTP stream on 127.0.0.1 read through OpenCV's
FFmpeg, which stalls and comes back, run as a server session behind the REST API.
"""
from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from panotrack.app.server.main import create_app
from panotrack.app.server.settings import Settings
from panotrack.app.server.sessions.source_open import OpenedSource
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.live_sources import LiveSource, describe, is_live_spec

from mjpeg_server import MjpegServer
from server_support import FakeFactory, extra_threads, wait_until


class ScriptedCapture:
    """Delivers `n` frames (then reports failure), optionally blocking until released first."""

    def __init__(self, n: int, gate: threading.Event | None = None):
        self.n, self.i, self.gate = n, 0, gate
        self.released = False

    def read(self):
        if self.gate is not None:
            self.gate.wait(2.0)
        if self.i >= self.n:
            time.sleep(0.01)
            return False, None
        self.i += 1
        return True, np.full((16, 32, 3), self.i, np.uint8)

    def release(self):
        self.released = True


def test_live_spec_recognises_cameras_and_urls_and_hides_passwords():
    assert is_live_spec("0") and is_live_spec("/dev/video2") and is_live_spec("rtsp://cam/stream")
    assert is_live_spec("http://127.0.0.1:8080/x.mjpg")
    assert not is_live_spec("walk.mp4") and not is_live_spec("/dev/sda")
    assert describe("rtsp://admin:hunter2@10.0.0.5/live") == "rtsp://admin:***@10.0.0.5/live"
    with pytest.raises(InputError, match="not a camera"):
        LiveSource("walk.mp4")


def test_consumer_gets_the_newest_frame_and_the_rest_count_as_dropped():
    gate = threading.Event()
    caps = [ScriptedCapture(5, gate)]
    src = LiveSource("0", open_fn=lambda s: caps.pop(0) if caps else None, stall_s=0.2, backoff_s=0.05).start()
    try:
        gate.set()
        wait_until(lambda: src.stats.received == 5, what="5 frames read")
        f = src.newest(1.0)
        assert f.index == 4 and int(f.image[0, 0, 0]) == 5  # the newest, not the first
        assert src.stats.dropped == 4  # frames 0..3 were replaced before anyone took them
        assert src.newest(0.05) is None  # nothing newer yet
    finally:
        src.close()
    assert not src.alive


def test_a_source_that_ends_is_reopened_with_backoff_and_says_so():
    opened = []

    def open_fn(spec):
        opened.append(time.monotonic())
        if len(opened) == 2:
            return None  # the camera is unplugged for one try
        return ScriptedCapture(3)

    src = LiveSource("/dev/video7", open_fn=open_fn, stall_s=0.1, backoff_s=0.05, backoff_max_s=0.2).start()
    try:
        wait_until(lambda: src.stats.reconnects >= 1 and src.stats.received >= 6, what="a reconnect and more frames")
        assert len(opened) >= 3
        gaps = np.diff(opened)
        assert gaps[0] >= 0.04 and gaps[1] >= 0.09  # backoff doubles after a failed open
    finally:
        src.close()
    assert src.status == "closed"


def _client(tmp_path, factory):
    s = Settings(data_dirs=(tmp_path,), annotations_dir=tmp_path / "ann", open_default_session=False, enable_viser=False,
                 live_stall_s=0.6, live_backoff_s=0.1, allow_sources=True)
    return TestClient(create_app(s, processor_factory=factory), base_url="http://127.0.0.1")


def test_mjpeg_stream_that_stalls_and_comes_back_keeps_the_session_alive(tmp_path):
    before = {t.ident for t in threading.enumerate()}
    factory = FakeFactory(delay_s=0.08)  # slower than the 20 fps stream: frames must drop
    with MjpegServer(fps=20, stall_after=15, stall_s=1.5) as stream, _client(tmp_path, factory) as c:
        r = c.post("/api/sessions", json={"source": stream.url})
        assert r.status_code == 201 and r.json()["kind"] == "live"
        sid = r.json()["id"]

        def progressed():
            info = c.get(f"/api/sessions/{sid}").json()
            return info if info["reconnects"] >= 1 and info["processed"] >= 15 and info["state"] == "live" else None

        info = wait_until(progressed, timeout=25, step=0.05, what="stream to stall, reconnect and resume")
        assert info["kind"] == "live" and info["dropped"] > 0
        assert stream.connections >= 2
        said = [(e["state"], e["message"]) for e in info["events"]]
        assert any(st in ("stalled", "reconnecting") for st, _ in said), said  # the session said so
        assert said[-1][0] == "live"
        calls = factory.made[0].calls
        assert calls == sorted(calls) and len(set(calls)) == len(calls)  # newest-first, never twice
        r = c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 3})
        assert r.status_code == 400 and "recorded" in r.json()["detail"]
        img = c.get(f"/api/sessions/{sid}/frame.jpg")
        assert img.status_code == 200
    assert extra_threads(before) == []


def test_stream_that_never_delivers_a_frame_is_reported_not_fatal(tmp_path):
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]  # closed again: nothing listens there
    url = f"http://127.0.0.1:{port}/none.mjpg"
    before = {t.ident for t in threading.enumerate()}
    with _client(tmp_path, FakeFactory()) as c:
        mgr = c.app.state.sessions
        from panotrack.app.server.sessions.manager import LiveSession

        s = mgr.create(OpenedSource(spec=url, label=url, live=LiveSource(url, stall_s=0.5, backoff_s=0.1)))
        assert isinstance(s, LiveSession)
        s.no_frame_warn_s = 0.5
        info = wait_until(lambda: (lambda j: j if j["state"] == "waiting" else None)(c.get(f"/api/sessions/{s.id}").json()),
                          timeout=10, what="a 'waiting' state")
        assert "no frame from" in info["message"] and "retrying" in info["message"]
        assert c.get("/api/sessions").status_code == 200
    assert extra_threads(before) == []


def test_a_live_session_keeps_the_images_of_its_last_few_frames_for_the_page():
    from panotrack.app.server.sessions.live_session import LiveSession
    from panotrack.app.server.sessions.session import RECENT_IMAGES, Shown
    from panotrack.pipeline.types import FrameResult

    s = LiveSession("cam", LiveSource("http://127.0.0.1:9/none.mjpg"), FakeFactory(), "tiles")  # never started
    shown = [3, 5, 6, 9, 12]  # live frame numbers skip the dropped ones
    for i in shown:
        s._show(Shown(i, FrameResult(i, i / 10, (8, 4), "tiles", None, []), np.full((4, 8, 3), i, np.uint8)), 0.01)
    assert s.image_at(None)[0] == 12
    for i in shown[-RECENT_IMAGES:]:  # the page asks for the frame it heard about, often one behind
        index, img = s.image_at(i)
        assert index == i and img[0, 0, 0] == i
    assert s.image_at(shown[0]) is None and s.image_at(4) is None  # gone, or never shown
