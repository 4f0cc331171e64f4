"""Issue 16, item 6 (second half) and item 5 for the 3D view: viser's internal port answers only the
app's own proxy (a per-process key, viser_key.py); the browser's way in, /viser/ws on the app's
port, works; a cross-origin page can open neither /viser/ws nor /ws/tracks."""
from __future__ import annotations

import urllib.error
import urllib.request

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from panotrack.app.server.main import create_app
from panotrack.app.server.view3d.viser_key import KEY_HEADER, ViserPortOpen, require_key

from panel_fixtures import settings_for
from server_support import FakeFactory, wait_until, write_video


@pytest.fixture
def app_3d(tmp_path):
    import dataclasses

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


def test_require_key_refuses_to_leave_an_unknown_server_open():
    class NotViser:
        def get_port(self):
            return 1  # no WebSocket server of this process listens there

    with pytest.raises(ViserPortOpen):
        require_key(NotViser(), "k")
