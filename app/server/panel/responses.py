"""The JSON the annotation panel's routes answer with (annotations_api.py), as response models
(api_models.py). The annotation document (DESIGN.md, pipeline/io/annotations.py) is `Open`: a
file may carry fields this version does not know, and they are kept; it is also the schema of
the PUT and interpolate bodies (the document as GET gives it; only `version`, `images` and
`annotations` are required there, pipeline.io.annotations.parse_annotations says the rest).
"""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from panotrack.app.server.api_models import Closed, Open

# [u, v, visibility] x (neck, left ankle, right ankle): pixels, then 0 / 1 / 2 (an integer)
Keypoints = list[float | int]


class VideoEntry(Closed):
    name: str
    bytes: int
    annotated: bool
    tracks: bool = Field(description="a tracker output (<stem>.tracks.jsonl) exists for it")
    session: str | None = Field(description="a server session playing it")
    active: bool = Field(description="that session is the one shown")


class VideoList(Closed):
    videos: list[VideoEntry]
    data_dirs: list[str]


class VideoDetails(Closed):
    name: str
    frames: int
    fps: float
    width: int
    height: int
    annotation_file: str
    annotated: bool
    tracks_file: str | None
    session: str | None


class CameraJson(Open):
    fov_h_deg: float
    fov_v_deg: float
    height_m: float
    ankle_height_m: float


class ImageJson(Open):
    id: int
    frame: int
    width: int
    height: int
    t: float | None = None


class AnnotationJson(Open):
    id: int
    image_id: int
    track_id: int
    is_target: bool
    keyframe: bool
    keypoints: Keypoints = Field(min_length=9, max_length=9)
    num_keypoints: int
    out_of_view: bool
    position: tuple[float, float] | None = Field(None, description="exact ground position (rendered scenes), m")
    neck_height: float | None = None


class Category(Open):
    id: int
    name: str
    keypoints: list[str]
    skeleton: list[tuple[int, int]]


class AnnotationDocument(Open):
    format: str
    version: int = Field(ge=0, description="bumped on each save; a PUT's `version` is the one it was based on")
    video: str
    camera: CameraJson
    target_track_id: int | None
    images: list[ImageJson]
    annotations: list[AnnotationJson]
    categories: list[Category]


class SavedDocument(AnnotationDocument):
    changed: bool = Field(description="false when the saved file already held this document")


class Conflict(Closed):
    detail: str
    document: AnnotationDocument | None = Field(None, description="the current document, when the save was stale")


class Proposal(AnnotationJson):
    """An annotation proposed from the tracker's output (keyframe false)."""

    source: Literal["tracker"]
    confirmed: bool


class Prefill(Closed):
    frame: int
    tracks_file: str = Field(description="where the proposals come from: a tracks file, or 'session <id>'")
    in_tracks: bool
    people: list[Proposal]


class TrackPrefill(Closed):
    tracker_id: int
    tracks_file: str
    start: int
    end: int
    every: int
    last_frame: int | None
    people: list[Proposal]


class CocoImage(Open):
    id: int
    file_name: str
    width: int
    height: int


class CocoAnnotation(Open):
    id: int
    image_id: int
    category_id: int
    keypoints: Keypoints
    num_keypoints: int
    bbox: tuple[float, float, float, float]
    area: float
    iscrowd: int


class CocoDocument(Open):
    info: dict[str, str]
    images: list[CocoImage]
    annotations: list[CocoAnnotation]
    categories: list[Category]


class ScoreReport(Open):
    """The scorer's per-video report (`panotrack score --json`'s object, pipeline/scoring)."""

    video: str
    tracks_file: str
    annotations_version: int
    name: str
    M1: float
    M2: float
    M3: float | None
    frag: int
    target_track_ids: list[int]
    annotated_frames: int
    tracked_frames: int


class NoTrackJob(Closed):
    state: Literal["idle"]


class TrackJobState(Closed):
    state: Literal["running", "done", "error", "cancelled"]
    strategy: str
    done: int = Field(description="frames tracked so far")
    total: int | None = Field(description="the video's frame count (null: not known yet)")
    message: str
    tracks_file: str
    seconds: float


TrackJobAnswer = Annotated[NoTrackJob | TrackJobState, Field(discriminator="state")]
