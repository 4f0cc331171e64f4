"""What `panotrack batch INPUTS...` works on: each INPUT expanded into the inputs of a dataset.

An INPUT is
- a video file (any file that is not a list file: the source decides whether it reads);
- a ROS bag (a .mcap / .db3 / .bag file or a rosbag2 folder: pipeline.io.bag_source.is_bag);
- a frame folder (a folder of image files and nothing to expand: one input);
- a dataset folder (a folder holding videos, bags or subfolders): its videos (by suffix), bags
  and subfolders, expanded in name order, recursively; other files (annotations, odometry CSVs,
  tracks) are passed over;
- a list file (.txt or .list): one INPUT a line, relative to the list file's folder; blank lines
  and lines starting with '#' are skipped.

Every input is named by its stem (`clip.mp4` -> `clip`): the outputs are `<name>.tracks.jsonl`
and so on, the name the annotation panel looks a video's tracks up by. Two inputs with one name,
an INPUT that does not exist and a folder with nothing to track are InputErrors before any work
starts (a typo is caught before a night's run, not after).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.bag_source import BAG_SUFFIXES, is_bag
from panotrack.pipeline.io.sources import IMAGE_SUFFIXES

VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mpg", ".mpeg")
LIST_SUFFIXES = (".txt", ".list")


@dataclass(frozen=True)
class BatchInput:
    path: Path  # absolute
    name: str  # the stem: outputs are <name>.tracks.jsonl, ...
    kind: str  # "video" | "folder" | "bag"

    def to_json(self) -> dict:
        return {"name": self.name, "path": str(self.path), "kind": self.kind}


def input_name(path: Path) -> str:
    """`clip.mp4` -> `clip`; a folder keeps its whole name (`run.2024` stays `run.2024`)."""
    return path.name if path.is_dir() else path.stem


def expand_inputs(items: list[str]) -> list[BatchInput]:
    """Every INPUT expanded (module docstring), in order, each path once."""
    out: list[BatchInput] = []
    seen: set[Path] = set()
    for item in items:
        for inp in _expand(Path(item).expanduser(), f"input {item}", depth=0):
            if inp.path not in seen:
                seen.add(inp.path)
                out.append(inp)
    if not out:
        raise InputError("batch: no inputs given")
    by_name: dict[str, BatchInput] = {}
    for inp in out:
        other = by_name.setdefault(inp.name, inp)
        if other is not inp:
            raise InputError(f"inputs {other.path} and {inp.path} share the name {inp.name!r} (their outputs would "
                             "collide): rename one, or batch them into different --out folders")
    return out


def _expand(p: Path, what: str, depth: int) -> list[BatchInput]:
    if depth > 8:
        raise InputError(f"{what}: folders or list files nested more than 8 deep (a loop of links?)")
    if not p.exists():
        raise InputError(f"{what}: {p} not found")
    p = p.resolve()
    if _is_bag(p):
        return [BatchInput(p, input_name(p), "bag")]
    if p.is_file():
        if p.suffix.lower() in LIST_SUFFIXES:
            return _from_list(p, depth)
        return [BatchInput(p, p.stem, "video")]
    if not p.is_dir():
        raise InputError(f"{what}: {p} is neither a file nor a folder")
    try:
        entries = sorted(e for e in p.iterdir() if not e.name.startswith("."))
    except OSError as exc:
        raise InputError(f"{what}: folder {p} cannot be read ({exc.strerror})") from None
    members = [e for e in entries if _is_member(e)]
    if members:
        return [inp for e in members for inp in _expand(e, f"{what}: {e.name}", depth + 1)]
    if any(e.is_file() and e.suffix.lower() in IMAGE_SUFFIXES for e in entries):
        return [BatchInput(p, p.name, "folder")]
    raise InputError(f"{what}: folder {p} holds no videos ({', '.join(VIDEO_SUFFIXES)}), ROS bags, frame images "
                     "or subfolders of them")


def _is_bag(p: Path) -> bool:
    """A bag file, or a rosbag2 folder: one with metadata.yaml, or whose only entries are its own
    storage files (`<folder>_0.mcap`, ...; a recording cut short before its metadata). A folder
    with other .mcap files among videos or subfolders is a dataset folder."""
    if not p.is_dir():
        return is_bag(p)
    if (p / "metadata.yaml").is_file():
        return True
    entries = [e for e in p.iterdir() if not e.name.startswith(".")]
    return bool(entries) and all(e.is_file() and e.suffix.lower() in (".mcap", ".db3") and e.stem.startswith(f"{p.name}_")
                                 for e in entries)


def _is_member(e: Path) -> bool:
    """What a dataset folder's listing contributes: videos, bags, subfolders with something in them."""
    if e.is_file():
        return e.suffix.lower() in VIDEO_SUFFIXES or e.suffix.lower() in BAG_SUFFIXES
    if e.is_dir():
        if _is_bag(e):
            return True
        try:
            return any(not c.name.startswith(".") and (c.is_dir() or c.suffix.lower() in (*VIDEO_SUFFIXES, *BAG_SUFFIXES, *IMAGE_SUFFIXES))
                       for c in e.iterdir())
        except OSError:
            return True  # expanding it says what is wrong
    return False


def _from_list(path: Path, depth: int) -> list[BatchInput]:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"list file {path} cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    out = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        entry = Path(line).expanduser()
        out += _expand(entry if entry.is_absolute() else path.parent / entry, f"{path}: line {n}", depth + 1)
    return out
