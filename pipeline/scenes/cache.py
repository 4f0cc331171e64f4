"""Rendered scenes in the cache: render once, serve many times (the server's default source).

    <cache>/scenes/NAME.mp4, NAME.json, NAME.odometry.csv (moving robot), NAME.stamp.json

The stamp is written last and names the render version, the seed and a digest of the scene: files without a matching
stamp (an older renderer, an interrupted render) are rendered again. A lock file serialises
processes asking for the same scene at once (the server and a benchmark): the second one waits
and then finds the finished render.
"""
from __future__ import annotations

import fcntl
import hashlib
import json
from pathlib import Path

from ..detection import model_store
from ..io.atomic import atomic_write_json
from .suite import get_scene
from .video import RENDER_VERSION, render_scene


def scenes_dir(cache: Path | None = None) -> Path:
    return (Path(cache) if cache else model_store.cache_dir()) / "scenes"


def ensure_scene(name: str, cache: Path | None = None, seed: int | None = None) -> tuple[Path, Path]:
    """-> (video path, annotation path) of the named scene, rendering it on first use."""
    scene = get_scene(name, seed)
    out = scenes_dir(cache)
    video, ann, stamp = out / f"{name}.mp4", out / f"{name}.json", out / f"{name}.stamp.json"
    want = {"render_version": RENDER_VERSION, "seed": scene.seed, "duration_s": scene.duration_s, "scene": scene_digest(scene)}
    if _fresh(stamp, want, video, ann):
        return video, ann
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not _fresh(stamp, want, video, ann):
            render_scene(scene, out, cache=Path(cache) if cache else None)
            atomic_write_json(stamp, want)
    return video, ann


def scene_digest(scene) -> str:
    """16 hex digits naming what a render shows. The scene's full description (walks, robot,
    seed) is its repr: a changed suite renders again. Views and postures are outside the repr
    (script.PersonScript): they are added only where a person uses one, with the side/back
    cut-outs' version, so the scenes that use neither keep the digest they had before views."""
    styled = [(p.id, p.view, p.posture) for p in scene.people if (p.view, p.posture) != ("front", "standing")]
    if styled:
        from .video_people import CACHE_VERSION as VIDEO_PEOPLE_VERSION

        styled.append(("video_people", VIDEO_PEOPLE_VERSION))
    if any(p.posture == "sitting" for p in scene.people):
        from .people import SEATED_VERSION

        styled.append(("seated", SEATED_VERSION))
    return hashlib.sha256((repr(scene) + (repr(styled) if styled else "")).encode()).hexdigest()[:16]


def _fresh(stamp: Path, want: dict, video: Path, ann: Path) -> bool:
    try:
        return json.loads(stamp.read_text()) == want and video.is_file() and ann.is_file()
    except (OSError, ValueError):
        return False
