"""REST routes for the robot formats (docs/robot.md), mounted under /api.

    GET /api/robot                          the live outputs (Foxglove server, rosbridge) and their counters
    GET /api/sessions/{id}/rosbag.zip       the session's processed frames as a ROS 2 bag (rosbag2
                                            folder, MCAP storage) in a zip: unzip, then `ros2 bag play
                                            NAME` or open NAME/NAME.mcap in Foxglove
        ?images=true                        also /panotrack/image (the frames with overlays, read again)
        &image_width=960                    their width

Stamps: a bag session's own header stamps; any other session's frame times from its start
(wall clock). The bag is written in a temporary folder that is removed after the answer.
"""
from __future__ import annotations

import asyncio
import shutil
import tempfile
import zipfile
from io import BytesIO
from pathlib import Path

from fastapi import APIRouter, Depends, Query, Response

from panotrack.app.server.api_models import errors, media
from panotrack.app.server.deps import get_sessions
from panotrack.app.server.robot.responses import RobotOutputs
from panotrack.app.server.security.http_names import content_disposition
from panotrack.app.server.sessions.manager import Session, SessionManager
from panotrack.app.server.sessions.sessions_api import get_session


router = APIRouter(tags=["robot"])


@router.get("/robot", response_model=RobotOutputs)
def robot_outputs(sessions: SessionManager = Depends(get_sessions)) -> dict:
    return {"outputs": [{"kind": type(s).__name__.removesuffix("Sink").lower(), **s.stats()} for s in sessions.sinks]}


@router.get("/sessions/{session_id}/rosbag.zip", response_class=Response,
            responses={**media("application/zip", "a rosbag2 folder (MCAP storage), zipped"), **errors(404)})
async def export_rosbag(s: Session = Depends(get_session), images: bool = False,
                        image_width: int = Query(960, ge=64, le=8192)):
    name = f"{bag_stem(s)}_panotrack"
    data = await asyncio.to_thread(session_bag_zip, s, name, images, image_width)
    return Response(data, media_type="application/zip",
                    headers={"Content-Disposition": content_disposition(f"{name}.zip")})


def bag_stem(s: Session) -> str:
    """A file name from the session's source (its stem; "live" for a camera or stream)."""
    name = Path(s.source).stem if s.kind == "recorded" else "live"
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name) or "session"


def session_origin_ns(s: Session) -> int:
    clock = getattr(getattr(getattr(s, "frames", None), "source", None), "clock", None)
    return int(clock.origin_ns) if clock is not None else int(s.created * 1e9)


def session_bag_zip(s: Session, name: str, images: bool, image_width: int) -> bytes:
    from panotrack.pipeline.io.bag_writer import BagWriter
    from panotrack.pipeline.io.ros_messages import JPEG_QUALITY, RosOutputOptions

    from panotrack.app.server.sessions.panorama_jpeg import render_overlay

    tmp = Path(tempfile.mkdtemp(prefix="panotrack-rosbag-"))
    try:
        options = RosOutputOptions(time_origin_ns=session_origin_ns(s), images=images, image_width=image_width)
        with BagWriter(tmp / name, options) as bag:
            for result in s.results():
                jpeg = None
                if images:
                    got = s.image_at(result.frame)
                    if got is not None:
                        jpeg = render_overlay(got[1], result, image_width, quality=JPEG_QUALITY)
                bag.write_jpeg(result, jpeg)
        buf = BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for f in sorted((tmp / name).iterdir()):
                zf.write(f, f"{name}/{f.name}")
        return buf.getvalue()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
