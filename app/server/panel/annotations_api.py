"""REST routes of the annotation panel (web_static/annotate.html), mounted under /api.

    GET  /api/videos                              videos and ROS bags in the data folders
    GET  /api/videos/{name}                       frame count, fps, size; annotation / tracks present
    GET  /api/videos/{name}/frames/{i}.jpg        frame i (0-based) as JPEG at full resolution
    GET  /api/annotations/{name}                  the annotation document (version 0 if none yet)
    PUT  /api/annotations/{name}                  save; the body's `version` is the base version:
                                                  stale -> 409 with the current document
    POST /api/annotations/{name}/interpolate      a document with keyframe gaps filled (not saved)
    GET  /api/annotations/{name}/prefill/{i}      proposals from the tracker's output for frame i
    GET  /api/annotations/{name}/prefill-track/{id}?start=&end=&every=
                                                  one tracker track's proposals over a range
    GET  /api/annotations/{name}/export/coco      COCO-keypoints JSON
    GET  /api/annotations/{name}/export/csv       the paper-style CSV (?target_only=true)
    POST /api/annotations/{name}/score            the scorer on the saved file vs the tracker's output
    POST /api/videos/{name}/track?strategy=roi    run the tracker over the video in the background
    GET  /api/videos/{name}/track                 that job's progress (DELETE cancels it)

`name` is a file name in one of the data folders (no '/' or '..': 400), or a rosbag2 folder's
name; a bag is shown like a video, its frames the messages of its image topic in order (the
annotation file keys frames by that message index). Its annotations live in
`annotations_dir/<stem>.json`, its tracker output in `<stem>.tracks.jsonl` in the annotations
folder, in a `serve --tracks-dir` (a whole dataset's `panotrack batch --out` folder), or beside
the video (`panotrack track VIDEO --out annotations/<stem>.tracks.jsonl`).
A bad body never reaches the file: 413 when too large, 422 naming the field when invalid.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import JSONResponse, Response
from starlette.concurrency import run_in_threadpool

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.annotation_tools import interpolate_annotations, prefill_from_frame_result, to_coco, to_csv
from panotrack.pipeline.io.annotations import AnnotationSet, parse_annotations
from panotrack.pipeline.io.bag_source import BAG_SUFFIXES, is_bag
from panotrack.pipeline.io.tracks_jsonl import TrackLog

from panotrack.app.server.api_models import errors, media
from panotrack.app.server.panel.annotation_store import AnnotationStore, VersionConflict
from panotrack.app.server.deps import get_panel, get_settings
from panotrack.app.server.panel.frame_jpegs import VideoInfo
from panotrack.app.server.panel.panel_state import PanelState
from panotrack.app.server.panel.responses import (AnnotationDocument, CocoDocument, Conflict, Prefill, SavedDocument,
                                                  ScoreReport, TrackJobAnswer, TrackJobState, TrackPrefill, VideoDetails,
                                                  VideoList)
from panotrack.app.server.security.http_names import content_disposition
from panotrack.app.server.security.paths import PathNotAllowed, resolve_data_path
from panotrack.app.server.settings import Settings
from panotrack.app.server.panel.track_job import TrackJob

router = APIRouter(tags=["annotations"])

# The routes that read the annotation document themselves (size limit, strict JSON, 422 naming the
# field) still document it, so clients and the API fuzz test (tests/app/server/test_fuzz_api.py)
# know its shape: the document as GET gives it (panel/responses.py)
DOCUMENT_BODY = {"requestBody": {"required": True, "content": {"application/json": {"schema": {
    "$ref": "#/components/schemas/AnnotationDocument"}}}}}
NAME_ERRORS = errors(400, 404)  # a name that is not a plain file name; no such video

VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg")
TRACKS_SUFFIX = ".tracks.jsonl"


# -- names and files -------------------------------------------------------------------------


@dataclass(frozen=True)
class Video:
    name: str
    path: Path
    stem: str


def _video(name: str, settings: Settings, panel: PanelState) -> Video:
    """A video of the data folders by file name, else one a session of the server is playing
    (the default scene lives in the cache, a file given to `serve` anywhere): what is watched
    can always be annotated."""
    if "/" in name or "\\" in name or ".." in name or name.startswith("."):
        raise HTTPException(400, f"video name {name!r}: a plain file name in a data folder is expected (no '/', '\\', '..' or leading '.')")
    try:
        path = resolve_data_path(name, settings, field="video")
    except PathNotAllowed as exc:
        raise HTTPException(400, str(exc)) from None
    except InputError as exc:
        sess = panel.watched().get(name)
        if sess is None:
            raise HTTPException(404, str(exc)) from None
        path = sess.frames.path
    if not path.is_file() and not is_bag(path):
        raise HTTPException(404, f"video: {name!r} is not a file (nor a rosbag2 folder)")
    return Video(name, path, Path(name).stem)


def _listed(p: Path) -> bool:
    """A video file, a bag file or a rosbag2 folder: what the panel opens like a video."""
    if p.is_file():
        return p.suffix.lower() in VIDEO_SUFFIXES or p.suffix.lower() in BAG_SUFFIXES
    return p.is_dir() and is_bag(p)


def _size(p: Path) -> int:
    return sum(f.stat().st_size for f in p.iterdir() if f.is_file()) if p.is_dir() else p.stat().st_size


def _info(panel: PanelState, video: Video) -> VideoInfo:
    try:
        return panel.frames.info(video.path)
    except InputError as exc:
        raise HTTPException(422, str(exc)) from None


def _tracks_path(video: Video, settings: Settings) -> Path | None:
    """The video's tracker output: in the annotations folder (the panel's own Track job), in a
    `--tracks-dir` (a `panotrack batch` output folder), else beside the video."""
    name = f"{video.stem}{TRACKS_SUFFIX}"
    for p in (settings.annotations_dir / name, *(d / name for d in settings.tracks_dirs), video.path.with_name(name)):
        if p.is_file():
            return p
    return None


def _tracks_log(panel: PanelState, path: Path) -> TrackLog:
    try:
        return panel.tracks(path)
    except InputError as exc:
        raise HTTPException(422, str(exc).replace(str(path.parent) + "/", "")) from None


# -- videos ----------------------------------------------------------------------------------


@router.get("/videos", response_model=VideoList)
def list_videos(settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    seen: dict[str, dict] = {}
    for root in settings.data_dirs:
        for p in sorted(root.iterdir()):
            if p.name in seen or p.name.startswith(".") or not _listed(p):
                continue
            v = Video(p.name, p, p.stem)
            try:
                seen[p.name] = _listing(v, settings, panel)
            except OSError:  # a name the file system cannot extend (250 bytes + ".json"), a vanished file
                continue
    active = panel.sessions.active() if panel.sessions is not None else None
    for name, sess in panel.watched().items():
        if name not in seen:
            seen[name] = _listing(Video(name, sess.frames.path, Path(name).stem), settings, panel)
        seen[name]["session"] = sess.id
    for name, entry in seen.items():
        entry["active"] = active is not None and getattr(active, "video", None) == name
    return {"videos": list(seen.values()), "data_dirs": [str(d) for d in settings.data_dirs]}


def _listing(v: Video, settings: Settings, panel: PanelState) -> dict:
    return {
        "name": v.name,
        "bytes": _size(v.path),
        "annotated": panel.store.exists(v.stem),
        "tracks": _tracks_path(v, settings) is not None,
        "session": None,  # a server session playing it (the live view can show it)
    }


@router.get("/videos/{name}", response_model=VideoDetails, responses=NAME_ERRORS)
def video_info(name: str, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    v = _video(name, settings, panel)
    info = _info(panel, v)
    tracks = _tracks_path(v, settings)
    session = panel.session_playing(v.path)
    return {
        "name": v.name,
        "frames": info.frames,
        "fps": info.fps,
        "width": info.width,
        "height": info.height,
        "annotation_file": f"{v.stem}.json",
        "annotated": panel.store.exists(v.stem),
        "tracks_file": None if tracks is None else tracks.name,
        "session": None if session is None else session.id,  # a server session playing this video
    }


@router.get("/videos/{name}/frames/{index}.jpg", response_class=Response,
            responses={**media("image/jpeg", "the frame at full resolution"), **NAME_ERRORS})
def video_frame(name: str, index: int, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    v = _video(name, settings, panel)
    info = _info(panel, v)
    if not 0 <= index < info.frames:
        raise HTTPException(404, f"frame {index}: the video has frames 0..{info.frames - 1}")
    data = panel.frames.jpeg(v.path, index)
    if data is None:
        raise HTTPException(404, f"frame {index}: could not be decoded (the file may end early)")
    return Response(data, media_type="image/jpeg", headers={"Cache-Control": "private, max-age=3600"})


# -- annotation documents --------------------------------------------------------------------


@router.get("/annotations/{name}", response_model=AnnotationDocument,
            responses={**NAME_ERRORS, **errors(c409="the saved file cannot be read")})
def get_annotations(name: str, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    v = _video(name, settings, panel)
    return _json(_load(panel, v).to_json())


@router.put("/annotations/{name}", openapi_extra=DOCUMENT_BODY, response_model=SavedDocument,
            responses={**NAME_ERRORS, **errors(413), 409: {"model": Conflict, "description": "the save was based on an older "
                       "version (the current document comes with it), or the saved file cannot be read"}})
async def put_annotations(
    name: str, request: Request, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)
):
    v = _video(name, settings, panel)
    raw = await _read_json(request, settings.max_annotation_bytes)
    if not isinstance(raw, dict) or "version" not in raw:
        raise HTTPException(422, "body: field 'version' (the version this edit is based on) is required")
    info = await run_in_threadpool(_info, panel, v)
    doc = _validate(raw, v, info)
    base = doc.version
    try:
        result = await run_in_threadpool(panel.store.save, v.stem, doc, base)
    except VersionConflict as exc:
        return JSONResponse(status_code=409, content={"detail": str(exc), "document": exc.current.to_json()})
    except InputError as exc:  # the file on disk is unreadable: say so, never overwrite it
        raise HTTPException(409, _unreadable(exc, panel.store)) from None
    return _json({**result.document, "changed": result.changed})


@router.post("/annotations/{name}/interpolate", openapi_extra=DOCUMENT_BODY, response_model=AnnotationDocument,
             responses={**NAME_ERRORS, **errors(413)})
async def interpolate(
    name: str,
    request: Request,
    track_id: int | None = Query(None, description="only this track (default: every track)"),
    max_gap: int | None = Query(None, ge=2, description="leave gaps longer than this many frames empty"),
    settings: Settings = Depends(get_settings),
    panel: PanelState = Depends(get_panel),
):
    v = _video(name, settings, panel)
    raw = await _read_json(request, settings.max_annotation_bytes)
    info = await run_in_threadpool(_info, panel, v)
    doc = _validate(raw, v, info)
    out = interpolate_annotations(doc, None if track_id is None else [track_id], max_gap)
    return _json(out.to_json())


def _tracker_output(v: Video, settings: Settings, panel: PanelState):
    """(frame -> tracks JSONL line or None, where it comes from): the tracks file, else a
    server session playing this video (the frames it has processed so far)."""
    path = _tracks_path(v, settings)
    if path is not None:
        log = _tracks_log(panel, path)

        def logged(index: int):
            result = log.frames.get(index)
            return None if result is None else result.to_json()

        return logged, path.name
    session = panel.session_playing(v.path)
    if session is None:
        raise HTTPException(
            404,
            f"no tracker output for {v.name}: press Track, or run `panotrack track {v.name} --out "
            f"{settings.annotations_dir.name}/{v.stem}{TRACKS_SUFFIX}`",
        )

    def line(index: int):
        result = session.result_at(index)
        return None if result is None else result.to_json()

    return line, f"session {session.id}"


@router.get("/annotations/{name}/prefill/{index}", response_model=Prefill, response_model_exclude_unset=True,
            responses=NAME_ERRORS)
def prefill(name: str, index: int, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    """The tracker's people in frame `index`: from the tracks file, else from a server session
    playing this video (frames it has processed so far)."""
    v = _video(name, settings, panel)
    info = _info(panel, v)
    if not 0 <= index < info.frames:
        raise HTTPException(404, f"frame {index}: the video has frames 0..{info.frames - 1}")
    line_at, source = _tracker_output(v, settings, panel)
    line = line_at(index)
    people = [] if line is None else [a.to_json() for a in prefill_from_frame_result(line)]
    return {"frame": index, "tracks_file": source, "in_tracks": line is not None, "people": people}


@router.get("/annotations/{name}/prefill-track/{tracker_id}", response_model=TrackPrefill, response_model_exclude_unset=True,
            responses=NAME_ERRORS)
def prefill_track(
    name: str,
    tracker_id: int,
    start: int = Query(..., ge=0, description="first frame"),
    end: int | None = Query(None, ge=0, description="last frame (default: the video's last)"),
    every: int = Query(1, ge=1, le=1000, description="one proposal every this many frames"),
    settings: Settings = Depends(get_settings),
    panel: PanelState = Depends(get_panel),
):
    """One tracker track's proposals over a range of frames (start, start + every, ... <= end),
    for accepting a whole stretch at once. Sampled frames where the track is missing are left out;
    `last_frame` is the last frame of the range in which the tracker still had the track."""
    v = _video(name, settings, panel)
    info = _info(panel, v)
    stop = info.frames - 1 if end is None else min(end, info.frames - 1)
    if start > stop:
        raise HTTPException(422, f"start: frame {start} is after the range's end ({stop})")
    line_at, source = _tracker_output(v, settings, panel)
    people, last = [], None
    for f in range(start, stop + 1):
        line = line_at(f)
        mine = [a for a in prefill_from_frame_result(line) if a.track_id == tracker_id] if line is not None else []
        if mine:
            last = f
            if (f - start) % every == 0:
                people.append(mine[0].to_json())
    return {"tracker_id": tracker_id, "tracks_file": source, "start": start, "end": stop, "every": every,
            "last_frame": last, "people": people}


@router.get("/annotations/{name}/export/coco", response_model=CocoDocument,
            responses={**NAME_ERRORS, **errors(c409="the saved file cannot be read")})
def export_coco(name: str, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    v = _video(name, settings, panel)
    body = json.dumps(to_coco(_load(panel, v)), indent=1)
    return Response(body, media_type="application/json", headers=_attachment(f"{v.stem}.coco.json"))


@router.get("/annotations/{name}/export/csv", response_class=Response,
            responses={**media("text/csv", "the paper-style CSV"), **NAME_ERRORS, **errors(c409="the saved file cannot be read")})
def export_csv(
    name: str, target_only: bool = False, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)
):
    v = _video(name, settings, panel)
    return Response(to_csv(_load(panel, v), target_only), media_type="text/csv", headers=_attachment(f"{v.stem}.csv"))


@router.post("/annotations/{name}/score", response_model=ScoreReport, responses=NAME_ERRORS)
def score(name: str, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    from panotrack.pipeline.scoring.evaluate import evaluate_files

    v = _video(name, settings, panel)
    tracks = _tracks_path(v, settings)
    if tracks is None:
        raise HTTPException(404, f"no tracker output for {v.name} to score against ({v.stem}{TRACKS_SUFFIX})")
    ann_path = panel.store.path_for(v.stem)
    if not ann_path.is_file():
        raise HTTPException(422, f"{v.name} has no saved annotations yet")
    try:
        ev = evaluate_files(tracks, ann_path, name=v.name)
    except InputError as exc:
        raise HTTPException(422, str(exc).replace(str(settings.annotations_dir) + "/", "")) from None
    version = _load(panel, v).version
    return {"video": v.name, "tracks_file": tracks.name, "annotations_version": version, **ev.to_json()}


# -- running the tracker ---------------------------------------------------------------------


@router.post("/videos/{name}/track", status_code=202, response_model=TrackJobState, responses=NAME_ERRORS)
def start_tracking(
    name: str,
    strategy: str = Query("roi", description="full, tiles or roi"),
    settings: Settings = Depends(get_settings),
    panel: PanelState = Depends(get_panel),
):
    v = _video(name, settings, panel)
    if strategy not in STRATEGY_NAMES:
        raise HTTPException(422, f"strategy must be one of {', '.join(STRATEGY_NAMES)}, not {strategy!r}")
    _info(panel, v)
    if panel.sessions is not None:  # the same processors as the sessions use
        make = panel.sessions.factory
    else:
        from panotrack.app.server.sessions.processing import pipeline_factory

        make = pipeline_factory(settings)
    with panel.jobs_lock:
        job = panel.jobs.get(v.stem)
        if job is None or not job.running:
            out = settings.annotations_dir / f"{v.stem}{TRACKS_SUFFIX}"
            job = TrackJob(v.path, out, strategy, lambda s, *odometry: make(s, {}, *odometry)).start()
            panel.jobs[v.stem] = job
    return job.info()


@router.get("/videos/{name}/track", response_model=TrackJobAnswer, responses=NAME_ERRORS)
def tracking_status(name: str, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    v = _video(name, settings, panel)
    job = panel.job(v.stem)
    return {"state": "idle"} if job is None else job.info()


@router.delete("/videos/{name}/track", response_model=TrackJobAnswer, responses=NAME_ERRORS)
def cancel_tracking(name: str, settings: Settings = Depends(get_settings), panel: PanelState = Depends(get_panel)):
    v = _video(name, settings, panel)
    job = panel.job(v.stem)
    if job is None:
        return {"state": "idle"}
    job.cancel()
    return job.info()


# -- helpers ---------------------------------------------------------------------------------


def _unreadable(exc: InputError, store: AnnotationStore) -> str:
    """A saved document that cannot be read (edited by hand, written by an older version): its path
    and why, and what to do; never overwritten by a save."""
    return (f"annotation file cannot be read: {str(exc).replace(str(store.directory.parent) + '/', '')} "
            "(fix or move that file; saves are refused until then)")


def _load(panel: PanelState, v: Video) -> AnnotationSet:
    try:
        doc = panel.store.load(v.stem, v.name)
    except InputError as exc:
        raise HTTPException(409, _unreadable(exc, panel.store)) from None
    if not doc.video:
        doc.video = v.name
    return doc


async def _read_json(request: Request, limit: int):
    """The body decoded as JSON; 413 past `limit` bytes, counted as they arrive."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise HTTPException(413, f"body is {int(declared)} bytes; the limit is {limit}")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise HTTPException(413, f"body is over the limit of {limit} bytes")
        chunks.append(chunk)
    return strict_json(b"".join(chunks))


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def strict_json(data: bytes):
    """JSON as the standard has it: NaN and Infinity (which Python's reader accepts) are a 422, as
    is nesting deeper than the interpreter's recursion limit."""
    try:
        return json.loads(data, parse_constant=_no_constant)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        where = f" (line {exc.lineno}: {exc.msg})" if isinstance(exc, json.JSONDecodeError) else ""
        raise HTTPException(422, f"body is not valid JSON{where}") from None
    except ValueError as exc:
        raise HTTPException(422, f"body: {exc} (NaN and Infinity are not allowed)") from None
    except RecursionError:
        raise HTTPException(422, "body: JSON nested too deeply") from None


