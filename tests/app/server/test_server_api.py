"""Server REST API and sessions (FastAPI TestClient; a fake processor stands in for the tracker).

The pipeline itself is tested by its owners; here: the session contract (every frame processed
once and in order, seek back served from the cache, controls, run-time strategy change, a file
that ends early), the path guard, the token, exports, and that nothing leaks a thread.
"""
from __future__ import annotations

import json
import os
import threading

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from panotrack.app.server.main import create_app
from panotrack.app.server.security.paths import DataFileNotFound, PathNotAllowed, resolve_data_path
from panotrack.app.server.settings import Settings
from panotrack.pipeline.errors import InputError

from server_support import FakeFactory, extra_threads, wait_until, write_video


@pytest.fixture()
def data(tmp_path):
    d = tmp_path / "data"
    d.mkdir()
    write_video(d / "walk.avi", n=12)
    return d


def make_client(data, factory=None, **kw):
    s = Settings(data_dirs=(data,), annotations_dir=data / "ann", open_default_session=False,
                 enable_viser=kw.pop("enable_viser", False), **kw)
    return TestClient(create_app(s, processor_factory=factory or FakeFactory()), base_url="http://127.0.0.1")


def create(c, source="walk.avi", **body):
    r = c.post("/api/sessions", json={"source": source, **body})
    assert r.status_code == 201, r.text
    return r.json()


def wait_state(c, sid, pred, what="state", timeout=60):
    return wait_until(lambda: (lambda j: j if pred(j) else None)(c.get(f"/api/sessions/{sid}").json()), timeout, what=what)


# -- safe paths -------------------------------------------------------------------------------
def test_resolve_data_path_accepts_files_inside_and_refuses_escapes(tmp_path, data):
    s = Settings(data_dirs=(data,), annotations_dir=tmp_path / "a")
    assert resolve_data_path("walk.avi", s) == (data / "walk.avi").resolve()
    (tmp_path / "secret.txt").write_text("x")
    os.symlink(tmp_path / "secret.txt", data / "link.txt")
    for bad in ("../secret.txt", "/etc/passwd", "a/../../secret.txt", "C:\\x", "\\\\server\\share"):
        with pytest.raises(PathNotAllowed):
            resolve_data_path(bad, s)
    with pytest.raises(PathNotAllowed, match="outside"):
        resolve_data_path("link.txt", s)  # a symlink out of the data dir
    with pytest.raises(DataFileNotFound):
        resolve_data_path("nope.mp4", s)


def test_api_refuses_traversal_with_403_and_missing_file_with_404(data):
    with make_client(data) as c:
        assert c.post("/api/sessions", json={"source": "../../etc/passwd"}).status_code == 403
        assert c.post("/api/sessions", json={"source": "/etc/passwd"}).status_code == 403
        r = c.post("/api/sessions", json={"source": "missing.mp4"})
        assert r.status_code == 404 and "missing.mp4" in r.json()["detail"]
        (data / "notvideo.mp4").write_bytes(b"this is not a video at all")
        r = c.post("/api/sessions", json={"source": "notvideo.mp4"})
        assert r.status_code == 400 and "notvideo.mp4" in r.json()["detail"]


# -- recorded sessions --------------------------------------------------------------------------
def test_recorded_session_processes_every_frame_once_in_order_and_seeks_back_from_cache(data):
    factory = FakeFactory()
    with make_client(data, factory) as c:
        sid = create(c, realtime=False)["id"]
        info = wait_state(c, sid, lambda j: j["state"] == "ended", "end of video")
        assert info["processed"] == 12 and info["cached"] == 12
        assert "after 12 frames" in info["message"]
        proc = factory.made[0]
        assert proc.calls == list(range(12))
        # seek back: shown from the cache, nothing processed again
        r = c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 3})
        assert r.status_code == 200
        wait_state(c, sid, lambda j: j["frame"] == 3, "seek to 3")
        assert proc.calls == list(range(12))
        fr = c.get(f"/api/sessions/{sid}/frames/3").json()
        assert fr["frame"] == 3 and fr["tracks"][0]["id"] == 1
        assert set(fr) >= {"frame", "t", "image_size", "strategy", "target_id", "tracks", "timing_ms"}
        img = c.get(f"/api/sessions/{sid}/frame.jpg", params={"index": 3, "width": 256})
        assert img.status_code == 200 and img.headers["content-type"] == "image/jpeg"
        assert img.headers["x-frame-index"] == "3"
        dec = cv2.imdecode(np.frombuffer(img.content, np.uint8), cv2.IMREAD_COLOR)
        # the bright column of frame 3 sits at u = 30 (overlays off so only the source pixels count)
        raw = c.get(f"/api/sessions/{sid}/frame.jpg", params={"index": 3, "width": 256, "overlays": False})
        col = cv2.imdecode(np.frombuffer(raw.content, np.uint8), cv2.IMREAD_GRAYSCALE)[:, :].mean(axis=0)
        assert dec.shape[:2] == (128, 256) and int(np.argmax(col)) in (29, 30, 31)


