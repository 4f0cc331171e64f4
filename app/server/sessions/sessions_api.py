"""REST API for sessions: create / list / control / delete, frame images, exports.

A user's mistake (a bad source, a path outside the data dirs, an unknown strategy) is a 4xx
with a one-line `detail`; the server never dies of one.
"""
from __future__ import annotations

import asyncio
import os
from pathlib import Path
from typing import Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from panotrack.pipeline.config import STRATEGY_NAMES, PanotrackConfig, StrategyName, apply_params
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.tracks_jsonl import tracks_text

from panotrack.app.server.api_models import errors, media
from panotrack.app.server.view3d import recording
from panotrack.app.server.deps import get_sessions, get_settings
from panotrack.app.server.security.http_names import content_disposition
from panotrack.app.server.sessions.panorama_jpeg import render_overlay
from panotrack.app.server.sessions.param_catalogue import param_catalogue
from panotrack.app.server.sessions.recorded_frames import IMAGE_EXT, VIDEO_EXT
from panotrack.app.server.sessions.responses import (FileList, Finishing, FrameJson, HandedOver, ParamValue, ServerInfo,
                                                     SessionInfo, Timeline, TrackHistory)
from panotrack.app.server.sessions.session_views import timeline, track_history
from panotrack.app.server.sessions.session import CLOSE_TIMEOUT_S
from panotrack.app.server.sessions.manager import Session, SessionManager
from panotrack.app.server.settings import Settings

router = APIRouter(tags=["sessions"])
MAX_LISTED = 500
FILES_DEPTH = 3
# a folder is offered as a frame source only when it looks like one: this many images at least,
# and (nearly) nothing else in it -- not a docs folder with two screenshots and its notes
MIN_FOLDER_FRAMES = 10
MIN_IMAGE_SHARE = 0.9


def looks_like_frames(files: list[str]) -> bool:
    """True for the file names of a folder of video frames (see MIN_FOLDER_FRAMES)."""
    shown = [f for f in files if not f.startswith(".")]
    images = sum(Path(f).suffix.lower() in IMAGE_EXT for f in shown)
    return images >= MIN_FOLDER_FRAMES and images >= MIN_IMAGE_SHARE * len(shown)


# The edge's models: NaN / Infinity (which Python's JSON reader accepts) are refused with a 422
# naming the field, as are unknown fields and over-long strings; values are then checked against
# their ranges in pipeline/config.py (apply_params).
STRICT = ConfigDict(allow_inf_nan=False, extra="forbid")
MAX_PARAMS = 64


class SessionCreate(BaseModel):
    model_config = STRICT
    source: str | None = Field(None, max_length=4096, description="file or folder under a data dir, camera index, /dev/videoN or stream URL; "
                                                 "null = the default scene")
    strategy: StrategyName | None = None
    params: dict[str, ParamValue] = Field(default_factory=dict, max_length=MAX_PARAMS)
    autoplay: bool = True
    realtime: bool = Field(True, description="pace recorded sources at their fps x speed (false: as fast as processing allows)")
    image_topic: str | None = Field(None, max_length=1024, description="a ROS bag's image topic (default: its one panorama topic)")
    odom_topic: str | None = Field(None, max_length=1024, description="a ROS bag's odometry topic or /tf (default: its one Odometry topic, else tf)")


class SessionControl(BaseModel):
    model_config = STRICT
    action: Literal["play", "pause", "step", "seek", "speed", "loop", "activate"]
    value: float | None = Field(None, ge=-1e9, le=1e9, description="step: frames (default 1, may be negative); seek: frame index; speed: factor; "
                                                  "loop: 1 on, 0 off")


class TargetHandover(BaseModel):
    """An operator's "follow this one": the target goes to this track of the frame shown."""

    model_config = STRICT
    track_id: int | None = Field(..., ge=0, le=2**63 - 1, description="a track of the frame shown, or null to release the target "
                                                  "(nobody is followed until the next hand-over)")


class SessionConfig(BaseModel):
    model_config = STRICT
    strategy: StrategyName | None = None
    params: dict[str, ParamValue] = Field(default_factory=dict, max_length=MAX_PARAMS)


def get_session(session_id: str, sessions: SessionManager = Depends(get_sessions)) -> Session:
    try:
        return sessions.get(session_id)
    except KeyError:
        raise HTTPException(404, f"no session {session_id!r}") from None


def _info(s: Session, sessions: SessionManager) -> dict:
    d = s.info()
    d["active"] = s.id == sessions.active_id
    return d


@router.get("/info", response_model=ServerInfo)
def server_info(settings: Settings = Depends(get_settings), sessions: SessionManager = Depends(get_sessions)) -> dict:
    """What the page needs to start: the active session, strategies, and the tunable parameters
    with their defaults and descriptions (from pipeline/config.py)."""
    return {
        "active_session": sessions.active_id,
        "startup_error": sessions.startup_error,
        "strategies": list(STRATEGY_NAMES),
        "params": list(param_catalogue()),
        "viser": sessions.scene is not None,
        "token_required": settings.token_required,
    }


