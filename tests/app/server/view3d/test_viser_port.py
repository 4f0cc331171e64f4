"""Issue 16, item 6 (second half) and item 5 for the 3D view: viser's internal port answers only the
app's own proxy (a per-process key, view3d/viser_adapter.py); the browser's way in, /viser/ws on the
app's port, works; a cross-origin page can open neither /viser/ws nor /ws/tracks.

Issue 26: the adapter fails closed. With any viser internal it needs taken away, the app runs with
the 3D view disabled, says so in one log line, and viser's port does not answer at all."""
from __future__ import annotations

import dataclasses
import logging
import socket
import urllib.error
import urllib.request

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from panotrack.app.server.main import create_app
from panotrack.app.server.view3d import viser_adapter
from panotrack.app.server.view3d.viser_adapter import KEY_HEADER

from panel_fixtures import settings_for
from server_support import FakeFactory, wait_until, write_video


@pytest.fixture
def app_3d(tmp_path):
    s = dataclasses.replace(settings_for(tmp_path), enable_viser=True)
    write_video(s.data_dirs[0] / "short.avi", n=8)
    with TestClient(create_app(s, processor_factory=FakeFactory()), base_url="http://127.0.0.1") as c:
        yield c


def viser_protocol() -> str:
    import viser

    return f"viser-v{viser.__version__}"


def direct_ws(port: int, headers: dict | None = None):
    from websockets.sync.client import connect

    return connect(f"ws://127.0.0.1:{port}", subprotocols=[viser_protocol()], additional_headers=headers,
                   open_timeout=5, close_timeout=1)


def test_viser_port_refuses_a_direct_websocket_and_http_without_the_key(app_3d):
    from websockets.exceptions import InvalidStatus

    scene = app_3d.app.state.scene
    for headers in (None, {KEY_HEADER: "wrong"}, {KEY_HEADER: scene.key[:-1]}):
        with pytest.raises(InvalidStatus) as err:
            direct_ws(scene.port, headers)
        assert err.value.response.status_code == 403
    with pytest.raises(urllib.error.HTTPError) as err:  # viser's own copy of the client page
        urllib.request.urlopen(f"http://127.0.0.1:{scene.port}/", timeout=5)
    assert err.value.code == 403
    # the key is what opens it (a control: the port itself is up and speaks viser)
    with direct_ws(scene.port, {KEY_HEADER: scene.key}) as ws:
        assert len(ws.recv(timeout=5)) > 0


def test_the_proxied_3d_view_still_works(app_3d):
    c = app_3d
    sid = c.post("/api/sessions", json={"source": "short.avi", "realtime": False}).json()["id"]
    wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "ended", what="end")
    proto = viser_protocol()
    for headers in ({}, {"origin": "http://127.0.0.1"}):  # a script, the page itself
        with c.websocket_connect("ws://127.0.0.1/viser/ws", subprotocols=[proto], headers=headers) as ws:
            assert ws.accepted_subprotocol == proto
            assert len(ws.receive_bytes()) > 0  # viser's scene messages, relayed


@pytest.mark.parametrize("path", ["/viser/ws", "/ws/tracks"])
def test_a_cross_origin_websocket_is_refused_with_the_3d_view_on(app_3d, path):
    c = app_3d
    c.post("/api/sessions", json={"source": "short.avi", "autoplay": False})
    for origin in ("http://evil.example", "http://127.0.0.1.evil.example", "null", "http://localhost:1"):
        with pytest.raises(WebSocketDisconnect) as err:
            with c.websocket_connect(f"ws://127.0.0.1{path}", subprotocols=[viser_protocol()],
                                     headers={"origin": origin}) as ws:
                ws.receive_bytes()
        assert err.value.code == 1008, origin  # refused by the guard, before any route
    # same origin: accepted (the route's own first message arrives)
    with c.websocket_connect(f"ws://127.0.0.1{path}", subprotocols=[viser_protocol()],
                             headers={"origin": "http://127.0.0.1"}) as ws:
        msg = ws.receive()
        assert msg.get("bytes") or msg.get("text")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
        return True
    except OSError:
        return False


