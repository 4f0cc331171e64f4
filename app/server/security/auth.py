"""Token check for every HTTP route and WebSocket (pure ASGI middleware, so it covers both).

When `Settings.token` is set (always, when bound to anything but loopback) a request must carry
it as `?token=...`, header `X-Panotrack-Token`, `Authorization: Bearer ...`, or the cookie this
middleware sets after one good query token (so the page's scripts, images and WebSockets that a
browser loads without the query still pass). Compared in constant time.
"""
from __future__ import annotations

import hmac
import logging
import re
from http.cookies import SimpleCookie
from urllib.parse import parse_qs

COOKIE = "panotrack_token"
HEADER = b"x-panotrack-token"


class TokenMiddleware:
    def __init__(self, app, token: str | None):
        self.app = app
        self.token = token

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket") or not self.token:
            return await self.app(scope, receive, send)
        given, from_query = _token_of(scope)
        if given is not None and hmac.compare_digest(given.encode(), self.token.encode()):
            if from_query and scope["type"] == "http":
                send = _with_cookie(send, self.token)
            return await self.app(scope, receive, send)
        if scope["type"] == "websocket":
            # refuse the handshake: a close before accept is an HTTP 403 to the client
            await send({"type": "websocket.close", "code": 1008, "reason": "token required"})
            return
        body = b'{"detail":"a valid token is required (?token=... or header X-Panotrack-Token)"}'
        await send({"type": "http.response.start", "status": 401,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


def _token_of(scope) -> tuple[str | None, bool]:
    qs = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    if qs.get("token"):
        return qs["token"][0], True
    headers = dict(scope.get("headers") or [])
    if HEADER in headers:
        return headers[HEADER].decode("latin-1"), False
    auth = headers.get(b"authorization", b"").decode("latin-1")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip(), False
    if b"cookie" in headers:
        c = SimpleCookie()
        try:
            c.load(headers[b"cookie"].decode("latin-1"))
        except Exception:
            return None, False
        if COOKIE in c:
            return c[COOKIE].value, False
    return None, False


def _with_cookie(send, token: str):
    async def wrapped(message):
        if message["type"] == "http.response.start":
            headers = list(message.get("headers", []))
            headers.append((b"set-cookie", f"{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict".encode()))
            message = {**message, "headers": headers}
        await send(message)
    return wrapped


_TOKEN_IN_URL = re.compile(r"([?&]token=)[^&\s\"]*")


class RedactToken(logging.Filter):
    """`?token=...` in a logged URL (uvicorn's access log prints every request's) becomes `token=***`."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(_TOKEN_IN_URL.sub(r"\1***", a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.msg, str):
            record.msg = _TOKEN_IN_URL.sub(r"\1***", record.msg)
        return True


def redact_token_in_access_log() -> None:
    for name in ("uvicorn.access", "uvicorn.error"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactToken) for f in logger.filters):
            logger.addFilter(RedactToken())