@router.get("/files", response_model=FileList)
def list_files(settings: Settings = Depends(get_settings)) -> dict:
    """Videos, frame folders and ROS bags under the data dirs (names usable as `source`); at most
    MAX_LISTED entries, FILES_DEPTH folders deep, hidden folders skipped."""
    from panotrack.pipeline.io.bag_source import BAG_SUFFIXES, is_bag

    out: list[dict] = []
    for root in settings.data_dirs:
        for here, dirs, files in os.walk(root):
            rel = Path(here).relative_to(root)
            if rel.parts and is_bag(here):  # a rosbag2 folder is one source, not a folder of files
                out.append({"name": rel.as_posix(), "kind": "bag"})
                dirs[:] = []
                continue
            dirs[:] = sorted(d for d in dirs if not d.startswith(".")) if len(rel.parts) < FILES_DEPTH else []
            if rel.parts and looks_like_frames(files):
                out.append({"name": rel.as_posix(), "kind": "frames"})
            out += [{"name": (rel / f).as_posix(), "kind": "video"} for f in sorted(files)
                    if Path(f).suffix.lower() in VIDEO_EXT and not f.startswith(".")]
            out += [{"name": (rel / f).as_posix(), "kind": "bag"} for f in sorted(files)
                    if Path(f).suffix.lower() in BAG_SUFFIXES and not f.startswith(".")]
            if len(out) >= MAX_LISTED:
                return {"files": out[:MAX_LISTED], "truncated": True}
    return {"files": out, "truncated": False}


@router.get("/sessions", response_model=list[SessionInfo])
def list_sessions(sessions: SessionManager = Depends(get_sessions)) -> list[dict]:
    return [_info(s, sessions) for s in sessions.list()]


@router.post("/sessions", status_code=201, response_model=SessionInfo, responses=errors(400, 403, 404))
def create_session(body: SessionCreate, settings: Settings = Depends(get_settings),
                   sessions: SessionManager = Depends(get_sessions)) -> dict:
    from panotrack.app.server.sessions.source_open import open_source_spec

    apply_params_check(body.params)
    opened = open_source_spec(body.source, settings, trusted=False, image_topic=body.image_topic, odom_topic=body.odom_topic)
    s = sessions.create(opened, strategy=body.strategy, params=body.params, autoplay=body.autoplay, realtime=body.realtime)
    return _info(s, sessions)


def apply_params_check(params: dict) -> None:
    apply_params(PanotrackConfig(), params)  # raises InputError naming a bad parameter


@router.get("/sessions/{session_id}", response_model=SessionInfo, responses=errors(404))
def session_info(s: Session = Depends(get_session), sessions: SessionManager = Depends(get_sessions)) -> dict:
    return _info(s, sessions)


@router.delete("/sessions/{session_id}", status_code=204,
               responses={202: {"model": Finishing, "description": "closed, a frame still finishing"}, **errors(404)})
def delete_session(session_id: str, sessions: SessionManager = Depends(get_sessions)) -> Response:
    try:
        stopped = sessions.delete(session_id)
    except KeyError:
        raise HTTPException(404, f"no session {session_id!r}") from None
    if not stopped:  # said, not hidden: the session is gone from the list, its frame still runs
        return JSONResponse({"detail": f"session {session_id} is closed but still finishing a frame that has taken "
                                       f"over {CLOSE_TIMEOUT_S:g} s; it releases its model and frames when that ends"},
                            status_code=202)
    return Response(status_code=204)


@router.post("/sessions/{session_id}/control", response_model=SessionInfo, responses=errors(400, 404))
def control_session(body: SessionControl, s: Session = Depends(get_session),
                    sessions: SessionManager = Depends(get_sessions)) -> dict:
    a, v = body.action, body.value
    if a == "play":
        s.play()
    elif a == "pause":
        s.pause()
    elif a == "step":
        s.step(int(v) if v is not None else 1)
    elif a == "seek":
        if v is None:
            raise InputError("seek: value (frame index) is required")
        s.seek(int(v))
    elif a == "speed":
        if v is None:
            raise InputError("speed: value (factor) is required")
        s.set_speed(float(v))
    elif a == "loop":
        s.set_loop(bool(v) if v is not None else True)
    elif a == "activate":
        sessions.activate(s.id)
    return _info(s, sessions)


@router.patch("/sessions/{session_id}/config", response_model=SessionInfo, responses=errors(400, 404))
def configure_session(body: SessionConfig, s: Session = Depends(get_session),
                      sessions: SessionManager = Depends(get_sessions)) -> dict:
    """Change strategy and/or main parameters at run time (tracker state is kept)."""
    apply_params_check({**s.params, **body.params})
    s.configure(strategy=body.strategy, params=body.params)
    return _info(s, sessions)


@router.get("/sessions/{session_id}/frames/{index}", response_model=FrameJson, responses=errors(404))
def frame_result(index: int, detections: bool = True, s: Session = Depends(get_session)) -> JSONResponse:
    """One processed frame (tracks JSONL schema, plus the raw detections)."""
    r = s.result_at(index)
    if r is None:
        raise HTTPException(404, f"frame {index} of session {s.id} is not processed (yet)")
    return JSONResponse(r.to_json(with_detections=detections))  # the JSONL contract's own serializer