def _validate(raw, v: Video, info: VideoInfo) -> AnnotationSet:
    """parse_annotations plus what only the server knows: the video's name, size and length."""
    if isinstance(raw, dict):
        raw = {k: v for k, v in raw.items() if k != "changed"}  # a field of PUT's answer, not of the file
    try:
        doc = parse_annotations(raw, "body")
    except InputError as exc:
        raise HTTPException(422, str(exc)) from None
    if doc.video and doc.video != v.name:
        raise HTTPException(422, f"body: field 'video' is {doc.video!r}, not {v.name!r}")
    doc.video = v.name
    for fid, im in sorted(doc.images.items()):
        if fid >= info.frames:
            raise HTTPException(422, f"body: images: frame {fid} is past the end of the video (frames 0..{info.frames - 1})")
        if (im.width, im.height) != (info.width, info.height):
            raise HTTPException(
                422, f"body: images: frame {fid} is {im.width}x{im.height} but the video is {info.width}x{info.height}"
            )
    seen: set[tuple[int, int]] = set()
    for i, a in enumerate(doc.annotations):
        key = (a.image_id, a.track_id)
        if key in seen:
            raise HTTPException(422, f"body: annotations[{i}]: track {a.track_id} is annotated twice in frame {a.image_id}")
        seen.add(key)
    return doc


def _json(doc: dict) -> JSONResponse:
    # a document can hold thousands of entries: skip FastAPI's recursive jsonable_encoder
    return JSONResponse(doc)


def _attachment(filename: str) -> dict:
    return {"Content-Disposition": content_disposition(filename)}
