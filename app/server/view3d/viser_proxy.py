"""The viser client and its WebSocket, served from our own origin.

viser listens on 127.0.0.1:<internal port> and answers only requests carrying this process's key
(viser_adapter.py), which only this proxy sends; the browser never talks to it directly (and never
to a share tunnel). `/viser/ws` passes the app's Host, Origin and token checks first.
`/viser/` returns viser's single-file client; `/viser/ws` relays its WebSocket byte for byte,
passing the `viser-v<version>` subprotocol through. The page opens
`/viser/?websocket=ws(s)://<our host>/viser/ws`. Recordings play with `/viser/?playbackPath=...`.
"""
from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, Depends, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse

from panotrack.app.server.deps import get_scene
from panotrack.app.server.view3d.scene_view import SceneView
from panotrack.app.server.view3d.viser_adapter import KEY_HEADER, client_html

log = logging.getLogger("panotrack.server")
router = APIRouter(tags=["3d view"])


@router.get("/viser/", response_class=HTMLResponse, include_in_schema=False)
def viser_client() -> HTMLResponse:
    return HTMLResponse(client_html())


@router.websocket("/viser/ws")
@router.websocket("/viser/")
async def viser_ws(ws: WebSocket, scene: SceneView | None = Depends(get_scene)):
    import websockets

    if scene is None:
        await ws.close(code=1011, reason="3D view disabled")
        return
    offered = list(ws.scope.get("subprotocols") or [])
    proto = next((p for p in offered if p.startswith("viser-v")), None)
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{scene.port}", subprotocols=[proto] if proto else None,
            max_size=None, compression=None, open_timeout=5, close_timeout=1,
            additional_headers={KEY_HEADER: scene.key},
        )
    except Exception as exc:
        log.warning("viser proxy: cannot reach the 3D view: %s", exc)
        await ws.close(code=1011, reason="3D view unavailable")
        return
    await ws.accept(subprotocol=proto)

    async def browser_to_viser():
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            data = msg.get("bytes")
            await upstream.send(data if data is not None else msg.get("text", ""))

    async def viser_to_browser():
        async for data in upstream:
            if isinstance(data, (bytes, bytearray)):
                await ws.send_bytes(bytes(data))
            else:
                await ws.send_text(data)

    to_viser, to_browser = asyncio.create_task(browser_to_viser()), asyncio.create_task(viser_to_browser())
    try:
        await asyncio.wait({to_viser, to_browser}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        browser_gone = to_viser.done()
        for t in (to_viser, to_browser):
            t.cancel()
            t.add_done_callback(_consume)
        # no await once the browser is gone: the connection's task may be torn down right away
        _abort(upstream)
        if not browser_gone:
            try:
                await ws.close()
            except (RuntimeError, WebSocketDisconnect):
                pass  # closed meanwhile


def _consume(task: asyncio.Task) -> None:
    if not task.cancelled():
        task.exception()  # retrieved: a closed socket mid-send is expected here


def _abort(upstream) -> None:
    transport = getattr(upstream, "transport", None)
    if transport is not None:
        transport.abort()