def test_the_panorama_of_a_frame_just_shown_comes_from_memory_not_from_the_file_again(data):
    # the page asks for the frame /ws/tracks announced; the tracker has usually moved on by then
    with make_client(data) as c:
        sid = create(c, realtime=False)["id"]
        wait_state(c, sid, lambda j: j["state"] == "ended", "end of video")
        frames = c.app.state.sessions.get(sid).frames
        reads = []
        real = frames.image_at
        frames.image_at = lambda i: reads.append(i) or real(i)
        for i in (11, 10, 8):  # the last RECENT_IMAGES (4) frames shown
            r = c.get(f"/api/sessions/{sid}/frame.jpg", params={"index": i, "width": 256})
            assert r.status_code == 200 and r.headers["x-frame-index"] == str(i)
        assert reads == []
        assert c.get(f"/api/sessions/{sid}/frame.jpg", params={"index": 2, "width": 256}).status_code == 200
        assert reads == [2]  # older frames are still read from the file


def test_step_pause_play_and_seek_forward_process_in_order(data):
    factory = FakeFactory()
    with make_client(data, factory) as c:
        sid = create(c, autoplay=False)["id"]
        info = wait_state(c, sid, lambda j: j["state"] == "paused" and j["frame"] == 0, "paused on the first frame")
        assert info["played"] is False and factory.made[0].calls == [0]  # shown, and waiting to be asked
        for _ in range(3):
            c.post(f"/api/sessions/{sid}/control", json={"action": "step"})
        wait_state(c, sid, lambda j: j["frame"] == 3, "three steps")
        c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 8})
        info = wait_state(c, sid, lambda j: j["frame"] == 8, "seek forward")
        assert factory.made[0].calls == list(range(9))  # 3..8 processed on the way, in order
        assert info["playing"] is False
        c.post(f"/api/sessions/{sid}/control", json={"action": "step", "value": -2})
        wait_state(c, sid, lambda j: j["frame"] == 6, "step back")
        assert factory.made[0].calls == list(range(9))
        r = c.post(f"/api/sessions/{sid}/control", json={"action": "speed", "value": 100})
        assert r.status_code == 400 and "speed" in r.json()["detail"]
        r = c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 99})
        assert r.status_code == 400 and "past the end" in r.json()["detail"]
        assert c.post(f"/api/sessions/{sid}/control", json={"action": "jump"}).status_code == 422


def test_strategy_and_params_change_at_run_time_keeping_the_processor(data):
    factory = FakeFactory()
    with make_client(data, factory) as c:
        sid = create(c, autoplay=False, strategy="full")["id"]
        wait_state(c, sid, lambda j: j["frame"] == 0, "first frame")  # a paused session shows its first frame
        r = c.patch(f"/api/sessions/{sid}/config", json={"strategy": "roi", "params": {"score_threshold": 0.4}})
        assert r.status_code == 200 and r.json()["strategy"] == "roi"
        c.post(f"/api/sessions/{sid}/control", json={"action": "step"})
        wait_state(c, sid, lambda j: j["frame"] == 1, "second frame")
        assert len(factory.made) == 1  # same processor: tracker state survives the switch
        assert factory.made[0].configured[-1] == ("roi", {"score_threshold": 0.4})
        assert c.get(f"/api/sessions/{sid}/frames/1").json()["strategy"] == "roi"
        r = c.patch(f"/api/sessions/{sid}/config", json={"params": {"no_such_knob": 1}})
        assert r.status_code == 400 and "no_such_knob" in r.json()["detail"]
        r = c.patch(f"/api/sessions/{sid}/config", json={"strategy": "mplt"})
        assert r.status_code == 422


