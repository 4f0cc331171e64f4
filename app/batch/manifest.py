"""Per-input records of a batch output folder: what is done, for resuming.

    DIR/<name>.tracks.jsonl     the tracks (DESIGN.md contract), written atomically
    DIR/<name>.summary.json     the track summary (`panotrack track --json`'s fields)
    DIR/<name>.batch.json       this record, written LAST, after every output of the input

A record holds the input's stamp (size in bytes and modification time in ns: a file's own, a
folder's total size and newest mtime over its files), the settings' fingerprint
(settings.BatchSettings.fingerprint) and the output files. An input is done when its record
reads, its stamp and fingerprint match, and every output it names exists. An input is started by
deleting its record, so a run killed while an input's outputs are being replaced never leaves a
record that vouches for a mix of old and new files.

    DIR/<name>.rosbag2/         with --out-bags: the ROS 2 bag `track --out-bag` writes

Temp files: every output goes through pipeline/io/atomic.py or the bag writer, whose temp names
are hidden (`.<stem>.partial-<pid>-<random><suffix>`, `.<name>.<random>.tmp`, `.<name>.rosbag2.<random>.partial/`);
`remove_partials` deletes those a killed run left behind.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from panotrack.pipeline.io.atomic import atomic_write_json

RECORD_SUFFIX = ".batch.json"


def tracks_name(name: str) -> str:
    return f"{name}.tracks.jsonl"


def summary_name(name: str) -> str:
    return f"{name}.summary.json"


def score_name(name: str) -> str:
    return f"{name}.score.json"


def bag_name(name: str) -> str:
    """The `--out-bags` output: a rosbag2 folder (MCAP), as `track --out-bag` writes it."""
    return f"{name}.rosbag2"


def record_path(out: Path, name: str) -> Path:
    return out / f"{name}{RECORD_SUFFIX}"


@dataclass(frozen=True)
class InputStamp:
    size: int
    mtime_ns: int

    @classmethod
    def of(cls, path: Path) -> "InputStamp":
        if path.is_dir():
            size, newest = 0, path.stat().st_mtime_ns
            for root, _dirs, files in os.walk(path):
                for f in files:
                    st = Path(root, f).stat()
                    size += st.st_size
                    newest = max(newest, st.st_mtime_ns)
            return cls(size, newest)
        st = path.stat()
        return cls(st.st_size, st.st_mtime_ns)


@dataclass
class Record:
    name: str
    input: str
    kind: str
    stamp: InputStamp
    fingerprint: str
    outputs: list[str]  # file names in DIR
    frames: int
    seconds: float  # wall time of the input's task (open, track, write)
    settings: dict = field(default_factory=dict)  # for a reader: what the fingerprint covers
    finished: str = ""  # UTC, ISO 8601

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> "Record":
        d = dict(d)
        d["stamp"] = InputStamp(**d["stamp"])
        return cls(**d)


def write_record(out: Path, record: Record) -> Path:
    record.finished = record.finished or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    return atomic_write_json(record_path(out, record.name), record.to_json())


def read_record(out: Path, name: str) -> Record | None:
    """The input's record, or None when there is none or it does not read (then it is not done)."""
    try:
        return Record.from_json(json.loads(record_path(out, name).read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError, KeyError):
        return None


def done_record(out: Path, name: str, stamp: InputStamp, fingerprint: str) -> Record | None:
    """The record when the input is done with these settings (module docstring), else None."""
    rec = read_record(out, name)
    if rec is None or rec.stamp != stamp or rec.fingerprint != fingerprint:
        return None
    if not all((out / f).exists() for f in rec.outputs):
        return None
    return rec


def forget(out: Path, name: str) -> None:
    """Before an input is (re)done: its record goes first."""
    try:
        record_path(out, name).unlink()
    except FileNotFoundError:
        pass


def remove_partials(out: Path, names) -> list[Path]:
    """Delete the temp files a killed run left for these inputs' outputs -> what was deleted."""
    gone = []
    if not out.is_dir():
        return gone
    prefixes = []
    for name in names:
        prefixes.append((f".{bag_name(name)}.", ".partial"))  # bag_writer's temp folder
        for f in (tracks_name(name), summary_name(name), score_name(name), f"{name}{RECORD_SUFFIX}"):
            stem, suffix = f.rsplit(".", 1)
            prefixes.append((f".{stem}.partial.{suffix}", None))  # AtomicOutput (before unique names)
            prefixes.append((f".{stem}.partial-", f".{suffix}"))  # AtomicOutput: .STEM.partial-<pid>-<random>.SUFFIX
            prefixes.append((f".{f}.", ".tmp"))  # atomic_write_bytes' mkstemp
    for p in out.iterdir():
        if not p.name.startswith("."):
            continue
        for head, tail in prefixes:
            if (tail is None and p.name == head) or (tail is not None and p.name.startswith(head) and p.name.endswith(tail)):
                try:
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
                    gone.append(p)
                except OSError:
                    pass
                break
    return gone