@router.post("/sessions/{session_id}/target", response_model=HandedOver,
             responses=errors(400, 404, c409="no frame has been tracked yet"))
def hand_over_target(body: TargetHandover, s: Session = Depends(get_session),
                     sessions: SessionManager = Depends(get_sessions)) -> dict:
    """Hand the target to a track of the frame shown (null: release it). The re-id model learns
    the new target from scratch; the next frame carries `target_handover` {"from", "to"} (also in
    /ws/tracks and the tracks JSONL). A recorded session shown at an earlier frame tracks again from there."""
    shown = s.shown
    if shown is None:
        raise HTTPException(409, "no frame has been tracked yet: nobody to hand the target to")
    ids = sorted(t.id for t in shown.result.tracks)
    if body.track_id is not None and body.track_id not in ids:
        raise HTTPException(422, f"track_id: {body.track_id} is not in the frame shown (frame {shown.index} has "
                                 f"{', '.join(map(str, ids)) or 'nobody'})")
    s.hand_over(body.track_id)
    return {**_info(s, sessions), "handover": {"track_id": body.track_id, "after_frame": shown.index}}


@router.get("/sessions/{session_id}/timeline", response_model=Timeline, responses=errors(404))
def session_timeline(s: Session = Depends(get_session)) -> dict:
    """The target over the processed frames (runs of its id), the events the seek bar marks
    (target lost, ID changes, hand-overs) and the annotated keyframes."""
    frames = getattr(s, "frames", None)
    return timeline(s.results(), s.annotations, getattr(frames, "frame_count", None), getattr(frames, "fps", None))


@router.get("/sessions/{session_id}/tracks/{track_id}/history", response_model=TrackHistory, responses=errors(404))
def track_history_route(track_id: int, s: Session = Depends(get_session)) -> dict:
    """One person over the processed frames: range and bearing per frame, and when they were the target."""
    return track_history(s.results(), track_id)


@router.get("/sessions/{session_id}/frame.jpg", response_class=Response,
            responses={**media("image/jpeg", "the panorama with overlays"), **errors(404)})
async def frame_image(s: Session = Depends(get_session), index: int | None = None,
                      overlays: bool = True, width: int = Query(1280, ge=64, le=8192), quality: int = Query(80, ge=10, le=100)):
    """The panorama of a frame (default: the one shown now) with overlays, as JPEG."""
    # reading an older frame again (a seek in the file) and encoding take milliseconds: off the
    # event loop, so streams, the 3D view's relay and other tabs do not stall
    got = await asyncio.to_thread(_panorama_jpeg, s, index, width, quality, overlays)
    if got is None:
        raise HTTPException(404, "no image for that frame (not processed yet, or a live frame that is gone)")
    i, jpg = got
    return Response(jpg, media_type="image/jpeg", headers={"X-Frame-Index": str(i), "Cache-Control": "no-store"})


def _panorama_jpeg(s: Session, index: int | None, width: int, quality: int, overlays: bool) -> tuple[int, bytes] | None:
    got = s.image_at(index)
    if got is None:
        return None
    i, img = got
    return i, render_overlay(img, s.result_at(i), width, quality=quality, overlays=overlays)


@router.get("/sessions/{session_id}/tracks.jsonl", response_class=Response,
            responses={**media("application/x-ndjson", "tracks JSONL, one frame a line"), **errors(404)})
def export_tracks(s: Session = Depends(get_session)):
    """All processed frames as tracks JSONL (DESIGN.md schema)."""
    return Response(tracks_text(s.results()), media_type="application/x-ndjson",
                    headers={"Content-Disposition": content_disposition(f"{_stem(s)}.tracks.jsonl")})


@router.get("/sessions/{session_id}/recording.viser", response_class=Response,
            responses={**media("application/octet-stream", "a viser recording"), **errors(404, 503)})
async def export_viser(s: Session = Depends(get_session), settings: Settings = Depends(get_settings)):
    """The session's 3D view as a `.viser` recording (play it with /viser/?playbackPath=...)."""
    data = await asyncio.to_thread(recording.session_recording, s, settings.trail_length)
    return Response(data, media_type="application/octet-stream",
                    headers={"Content-Disposition": content_disposition(f"{_stem(s)}.viser")})


@router.get("/sessions/{session_id}/recording.html", response_class=Response,
            responses={**media("text/html", "a standalone player of the recording"), **errors(404, 503)})
async def export_html(s: Session = Depends(get_session), settings: Settings = Depends(get_settings)):
    """A standalone HTML file that plays the session's 3D view (opens from disk, no server)."""
    data = await asyncio.to_thread(recording.session_recording, s, settings.trail_length)
    html = recording.standalone_html(data, title=f"panotrack: {s.label}")
    return Response(html, media_type="text/html",
                    headers={"Content-Disposition": content_disposition(f"{_stem(s)}.html")})


def _stem(s: Session) -> str:
    name = Path(s.source).stem if s.kind == "recorded" else "live"
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "session"