def _no_hook(mp, tmp_path):
    """A websockets release whose server keeps no `process_request` attribute to wrap."""
    import websockets.asyncio.server as ws_server

    class NoHook(ws_server.Server):
        process_request = property(lambda self: (_ for _ in ()).throw(AttributeError("process_request")),
                                   lambda self, value: None)

    mp.setattr(ws_server, "Server", NoHook)


def _hook_read_once(mp, tmp_path):
    """A release that reads `process_request` once, at start: the wrapper is set but never runs."""
    import websockets.asyncio.server as ws_server

    class ReadOnce(ws_server.Server):
        process_request = property(lambda self: self.__dict__.get("_pr"),
                                   lambda self, value: self.__dict__.setdefault("_pr", value))

    mp.setattr(ws_server, "Server", ReadOnce)


def _server_elsewhere(mp, tmp_path):
    """viser's server is not on the port viser reports (no candidate to lock)."""
    import viser

    mp.setattr(viser.ViserServer, "get_port", lambda self: 1)


def _no_client(mp, tmp_path):
    """A viser release without its one-file client."""
    import viser

    mp.setattr(viser, "__file__", str(tmp_path / "viser" / "__init__.py"))


@pytest.mark.parametrize("take_away", [_no_hook, _hook_read_once, _server_elsewhere, _no_client],
                         ids=lambda f: f.__name__.strip("_"))
def test_without_an_internal_the_3d_view_is_disabled_and_its_port_closed(tmp_path, monkeypatch, caplog, take_away):
    port = free_port()
    s = dataclasses.replace(settings_for(tmp_path), enable_viser=True, viser_port=port)
    take_away(monkeypatch, tmp_path)
    with caplog.at_level(logging.WARNING, logger="panotrack.server"):
        with TestClient(create_app(s, processor_factory=FakeFactory()), base_url="http://127.0.0.1") as c:
            assert c.app.state.scene is None
            assert c.get("/api/info").json()["viser"] is False
            assert not listening(port)  # never served unprotected: not served at all
            with pytest.raises(WebSocketDisconnect) as err:
                with c.websocket_connect("ws://127.0.0.1/viser/ws", subprotocols=[viser_protocol()]) as ws:
                    ws.receive_bytes()
            assert err.value.code == 1011
    said = [r.getMessage() for r in caplog.records if r.name == "panotrack.server"]
    assert len(said) == 1 and said[0].startswith("3D view disabled: "), said


def test_an_export_that_needs_viser_answers_503_when_an_internal_is_missing(tmp_path, monkeypatch):
    s = settings_for(tmp_path)  # the 3D view off: the export makes its own private viser server
    write_video(s.data_dirs[0] / "short.avi", n=4)
    _server_elsewhere(monkeypatch, tmp_path)
    with TestClient(create_app(s, processor_factory=FakeFactory()), base_url="http://127.0.0.1") as c:
        sid = c.post("/api/sessions", json={"source": "short.avi", "realtime": False}).json()["id"]
        wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "ended", what="end")
        r = c.get(f"/api/sessions/{sid}/recording.viser")
        assert r.status_code == 503 and r.json()["detail"].startswith("3D view unavailable: cannot find")


def test_without_the_replay_buffer_sweep_the_view_runs_locked_and_says_so_once(tmp_path, monkeypatch, caplog):
    import viser

    port = free_port()
    s = dataclasses.replace(settings_for(tmp_path), enable_viser=True, viser_port=port)
    # viser's own connect hook calls it too: no browser connects in this test
    monkeypatch.delattr(viser.ViserServer, "_run_garbage_collector")
    with caplog.at_level(logging.WARNING, logger="panotrack.server"):
        with TestClient(create_app(s, processor_factory=FakeFactory()), base_url="http://127.0.0.1") as c:
            scene = c.app.state.scene
            assert scene is not None and scene.port == port
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5)
            assert err.value.code == 403
            scene.scene.sweep_tombstones()  # a no-op, not an error
    said = [r.getMessage() for r in caplog.records if r.name == "panotrack.server"]
    assert len(said) == 1 and "no replay-buffer sweep" in said[0], said
