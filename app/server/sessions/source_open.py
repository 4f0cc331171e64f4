"""SOURCE string -> an opened source for a session, with its ground truth when there is one.

    None                       the default scene (pipeline.scenes: rendered once, then cached)
    "0", "/dev/video2", URL    a live source (pipeline.live_sources.LiveSource)
    a file or folder name      a recorded source; through the API it must resolve under the data
                               dirs (paths.resolve_data_path); from the command line any path.

Ground truth: `<annotations_dir>/<video stem>.json` when it exists (the panel's files), or the
annotation the scene generator wrote for a rendered scene.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from panotrack.pipeline.errors import InputError, PanotrackError
from panotrack.pipeline.io.annotations import AnnotationSet, load_annotations
from panotrack.pipeline.io.live_sources import LiveSource, describe, is_live_spec

from panotrack.app.server.security.paths import PathNotAllowed, resolve_data_path
from panotrack.app.server.sessions.recorded_frames import RecordedFrames
from panotrack.app.server.settings import Settings

log = logging.getLogger("panotrack.server")


@dataclass
class OpenedSource:
    spec: str
    label: str
    frames: RecordedFrames | None = None
    live: LiveSource | None = None
    annotations: AnnotationSet | None = None
    annotation_path: Path | None = None
    odometry: object | None = None  # a bag's own odometry (pipeline.io.bag_odometry), for the session's pipeline


def default_scene(cache: Path | None = None) -> tuple[Path, Path | None]:
    """(video, annotation) of the default rendered scene, rendering it on first use."""
    try:
        from panotrack.pipeline.scenes.cache import ensure_scene
        from panotrack.pipeline.scenes.suite import DEFAULT_SCENE
    except ImportError as exc:
        raise PanotrackError(f"the default scene is not available ({exc}); give a SOURCE") from exc
    video, ann = ensure_scene(DEFAULT_SCENE, cache=cache)
    return Path(video), (Path(ann) if ann else None)


def open_source_spec(spec: str | None, settings: Settings, *, trusted: bool = False, live_kwargs: dict | None = None,
                     image_topic: str | None = None, odom_topic: str | None = None) -> OpenedSource:
    """A bag's image and odometry topics: the arguments, else (the command line's SOURCE) the
    settings', else chosen from the bag."""
    if spec is None or str(spec).strip() == "":
        video, ann = default_scene(settings.cache_dir)
        return _recorded(video, settings, label=f"default scene ({video.name})", annotation=ann)
    spec = str(spec).strip()
    if is_live_spec(spec):
        if not trusted and not settings.allow_sources:
            raise PathNotAllowed(f"source {describe(spec)!r}: cameras and network streams open through the API only "
                                 "when the server was started with --allow-sources (or give it as serve's SOURCE)")
        kw = {"stall_s": settings.live_stall_s, "backoff_s": settings.live_backoff_s, **(live_kwargs or {})}
        return OpenedSource(spec=spec, label=describe(spec), live=LiveSource(spec, **kw))
    if trusted:
        path = Path(spec).expanduser().resolve()
        if not path.exists():
            raise InputError(f"SOURCE {spec}: no such file or folder (nor a camera index, /dev/videoN or URL)")
    else:
        path = resolve_data_path(spec, settings, field="source")
    if trusted:
        image_topic, odom_topic = image_topic or settings.image_topic, odom_topic or settings.odom_topic
    return _recorded(path, settings, label=path.name, image_topic=image_topic, odom_topic=odom_topic)


def _recorded(path: Path, settings: Settings, label: str, annotation: Path | None = None,
              image_topic: str | None = None, odom_topic: str | None = None) -> OpenedSource:
    frames = RecordedFrames(path, image_topic)
    try:
        odometry = _bag_odometry(frames, settings, odom_topic)
    except BaseException:
        frames.close()
        raise
    ann_path = annotation
    own = settings.annotations_dir / f"{path.stem}.json"
    if own.is_file():
        ann_path = own  # the panel's file wins over the generator's: it is what people corrected
    anns = None
    if ann_path is not None and ann_path.is_file():
        try:
            anns = load_annotations(ann_path)
        except PanotrackError as exc:
            log.warning("ground truth %s not used: %s", ann_path, exc)
            ann_path = None
    return OpenedSource(spec=str(path), label=label, frames=frames, annotations=anns, annotation_path=ann_path,
                        odometry=odometry)


def _bag_odometry(frames: RecordedFrames, settings: Settings, odom_topic: str | None):
    src = frames.source
    if src.kind != "bag":
        if odom_topic is not None:
            raise InputError(f"odom_topic {odom_topic}: source {frames.path.name} is not a ROS bag")
        return None
    from panotrack.pipeline.io.bag_odometry import read_bag_odometry

    return read_bag_odometry(src.path, src.clock, odom_topic=odom_topic, odom_frame=settings.odom_frame,
                             base_frame=settings.base_frame)
