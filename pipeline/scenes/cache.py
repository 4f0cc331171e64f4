"""Rendered scenes in the cache: render once, serve many times (the server's default source).

    <cache>/scenes/NAME.mp4, NAME.json, NAME.odometry.csv (moving robot), NAME.stamp.json

The stamp is written last and names the render version and seed: files without a matching
stamp (an older renderer, an interrupted render) are rendered again.
"""
from __future__ import annotations

import json
from pathlib import Path

from .. import model_store
from ..atomic import atomic_write_json
from .suite import get_scene
from .video import RENDER_VERSION, render_scene


def scenes_dir(cache: Path | None = None) -> Path:
    return (Path(cache) if cache else model_store.cache_dir()) / "scenes"


def ensure_scene(name: str, cache: Path | None = None, seed: int | None = None) -> tuple[Path, Path]:
    """-> (video path, annotation path) of the named scene, rendering it on first use."""
    scene = get_scene(name, seed)
    out = scenes_dir(cache)
    video, ann, stamp = out / f"{name}.mp4", out / f"{name}.json", out / f"{name}.stamp.json"
    want = {"render_version": RENDER_VERSION, "seed": scene.seed, "duration_s": scene.duration_s}
    try:
        if json.loads(stamp.read_text()) == want and video.is_file() and ann.is_file():
            return video, ann
    except (OSError, ValueError):
        pass
    render_scene(scene, out, cache=Path(cache) if cache else None)
    atomic_write_json(stamp, want)
    return video, ann
