"""What every request passes before a route sees it, and what any route's failure becomes (one pure
ASGI middleware, so it covers HTTP and WebSockets alike; the outermost of the app's own).

- Host: only the names the server was started for (`Settings.allowed_host_names`). A page on
  evil.example that re-points its DNS name at 127.0.0.1 (DNS rebinding) sends `Host: evil.example`:
  400, and a WebSocket handshake is refused.
- Origin: a WebSocket, and any request that can change something (not GET/HEAD/OPTIONS), that
  carries an Origin must come from the server's own origin (or an `--allowed-host`): a cross-site
  page can neither drive the API (a form POST is a "simple" request that needs no CORS preflight)
  nor open /ws/tracks or /viser/ws. Clients that are not browsers send no Origin and pass.
- Content type: a POST/PUT/PATCH with a body (or a declared content type) must be
  `application/json` (415), so a cross-site form or `text/plain` fetch never reaches a route.
- Body size: above `Settings.max_body_bytes` (the annotation routes: `max_annotation_bytes`) 413.
- Request id: every answer carries `X-Request-ID` (the client's, when it sent a sane one). An
  exception no route turned into an answer becomes `{"detail": "internal error ...", "request_id"}`
  with status 500, logged once with its traceback under that id: 500 is for our bugs only.
"""
from __future__ import annotations

import json
import logging
import re
import uuid
from urllib.parse import urlsplit

log = logging.getLogger("panotrack.server")

SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}
BODY_METHODS = {"POST", "PUT", "PATCH"}
_REQUEST_ID = re.compile(r"^[A-Za-z0-9._-]{1,64}$")


class BodyTooLarge(Exception):
    def __init__(self, limit: int):
        super().__init__(f"body is over the limit of {limit} bytes")
        self.limit = limit


def host_name(netloc: str) -> str:
    """'Host' header value -> its lower-case name without port ('[::1]:8000' -> '::1')."""
    netloc = netloc.strip().lower()
    if netloc.startswith("["):
        return netloc[1:netloc.find("]")] if "]" in netloc else netloc
    return netloc.rsplit(":", 1)[0] if netloc.count(":") == 1 else netloc


class RequestGuard:
    def __init__(self, app, settings):
        self.app = app
        self.settings = settings
        self.hosts = settings.allowed_host_names()
        self.extra_hosts = {h.lower() for h in settings.allowed_hosts}

    async def __call__(self, scope, receive, send):
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers") or []}
        rid = headers.get("x-request-id", "")
        rid = rid if _REQUEST_ID.match(rid) else uuid.uuid4().hex[:16]
        scope.setdefault("state", {})["request_id"] = rid
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            status, detail = refusal
            if kind == "websocket":
                # a close before accept is an HTTP 403 to the client
                return await send({"type": "websocket.close", "code": 1008, "reason": detail[:120]})
            return await _send_json(send, status, {"detail": detail, "request_id": rid}, rid)
        if kind == "websocket":
            return await self.app(scope, receive, send)

        limit = self._body_limit(scope["path"])
        declared = headers.get("content-length", "")
        if declared.isdigit() and int(declared) > limit:
            return await _send_json(send, 413, {"detail": f"body is {int(declared)} bytes; the limit is {limit}",
                                                "request_id": rid}, rid)
        started = False
        received = 0

        async def counted_receive():
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def tagged_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message = {**message, "headers": [*message.get("headers", []), (b"x-request-id", rid.encode())]}
            await send(message)

        try:
            await self.app(scope, counted_receive, tagged_send)
        except BodyTooLarge as exc:
            if not started:
                await _send_json(send, 413, {"detail": str(exc), "request_id": rid}, rid)
        except Exception as exc:  # a bug: said once, with its id, never a reset connection
            log.error("request %s %s %s failed: %s", rid, scope.get("method"), scope.get("path"), exc, exc_info=True)
            if not started:
                await _send_json(send, 500, {"detail": f"internal error ({type(exc).__name__}); "
                                             f"the server log has it under request id {rid}", "request_id": rid}, rid)

    def _refusal(self, scope, headers) -> tuple[int, str] | None:
        host = headers.get("host")
        if host is not None and host_name(host) not in self.hosts:
            return 400, (f"Host {host!r} is not a name this server was started for "
                         f"(panotrack serve --allowed-host NAME adds one)")
        method = scope.get("method", "GET")
        if scope["type"] == "websocket" or method not in SAFE_METHODS:
            origin = headers.get("origin")
            if origin is not None and not self._own_origin(origin, host):
                return 403, f"Origin {origin!r} may not {'open this WebSocket' if scope['type'] == 'websocket' else 'change anything here'}"
        if scope["type"] == "http" and method in BODY_METHODS:
            ctype = headers.get("content-type")
            has_body = headers.get("content-length", "0") not in ("", "0") or "transfer-encoding" in headers
            if (ctype is not None or has_body) and (ctype or "").split(";")[0].strip().lower() != "application/json":
                return 415, f"a {method} body must be application/json, not {ctype or 'untyped'}"
        return None

    def _own_origin(self, origin: str, host: str | None) -> bool:
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            return False  # "null" (a sandboxed frame, a file: page) and anything else
        if host is not None and parts.netloc.lower() == host.strip().lower():
            return True  # the page this server served
        return host_name(parts.netloc) in self.extra_hosts

    def _body_limit(self, path: str) -> int:
        if path.startswith("/api/annotations/"):
            return self.settings.max_annotation_bytes
        return self.settings.max_body_bytes


async def _send_json(send, status: int, body: dict, rid: str) -> None:
    data = json.dumps(body).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode()),
                            (b"x-request-id", rid.encode())]})
    await send({"type": "http.response.body", "body": data})