def test_truncated_video_ends_with_a_clear_message(data):
    good = (data / "walk.avi").read_bytes()
    (data / "cut.avi").write_bytes(good[: len(good) * 2 // 3])  # header claims 12 frames
    factory = FakeFactory()
    with make_client(data, factory) as c:
        sid = create(c, "cut.avi", realtime=False)["id"]
        info = wait_state(c, sid, lambda j: j["state"] in ("ended", "error"), "end")
        n = info["processed"]
        assert 0 < n < 12
        assert info["state"] == "ended"
        assert f"ended early after {n} frames" in info["message"] and "truncated" in info["message"]
        assert factory.made[0].calls == sorted(set(factory.made[0].calls))


def test_processor_error_is_reported_on_the_session_not_raised(data):
    def broken(strategy, params):
        raise InputError("model: /nope.onnx not found; run `panotrack model fetch`")

    with make_client(data, broken) as c:
        sid = create(c)["id"]
        info = wait_state(c, sid, lambda j: j["state"] == "error", "error state")
        assert "panotrack model fetch" in info["message"]
        assert c.get("/api/sessions").status_code == 200  # the server lives on


def test_exports_tracks_jsonl_viser_recording_and_standalone_html(data):
    with make_client(data) as c:
        sid = create(c, realtime=False)["id"]
        wait_state(c, sid, lambda j: j["state"] == "ended", "end")
        lines = c.get(f"/api/sessions/{sid}/tracks.jsonl").text.splitlines()
        assert len(lines) == 12 and [json.loads(l)["frame"] for l in lines] == list(range(12))
        rec = c.get(f"/api/sessions/{sid}/recording.viser")
        assert rec.status_code == 200 and len(rec.content) > 1000
        html = c.get(f"/api/sessions/{sid}/recording.html").text
        assert "panotrack-embedded.viser" in html and "<title>panotrack: walk.avi</title>" in html


def test_list_delete_and_unknown_session(data):
    with make_client(data, max_sessions=3) as c:
        a = create(c)["id"]
        b = create(c, autoplay=False)["id"]
        ids = [s["id"] for s in c.get("/api/sessions").json()]
        assert ids == [a, b]
        assert [s["active"] for s in c.get("/api/sessions").json()] == [False, True]
        create(c, autoplay=False)
        r = c.post("/api/sessions", json={"source": "walk.avi"})
        assert r.status_code == 400 and "delete one first" in r.json()["detail"]
        assert c.delete(f"/api/sessions/{a}").status_code == 204
        assert c.get(f"/api/sessions/{a}").status_code == 404
        assert c.delete(f"/api/sessions/{a}").status_code == 404
        (data / "frames").mkdir()
        for i in range(10):
            cv2.imwrite(str(data / "frames" / f"{i:04d}.jpg"), np.zeros((64, 128, 3), np.uint8))
        (data / ".hidden").mkdir()
        write_video(data / ".hidden" / "secret.avi", n=2)
        # not sources: a docs folder with two screenshots and its notes, a folder of a few images
        (data / "docs").mkdir()
        for name in ("a.png", "b.png"):
            cv2.imwrite(str(data / "docs" / name), np.zeros((8, 8, 3), np.uint8))
        (data / "docs" / "notes.md").write_text("notes")
        (data / "thumbs").mkdir()
        for i in range(3):
            cv2.imwrite(str(data / "thumbs" / f"{i}.jpg"), np.zeros((8, 8, 3), np.uint8))
        listed = {f["name"]: f["kind"] for f in c.get("/api/files").json()["files"]}
        assert listed == {"walk.avi": "video", "frames": "frames"}
        sid = create(c, "frames", autoplay=False)["id"]  # a folder of frames is a source too
        assert c.get(f"/api/sessions/{sid}").json()["frame_count"] == 10
        assert "/api/sessions" in c.get("/openapi.json").json()["paths"]


def test_tracks_websocket_streams_frame_results_and_two_clients_and_disconnects(data):
    with make_client(data, FakeFactory(delay_s=0.01)) as c:
        sid = create(c, autoplay=False)["id"]
        with c.websocket_connect(f"ws://127.0.0.1/ws/tracks?session={sid}&detections=1") as ws1, \
                c.websocket_connect("ws://127.0.0.1/ws/tracks?status=0") as ws2:
            first = ws1.receive_json()
            assert first["type"] == "status" and first["id"] == sid
            c.post(f"/api/sessions/{sid}/control", json={"action": "play"})
            got = []
            while len(got) < 3:
                m = ws1.receive_json()
                if m["type"] == "frame":
                    got.append(m)
            assert [m["frame"] for m in got] == sorted(m["frame"] for m in got)
            assert got[0]["session"] == sid and "detections" in got[0] and got[0]["tracks"][0]["keypoints"]
            m2 = ws2.receive_json()
            assert m2["type"] == "frame"  # status messages off for this client
        # both clients gone mid-stream: the session keeps going
        wait_state(c, sid, lambda j: j["state"] == "ended", "end after clients left")
        with c.websocket_connect("ws://127.0.0.1/ws/tracks?session=nope") as ws:
            assert ws.receive_json() == {"type": "error", "detail": "no session 'nope'"}


def test_token_required_off_loopback_and_checked_everywhere(data):
    with pytest.raises(InputError, match="token"):
        Settings(host="0.0.0.0", data_dirs=(data,))
    with make_client(data, host="0.0.0.0", token="s3cret") as c:
        assert c.get("/api/sessions").status_code == 401
        assert c.get("/").status_code == 401
        assert c.get("/api/sessions", headers={"X-Panotrack-Token": "wrong"}).status_code == 401
        assert c.get("/api/sessions", headers={"X-Panotrack-Token": "s3cret"}).status_code == 200
        assert c.get("/api/sessions", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        with pytest.raises(Exception):
            with c.websocket_connect("ws://127.0.0.1/ws/tracks") as ws:
                ws.receive_json()
        r = c.get("/api/info?token=s3cret")
        assert r.status_code == 200 and "panotrack_token" in r.headers.get("set-cookie", "")
        assert c.get("/api/sessions").status_code == 200  # the cookie now carries it (browser tabs)


def test_app_with_viser_serves_client_and_proxies_its_websocket(data):
    import viser

    before = {t.ident for t in threading.enumerate()}
    with make_client(data, enable_viser=True) as c:
        sid = create(c, realtime=False)["id"]
        wait_state(c, sid, lambda j: j["state"] == "ended", "end")
        assert c.get("/viser/").status_code == 200
        proto = [f"viser-v{viser.__version__}"]
        with c.websocket_connect("ws://127.0.0.1/viser/ws", subprotocols=proto) as ws, \
                c.websocket_connect("ws://127.0.0.1/viser/ws", subprotocols=proto) as ws2:  # two tabs
            assert ws.accepted_subprotocol == proto[0]
            assert len(ws.receive_bytes()) > 0 and len(ws2.receive_bytes()) > 0  # viser's messages, proxied
        scene = c.app.state.scene
        info = wait_state(c, sid, lambda j: j["scene_updates"] + j["scene_skipped"] == 12, "3D view caught up")
        assert scene.scene.last_frame == 11 and scene.frames_drawn == info["scene_updates"] >= 1
        assert set(scene.scene._tracks) == {1}
    assert extra_threads(before) == []


def test_no_thread_left_after_shutdown(data):
    before = {t.ident for t in threading.enumerate()}
    with make_client(data, FakeFactory(delay_s=0.005)) as c:
        create(c)
        create(c, autoplay=False)
        wait_until(lambda: all(s["processed"] > 0 or s["state"] == "paused" for s in c.get("/api/sessions").json()))
    assert extra_threads(before) == []


def test_websockets_are_not_compressed_unless_asked(tmp_path):
    from panotrack.app.server.main import uvicorn_config

    plain = Settings(data_dirs=(tmp_path,), open_default_session=False, enable_viser=False)
    assert uvicorn_config(create_app(plain)).ws_per_message_deflate is False
    slow_link = Settings(data_dirs=(tmp_path,), open_default_session=False, enable_viser=False, ws_compression=True)
    assert uvicorn_config(create_app(slow_link)).ws_per_message_deflate is True
