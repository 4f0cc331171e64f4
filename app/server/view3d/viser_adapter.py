"""Everything panotrack relies on in viser beyond its public API, in one module (viser 1.x, pinned
`viser>=1.1,<2` in pyproject.toml; tested with 1.1.1 and websockets 16). The rest of the server
uses viser's public API only (`ViserServer`, `server.scene.add_*`, handles updated in place,
`server.atomic()`, `get_scene_serializer()`, `gui.configure_theme`).

The internals, and why each is needed:

1. **The WebSocket server of viser's port** (`websockets.asyncio.server.Server`), found among the
   live objects (`gc.get_objects()`) by the port it is bound to, and its `process_request`
   attribute, which websockets reads at every handshake. viser listens on 127.0.0.1 and checks
   neither a token nor an Origin, so any program on the machine, or a page in a browser on it,
   could watch (or click in) the 3D view; it keeps no handle on that server and has no hook at its
   door. `start_server` wraps `process_request` so that every HTTP request and WebSocket handshake
   without `KEY_HEADER: <key>` (a random per-process key that only the app's /viser/ws proxy
   sends, viser_proxy.py) gets 403, then *probes* the port without the key: anything but a 403 and
   the server is stopped.
2. **`ViserServer._run_garbage_collector()`** (private): drops what removed scene nodes leave in
   viser's replay buffer. viser runs it only when a browser connects, so a view nobody watches
   would keep ~8 messages for every person it ever saw and the next browser would replay them all
   (scene_view.TrackScene sweeps every few frames and on every removal). Its deletion floor keeps
   removals a connected browser has not received yet, so calling it any time is safe.
3. **The client as one file**, `viser/client/build/index.html` (viser's package data, not API):
   served at /viser/ from the app's own origin, and the base of the standalone HTML player; its
   `<title>Viser</title>` is replaced by the recording's title. The client's `?websocket=` and
   `?playbackPath=` query parameters and the `viser-v<version>` WebSocket subprotocol (which
   viser_proxy.py passes through) are the client's own conventions, as used here.
4. viser prints its URL box even with `verbose=False`: its start and stop run with stdout
   redirected (the one URL to open is the app's).
5. Outside the server, only to observe: tests and the browser benchmarks read the client's scene
   tree through its debugging global `window.__viserSceneTree`, and tests read the replay buffer
   (`_websock_server._broadcast_buffer`), the message handlers (`_websock_server._incoming_handlers`)
   and a node's click callbacks (`_impl.click_cb`). A release without them fails those tests,
   never a running server.

Fails closed: when 1 or 3 is not what this module knows (another viser or websockets release),
`start_server` raises `ViserUnsupported` after stopping the server it made, so viser's port never
answers without the key; the app then runs with the 3D view disabled and says so in one log line
(main.py), and an export that needs a viser server answers 503. When 2 is missing, the view runs
without the sweep, said once per server in the log.
"""
from __future__ import annotations

import contextlib
import gc
import hmac
import html as html_lib
import http
import http.client
import io
import logging
import secrets
from functools import lru_cache
from pathlib import Path

log = logging.getLogger("panotrack.server")

KEY_HEADER = "X-Panotrack-Viser-Key"
CLIENT_TITLE = "<title>Viser</title>"
PROBE_TIMEOUT_S = 5.0


class ViserUnsupported(RuntimeError):
    """This viser (or websockets) release lacks an internal the 3D view relies on (module docstring)."""


def new_key() -> str:
    return secrets.token_urlsafe(32)


def start_server(port: int = 0, key: str | None = None):
    """A `viser.ViserServer` on 127.0.0.1 whose port answers only requests carrying `KEY_HEADER: key`
    (a fresh key nobody holds when none is given: a private server), checked by a probe; else
    `ViserUnsupported`, with the server stopped."""
    import viser

    client_path()  # a release without its one-file client cannot be shown: refused before it listens
    with _quiet():
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    try:
        _require_key(server, key or new_key())
        _probe_refuses(server.get_port())
    except BaseException:
        stop_server(server)
        raise
    if not callable(getattr(server, "_run_garbage_collector", None)):
        log.warning("3D view: this viser release has no replay-buffer sweep (_run_garbage_collector): "
                    "its memory grows with every person shown until a browser connects")
    return server


def stop_server(server) -> None:
    with _quiet():
        server.stop()


def sweep_replay_buffer(server) -> None:
    """Internal 2 of the module docstring; nothing when this viser release has no such sweep."""
    sweep = getattr(server, "_run_garbage_collector", None)
    if callable(sweep):
        sweep()


def client_path() -> Path:
    import viser

    path = Path(viser.__file__).parent / "client" / "build" / "index.html"
    if not path.is_file():
        raise ViserUnsupported(f"viser {getattr(viser, '__version__', '?')} has no one-file client at {path}")
    return path


def client_html(title: str | None = None) -> str:
    """viser's one-file client page (with `title`, HTML-escaped, as its title when given)."""
    page = _read_client(client_path())
    return page if title is None else page.replace(CLIENT_TITLE, f"<title>{html_lib.escape(title)}</title>", 1)


@lru_cache(maxsize=1)
def _read_client(path: Path) -> str:
    return path.read_text(encoding="utf-8")


@contextlib.contextmanager
def _quiet():
    with contextlib.redirect_stdout(io.StringIO()):
        yield


def _serves_port(server, port: int) -> bool:
    try:
        return any(s.getsockname()[1] == port for s in server.sockets)
    except (AttributeError, OSError, RuntimeError, TypeError):
        return False


def _require_key(viser_server, key: str) -> None:
    """Internal 1: wrap the `process_request` of the one websockets server bound to viser's port."""
    try:
        from websockets.asyncio.server import Server
    except ImportError as exc:
        raise ViserUnsupported(f"websockets has no asyncio Server ({exc})") from None
    port = viser_server.get_port()
    found = [o for o in gc.get_objects() if isinstance(o, Server) and _serves_port(o, port)]
    if len(found) != 1 or not hasattr(found[0], "process_request"):
        raise ViserUnsupported(f"cannot find the WebSocket server of viser's port {port} ({len(found)} candidates): "
                               "this viser release serves its port in a way panotrack does not know")
    ws_server = found[0]
    inner = ws_server.process_request
    expected = key.encode()

    def process_request(connection, request):
        given = request.headers.get(KEY_HEADER, "").encode()
        if not hmac.compare_digest(given, expected):
            return connection.respond(http.HTTPStatus.FORBIDDEN,
                                      "the 3D view is served through panotrack's own port (/viser/)\n")
        return inner(connection, request) if inner is not None else None

    ws_server.process_request = process_request


def _probe_refuses(port: int) -> None:
    """A request without the key must get 403: the lock holds, whatever the release does inside."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=PROBE_TIMEOUT_S)
    try:
        conn.request("GET", "/")
        status = conn.getresponse().status
    except (OSError, http.client.HTTPException) as exc:
        raise ViserUnsupported(f"viser's port {port} did not answer the lock's probe ({exc})") from None
    finally:
        conn.close()
    if status != http.HTTPStatus.FORBIDDEN:
        raise ViserUnsupported(f"viser's port {port} answered {status} without the key: not locked")
