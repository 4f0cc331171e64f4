"""The JSON the sessions routes answer with (sessions_api.py), as response models (api_models.py:
`Closed` ones are checked by FastAPI on every answer; a frame result is handed on as written).

A session's info is the base `Session.info()` plus its kind's own fields (recorded or live, told
apart by `kind`), plus `active`; a frame result is one tracks JSONL line (DESIGN.md) with the raw
detections on request.
"""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import ConfigDict, Field

from panotrack.app.server.api_models import Closed, Open

ParamValue = float | int | str | bool


class ParamInfo(Closed):
    name: str
    section: str
    default: ParamValue
    type: str
    description: str
    range: str = Field(description="what the value may be (pipeline/config.py's ranges, or its names)")


class ServerInfo(Closed):
    active_session: str | None
    startup_error: str | None
    strategies: list[str]
    params: list[ParamInfo]
    viser: bool = Field(description="the 3D view is on (false: off, or refused on this viser release)")
    token_required: bool


class FileEntry(Closed):
    name: str = Field(description="a path under a data folder, usable as a session's `source`")
    kind: Literal["video", "frames", "bag"]


class FileList(Closed):
    files: list[FileEntry]
    truncated: bool


class SettingsRevision(Closed):
    strategy: str
    params: dict[str, ParamValue]
    from_frame: int | None = Field(description="the first frame tracked with it (null: none yet)")


class SessionEvent(Closed):
    t: float = Field(description="wall-clock time, s since the epoch")
    state: str
    message: str


class _SessionInfo(Closed):
    id: str
    kind: Literal["recorded", "live"]  # each kind narrows it (a redeclared field keeps its place)
    source: str
    state: str = Field(description="starting, playing, paused, seeking, retracking, ended, error (recorded); "
                                   "connecting, live, waiting, stalled, reconnecting, paused, error (live)")
    message: str
    strategy: str
    params: dict[str, ParamValue]
    settings: list[SettingsRevision]
    frame: int | None = Field(description="the frame shown")
    processed: int
    dropped: int
    reconnects: int
    process_ms: float
    server_ms: float
    scene_ms: float
    scene_updates: int
    scene_skipped: int
    fps: float
    events: list[SessionEvent]
    timing_ms: dict[str, float]


class RecordedSessionInfo(_SessionInfo):
    kind: Literal["recorded"]
    video: str | None = Field(description="the file name the annotation panel knows it by (null: a folder of frames)")
    played: bool
    loop: bool
    playing: bool
    speed: float
    fps_source: float
    frame_count: int | None
    cached: int
    ended: bool
    settings_runs: list[tuple[int, int, int]] = Field(description="[first frame, last frame, settings revision]")
    active: bool


class LiveSessionInfo(_SessionInfo):
    kind: Literal["live"]
    playing: bool
    connected: bool
    received: int
    source_status: str
    active: bool


SessionInfo = Annotated[RecordedSessionInfo | LiveSessionInfo, Field(discriminator="kind")]


class Handover(Closed):
    track_id: int | None
    after_frame: int


class RecordedHandedOver(RecordedSessionInfo):
    handover: Handover


class LiveHandedOver(LiveSessionInfo):
    handover: Handover


HandedOver = Annotated[RecordedHandedOver | LiveHandedOver, Field(discriminator="kind")]


class Finishing(Closed):
    detail: str


class Lost(Closed):
    """The target lost (an id, then none)."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    frame: int
    kind: Literal["lost"]
    from_: int = Field(alias="from")


class Changed(Closed):
    """handover: an operator's (`to` null: released); id_change: the target came back as, or
    swapped to, another track."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    frame: int
    kind: Literal["handover", "id_change"]
    from_: int | None = Field(alias="from")
    to: int | None


class Timeline(Closed):
    frame_count: int | None
    fps: float | None
    processed: tuple[int, int] | None = Field(description="[first, last] processed frame")
    processed_count: int
    target_runs: list[tuple[int, int, int | None]] = Field(description="[first frame, last frame, target id or null]")
    events: list[Annotated[Lost | Changed, Field(discriminator="kind")]]
    keyframes: list[int]


class TrackHistory(Closed):
    track_id: int
    frames: list[int]
    t: list[float]
    range: list[float] = Field(description="m from the robot, per frame")
    bearing: list[float] = Field(description="degrees, robot frame (0 ahead, positive to the left)")
    target: list[bool]


# -- a frame result: one tracks JSONL line (DESIGN.md), extra fields allowed ----------------------

Pixel = tuple[float, float]


class TrackJson(Open):
    id: int
    confirmed: bool
    is_target: bool
    x: float
    y: float
    height: float
    vx: float
    vy: float
    neck: Pixel | None
    ankle: Pixel | None
    box: tuple[float, float, float, float] | None = Field(description="[u0, v0, u1, v1] px; u1 may exceed W (the seam)")
    keypoints: list[tuple[float, float, float]] | None = Field(description="COCO-17 [u, v, score]")
    # extensions (DESIGN.md, "As built")
    world: tuple[float, float] | None = None
    pos_var: float | None = None
    cov: tuple[tuple[float, float], tuple[float, float]] | None = None
    misses: int | None = None
    age: int | None = None
    target_confidence: float | None = None


class DetectionJson(Open):
    box: tuple[float, float, float, float]
    score: float
    source: str
    neck: Pixel | None
    ankle: Pixel | None
    bearing_deg: float
    x: float | None
    y: float | None
    height: float | None
    keypoints: list[tuple[float, float, float]]


class FrameHandover(Closed):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    from_: int | None = Field(alias="from")
    to: int | None


class FrameJson(Open):
    frame: int
    t: float
    image_size: tuple[int, int]
    strategy: str
    target_id: int | None
    tracks: list[TrackJson]
    timing_ms: dict[str, float]
    detections: list[DetectionJson] | None = Field(None, description="the raw detections (?detections=true)")
    # extensions (DESIGN.md, "As built")
    robot_pose: tuple[float, float, float] | None = Field(None, description="[x, y, yaw] in the ground frame")
    bootstrap: bool | None = None
    target_confidence: float | None = None
    target_state: str | None = None
    target_similarity: float | None = None
    regions: list[tuple[float, float, float, float]] | None = None
    target_handover: FrameHandover | None = None
