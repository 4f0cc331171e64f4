"""panotrack: people in 360° equirectangular video, detected, tracked on the ground around a
robot and scored, after *People Tracking in Panoramic Video for Guiding Robots* (Bacchin, Berno,
Menegatti, Pretto).

The front door for a library user: the pipeline, a source, the config and the result types.
Open a video, run the pipeline, read the tracks:

    >>> import panotrack
    >>> pipeline = panotrack.TrackingPipeline(strategy_name="roi")  # detection: "full", "tiles" or "roi"
    >>> with panotrack.open_source(video) as source, panotrack.TracksWriter("tracks.jsonl") as out:
    ...     frames = panotrack.run_video(pipeline, source, out.write, max_frames=30)
    >>> log = panotrack.read_tracks("tracks.jsonl")  # one FrameResult per frame (DESIGN.md contract)
    >>> last = log.frames[frames - 1]
    >>> isinstance(last, panotrack.FrameResult)
    True
    >>> target = next(t for t in last.tracks if t.id == last.target_id)
    >>> target.is_target and 0.0 < (target.x ** 2 + target.y ** 2) ** 0.5 < 15.0  # metres, robot frame
    True

`pipeline.process(image, index, t)` is the same step for one frame (a live camera, a bag), and
`PanotrackConfig` holds every tunable value (`TrackingPipeline(config=...)`).

The installed package: `panotrack.pipeline` is the tracker as a library (no web, no global
state), `panotrack.app` the command line, the server and the benchmarks that compose it,
`panotrack.web_static` the browser pages. The names here are imported on first use, so that
`import panotrack` (and the `panotrack` command) stays quick.
"""
from __future__ import annotations

import importlib

# name -> the module that defines it
_FRONT_DOOR = {
    "TrackingPipeline": "panotrack.pipeline.runner",
    "open_source": "panotrack.pipeline.io.sources",
    "Frame": "panotrack.pipeline.io.sources",
    "run_video": "panotrack.pipeline.io.tracks_jsonl",
    "TracksWriter": "panotrack.pipeline.io.tracks_jsonl",
    "read_tracks": "panotrack.pipeline.io.tracks_jsonl",
    "PanotrackConfig": "panotrack.pipeline.config",
    "CameraConfig": "panotrack.pipeline.config",
    "FrameResult": "panotrack.pipeline.types",
    "TrackOutput": "panotrack.pipeline.types",
    "Detection": "panotrack.pipeline.types",
    "InputError": "panotrack.pipeline.errors",
}

__all__ = sorted(_FRONT_DOOR)


def __getattr__(name: str):
    module = _FRONT_DOOR.get(name)
    if module is None:
        raise AttributeError(f"module 'panotrack' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # looked up once
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
