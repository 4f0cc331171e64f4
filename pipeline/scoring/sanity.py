"""Is this the right pair of files? What a tracks file and an annotation file look like, and the
signs that a score compares tracks with the annotations of another video.

A tracks file says which video it is of only by its name, when named `<video stem>.tracks.jsonl`.

`file_kind` reads a file's start: a JSON object per line with `frame` and `tracks` is a tracks
JSONL, one JSON object with `annotations` or `images` is an annotation file. `suspicions` are
the warnings a score should print rather than a silent M1 = 0: the files name different
videos, annotated frames lie past the tracks' last frame, or the tracker had people in the
frames but never one near the annotated target.
"""
from __future__ import annotations

import json
from pathlib import Path

TRACKS, ANNOTATIONS = "tracks JSONL", "annotation file"
SNIFF_BYTES = 1 << 16


def file_kind(path: str | Path) -> str | None:
    """TRACKS, ANNOTATIONS, or None when the file is neither (or unreadable)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(SNIFF_BYTES).decode("utf-8", errors="replace")
    except OSError:
        return None
    first = next((ln for ln in head.splitlines() if ln.strip()), "")
    try:
        obj = json.loads(first)
        if isinstance(obj, dict) and "frame" in obj and "tracks" in obj:
            return TRACKS
    except json.JSONDecodeError:
        pass
    try:
        obj = json.loads(head) if len(head) < SNIFF_BYTES else None
    except json.JSONDecodeError:
        obj = None
    if isinstance(obj, dict) and ("annotations" in obj or "images" in obj):
        return ANNOTATIONS
    # a large annotation file: its first keys are enough
    text = head.lstrip()
    if text.startswith("{") and any(f'"{k}"' in text[:4096] for k in ("annotations", "images", "categories")):
        return ANNOTATIONS
    return None


def pair_problem(tracks: str | Path, annotations: str | Path) -> str | None:
    """A one-line reason when the pair is given the wrong way round or a file is of the wrong
    kind (None when each looks like what its place asks for, or cannot be told)."""
    t, a = file_kind(tracks), file_kind(annotations)
    if t == ANNOTATIONS and a == TRACKS:
        return (f"the files look swapped: {tracks} looks like an {ANNOTATIONS} and {annotations} like a {TRACKS}; "
                f"give the tracks first: panotrack score {annotations} {tracks}")
    if t == ANNOTATIONS:
        return f"{tracks} looks like an {ANNOTATIONS}, but a {TRACKS} goes first (TRACKS.jsonl ANNOTATIONS.json)"
    if a == TRACKS:
        return f"{annotations} looks like a {TRACKS}, but an {ANNOTATIONS} goes second (TRACKS.jsonl ANNOTATIONS.json)"
    return None


NAMED_TRACKS = ".tracks.jsonl"  # <video stem>.tracks.jsonl, the name the panel and its Track button use


def suspicions(tracks_path: str | Path, video: str, frames_annotated: list[int], tracks_frames: list[int],
               lost_reasons: dict[str, int], tracked: int) -> list[str]:
    """Warnings that the tracks may be of another video than the annotations (module docstring).

    video: the annotation file's `video` field ("" when it has none); frames_annotated: the
    target's annotated frames; tracks_frames: the frames in the tracks file; lost_reasons:
    status -> count of the target's lost frames."""
    out = []
    name = Path(tracks_path).name
    # only a file named after its video says which video it is (tracks.jsonl, out.jsonl do not)
    if video and name.endswith(NAMED_TRACKS) and name[: -len(NAMED_TRACKS)] != Path(video).stem:
        out.append(f"the annotations are of {video} but the tracks file is {Path(tracks_path).name}: tracks of another video?")
    if tracks_frames and frames_annotated:
        last = max(tracks_frames)
        past = [f for f in frames_annotated if f > last]
        if past:
            out.append(f"{len(past)} of {len(frames_annotated)} annotated frames are past the tracks' last frame ({last}): "
                       "another video, or a run cut short (--max-frames)?")
    far = lost_reasons.get("out_of_gate", 0)
    if tracked == 0 and far and far >= 0.5 * len(frames_annotated):
        out.append(f"the tracker had people in {far} annotated frames but never one near the annotated target: "
                   "tracks of another video, or another camera set-up?")
    return out
