"""`/ws/tracks`: a JSON WebSocket streaming each frame result of a session.

Messages are JSON objects. `{"type": "frame", "session": id, ...}` carries one frame result with
exactly the tracks JSONL fields (DESIGN.md; `detections` too with `?detections=1`);
`{"type": "status", ...}` carries the session's state when it changes (`?status=0` turns them
off); `{"type": "error", "detail": ...}` precedes a close. With `?ui=1` (the live page) also
`{"type": "select", "track_id": N}` when someone clicks a person in the 3D view. Query `?session=<id>` picks a session
(default: the active one). A slow client skips frames (newest wins) and never slows the tracker;
a client that goes away is simply unsubscribed.
"""
from __future__ import annotations

import asyncio
import json

from fastapi import APIRouter, Depends, WebSocket, WebSocketDisconnect

from panotrack.app.server.deps import get_sessions
from panotrack.app.server.sessions.manager import SessionManager

router = APIRouter(tags=["stream"])


def frame_message(session_id: str, result, with_detections: bool) -> str:
    d = result.to_json(with_detections=with_detections)
    d["type"] = "frame"
    d["session"] = session_id
    return json.dumps(d)


@router.websocket("/ws/tracks")
async def ws_tracks(ws: WebSocket, session: str | None = None, detections: bool = False, status: bool = True,
                    ui: bool = False, sessions: SessionManager | None = Depends(get_sessions)):
    await ws.accept()
    s = None
    if sessions is not None:
        try:
            s = sessions.get(session) if session else sessions.active()
        except KeyError:
            s = None
    if s is None:
        detail = f"no session {session!r}" if session else "no session is running"
        if sessions is not None and sessions.startup_error and not session:
            detail += f": {sessions.startup_error}"
        await ws.send_text(json.dumps({"type": "error", "detail": detail}))
        await ws.close(code=4404)
        return
    sub = s.broadcaster.subscribe(maxsize=4)
    receiver = asyncio.create_task(_drain(ws))
    try:
        if status:
            await ws.send_text(json.dumps({"type": "status", **s.info()}))
        if s.shown is not None:
            await ws.send_text(frame_message(s.id, s.shown.result, detections))
        while True:
            getter = asyncio.create_task(sub.queue.get())
            done, _ = await asyncio.wait({getter, receiver}, return_when=asyncio.FIRST_COMPLETED)
            if receiver in done:
                getter.cancel()
                break
            kind, payload = getter.result()
            if kind == "frame":
                await ws.send_text(frame_message(s.id, payload, detections))
            elif kind == "status" and status:
                await ws.send_text(json.dumps({"type": "status", **payload}))
            elif kind == "select" and ui:
                await ws.send_text(json.dumps({"type": "select", "track_id": payload}))
            elif kind == "closed":
                await ws.send_text(json.dumps({"type": "error", "detail": f"session {s.id} was closed"}))
                await ws.close(code=1001)
                break
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass  # the browser went away mid-send
    finally:
        s.broadcaster.unsubscribe(sub)
        receiver.cancel()


async def _drain(ws: WebSocket) -> None:
    """Read (and ignore) client messages until it disconnects."""
    try:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
    except (WebSocketDisconnect, RuntimeError):
        return
