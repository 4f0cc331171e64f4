"""viser's own port answers only this process: a per-process key, required at its door.

viser listens on 127.0.0.1:<internal port> and checks neither a token nor an Origin, so any
program on the machine, or a page in a browser on it, could open its WebSocket and watch (or
click in) the 3D view. The browser reaches the view through the app's own `/viser/ws` proxy
(viser_proxy.py), which passes the app's Host, Origin and token checks (guard.py, auth.py); the
proxy then sends `KEY_HEADER: <key>` to viser, a random key that lives only in this process's
memory. `require_key(server, key)` makes viser's port answer 403 to every HTTP request and
WebSocket handshake without it.

How: viser (1.1) runs its port with `websockets.asyncio.server.serve(..., process_request=...)`
and keeps no handle on the resulting `websockets.asyncio.server.Server`; that object reads its
`process_request` attribute at every handshake, so the one serving viser's port (found by its
bound port) gets a wrapper that checks the key first (compared in constant time) and then runs
viser's own. When no such object is found (a viser or websockets release that serves otherwise)
`require_key` raises: the 3D view is not started open.
"""
from __future__ import annotations

import gc
import hmac
import http
import secrets

KEY_HEADER = "X-Panotrack-Viser-Key"


def new_key() -> str:
    return secrets.token_urlsafe(32)


class ViserPortOpen(RuntimeError):
    """viser's port could not be locked (its serving code is not what this module knows)."""


def _serves_port(server, port: int) -> bool:
    try:
        return any(s.getsockname()[1] == port for s in server.sockets)
    except (AttributeError, OSError, RuntimeError):
        return False


def require_key(viser_server, key: str) -> None:
    """Every request to `viser_server`'s port must carry `KEY_HEADER: key`, else 403."""
    from websockets.asyncio.server import Server

    port = viser_server.get_port()
    found = [o for o in gc.get_objects() if isinstance(o, Server) and _serves_port(o, port)]
    if len(found) != 1:
        raise ViserPortOpen(f"cannot find the WebSocket server of viser's port {port} ({len(found)} candidates): "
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
