"""Frames from a ROS bag: rosbag2 (a directory, a `.mcap` or a `.db3` file) or ROS 1 (`.bag`).

Read with rosbags' AnyReader; the same interface as the video and folder sources
(`pipeline/sources.py`): iterate `Frame(index, t, image)` with image H x W x 3 BGR uint8.

- index: the message's position on the image topic, in the bag's (receive-time) order, the
  order `ros2 bag play` replays it. Annotation files for a bag key frames by it; a message that
  does not decode keeps its index (skipped, counted in `skipped`).
- t: seconds of the message's header stamp after `clock.origin_ns` (the first image's stamp).
  Stamps are passed on as they are (the tracker skips a frame whose time goes back and
  re-initialises after a long gap); gaps (more than GAP_FACTOR nominal periods), repeated and
  backwards stamps are counted in `stamp_stats`. A topic whose first stamp is zero (a driver
  that never fills the header) is timed by the bag's receive time instead, said in
  `describe()`; a later zero stamp is replaced by its receive time shifted onto the header
  clock (counted as `zero_stamps`).
- The image topic: the one named, else the single image topic whose frames are 2:1, else the
  only image topic; otherwise InputError listing every image topic with type, size and count.

Images: sensor_msgs/msg/CompressedImage (anything OpenCV decodes: JPEG, PNG) and
sensor_msgs/msg/Image in RAW_ENCODINGS, with row padding (`step`) honoured. rosbags-image is
not used: it ignores `step` and asserts on undecodable data, and the five encodings are a
reshape and a cvtColor.
"""
from __future__ import annotations

import bisect
import os
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from ..errors import InputError
from .sources import Frame, FrameSource

IMAGE_TYPES = ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image")
# encoding -> (channels, conversion to BGR or None)
RAW_ENCODINGS = {
    "bgr8": (3, None),
    "rgb8": (3, cv2.COLOR_RGB2BGR),
    "mono8": (1, cv2.COLOR_GRAY2BGR),
    "bgra8": (4, cv2.COLOR_BGRA2BGR),
    "rgba8": (4, cv2.COLOR_RGBA2BGR),
}
BAG_SUFFIXES = (".mcap", ".db3", ".bag")
# First bytes of each storage format: tells "not a bag" from "a damaged bag".
MAGIC = {".mcap": b"\x89MCAP0\r\n", ".db3": b"SQLite format 3\x00", ".bag": b"#ROSBAG V2.0\n"}
PANORAMA_ASPECT = 2.0
ASPECT_TOLERANCE = 0.01
PROBE_MESSAGES = 20  # stamps read at open to estimate the frame rate
GAP_FACTOR = 2.5  # a step longer than this many nominal periods counts as a gap
REPAIR_HINT = "a recording cut short can be repaired with `ros2 bag reindex` (rosbag2) or `rosbag reindex` (ROS 1)"


class ImageDecodeError(ValueError):
    """One image message that does not give a picture (the reason is the message)."""


def is_bag(path: str | os.PathLike) -> bool:
    """True for a path the bag source should open: a .mcap/.db3/.bag file or a rosbag2 folder
    (metadata.yaml, or no metadata but .mcap/.db3 files)."""
    p = Path(path).expanduser()
    if p.is_dir():
        return (p / "metadata.yaml").is_file() or any(_storage_files(p))
    return p.suffix.lower() in BAG_SUFFIXES


def _storage_files(folder: Path) -> list[Path]:
    return sorted(f for f in folder.iterdir() if f.suffix.lower() in (".mcap", ".db3") and f.is_file())


def _reader_path(p: Path) -> Path:
    """The path rosbags opens: a rosbag2 folder needs metadata.yaml; without it, its one storage file."""
    if not p.is_dir() or (p / "metadata.yaml").is_file():
        return p
    files = _storage_files(p)
    if len(files) != 1:
        names = ", ".join(f.name for f in files) or "none"
        raise InputError(f"bag folder {p} has no metadata.yaml and {len(files)} storage files ({names}): open one of them")
    return files[0]


def _check_magic(files: list[Path], shown: Path) -> None:
    for f in files:
        want = MAGIC.get(f.suffix.lower())
        try:
            with f.open("rb") as fh:
                head = fh.read(len(want or b""))
        except OSError as exc:
            raise InputError(f"{shown}: cannot read {f.name} ({exc.strerror})") from None
        if want is not None and head != want:
            kind = {".mcap": "an MCAP", ".db3": "an SQLite", ".bag": "a ROS 1 bag"}[f.suffix.lower()]
            raise InputError(f"{shown} is not a ROS bag: {f.name} does not start like {kind} file")


def open_bag_reader(path: str | os.PathLike) -> AnyReader:
    """An opened AnyReader over the bag at path; InputError (one line) for every way it fails.

    Bags without embedded message definitions (rosbag2 sqlite3 from Humble and older) are read
    with the ROS 2 Humble type store."""
    shown = Path(path).expanduser()
    if not shown.exists():
        raise InputError(f"bag {shown} not found")
    p = _reader_path(shown)
    if not p.is_dir() and p.suffix.lower() not in BAG_SUFFIXES:
        raise InputError(f"{shown} is not a ROS bag (expected a rosbag2 folder, .mcap, .db3 or .bag)")
    if not p.is_dir():
        if p.stat().st_size == 0:
            raise InputError(f"bag {shown} is an empty file")
        _check_magic([p], shown)
    reader = AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    try:
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:
        if p.is_dir():
            _check_magic(_storage_files(p), shown)
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"bag {shown} is truncated or damaged ({reason}); {REPAIR_HINT}") from None
    return reader


def decode_image(msg) -> np.ndarray:
    """A deserialised CompressedImage or Image -> H x W x 3 BGR uint8 (a new, writable array)."""
    data = np.frombuffer(msg.data, np.uint8)
    if hasattr(msg, "format"):
        img = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
        if img is None:
            raise ImageDecodeError(f"compressed data ({msg.format or 'no format'}, {data.size} bytes) does not decode")
        return img
    enc = str(msg.encoding).lower()
    if enc not in RAW_ENCODINGS:
        raise ImageDecodeError(f"encoding {msg.encoding!r} is not supported ({', '.join(RAW_ENCODINGS)})")
    ch, code = RAW_ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0 or step < w * ch or data.size < step * h:
        raise ImageDecodeError(f"{w}x{h} {enc} with step {step} needs {step * h} bytes, has {data.size}")
    rows = data[: step * h].reshape(h, step)[:, : w * ch]
    img = rows.reshape(h, w, ch) if ch > 1 else rows
    return img.copy() if code is None else cv2.cvtColor(img, code)


@dataclass(frozen=True)
class BagClock:
    """How a bag's times become frame times: t = (stamp_ns - origin_ns) / 1e9, with stamp the
    header stamp (`use_receive_time` False) or the bag's receive time."""

    origin_ns: int
    use_receive_time: bool = False

    def seconds(self, stamp_ns: int) -> float:
        return (stamp_ns - self.origin_ns) / 1e9

    def stamp_ns(self, t: float) -> int:
        """The inverse, exact for stamps within days of the origin (float64 keeps 1e-16 relative)."""
        return self.origin_ns + round(t * 1e9)


def header_stamp_ns(msg) -> int:
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


@dataclass(frozen=True)
class ImageTopic:
    name: str
    msgtype: str
    count: int
    size: tuple[int, int] | None  # (W, H) of its first decodable frame, None when none decodes

    def describe(self) -> str:
        size = "no decodable frame" if self.size is None else f"{self.size[0]}x{self.size[1]}"
        return f"{self.name} ({self.msgtype}, {size}, {self.count} messages)"


@dataclass
class StampStats:
    """Irregular header stamps among consecutive messages read (reset by seek)."""

    gaps: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    zero_stamps: int = 0
    largest_gap_s: float = 0.0
    _prev_ns: int | None = field(default=None, repr=False)

    def add(self, stamp_ns: int, period_s: float | None) -> None:
        if self._prev_ns is not None:
            dt = (stamp_ns - self._prev_ns) / 1e9
            if dt == 0:
                self.duplicates += 1
            elif dt < 0:
                self.out_of_order += 1
            elif period_s and dt > GAP_FACTOR * period_s:
                self.gaps += 1
                self.largest_gap_s = max(self.largest_gap_s, dt)
        self._prev_ns = stamp_ns

    def to_json(self) -> dict:
        return {"gaps": self.gaps, "duplicates": self.duplicates, "out_of_order": self.out_of_order,
                "zero_stamps": self.zero_stamps, "largest_gap_s": round(self.largest_gap_s, 4)}


class BagSource(FrameSource):
    """The frames of one image topic of a bag (module docstring: index, t, topic choice)."""

    kind = "bag"

    def __init__(self, path: str | os.PathLike, image_topic: str | None = None):
        super().__init__(Path(path).expanduser())
        self.reader = open_bag_reader(self.path)
        try:
            self._setup(image_topic)
        except BaseException:
            self.reader.close()
            raise

    # -- opening --------------------------------------------------------------------------------
    def _setup(self, image_topic: str | None) -> None:
        self.storage = _storage_name(self.reader)
        self.topics = self._image_topics()
        topic = self._choose(image_topic)
        self.topic = topic
        self.connections = [c for c in self.reader.connections if c.topic == topic.name]
        self.frame_count = topic.count
        self._log_ns: list[int] = []  # receive time of each message index seen so far
        self._probe()
        self.stamp_stats = StampStats()
        self.last_decode_error: str | None = None
        self._yielded = 0
        self._offset_ns = 0  # header - receive time of the last good stamp (for zero stamps)
        self._gen = None
        self._next = 0
        self.seek(0)

    def _image_topics(self) -> list[ImageTopic]:
        found = []
        for name, info in sorted(self.reader.topics.items()):
            if info.msgtype in IMAGE_TYPES:
                conns = [c for c in self.reader.connections if c.topic == name]
                found.append(ImageTopic(name, info.msgtype, int(info.msgcount), self._first_size(conns)))
        return found

    def _first_size(self, conns) -> tuple[int, int] | None:
        for conn, _, raw in self._messages(conns):
            try:
                img = decode_image(self.reader.deserialize(raw, conn.msgtype))
            except (ImageDecodeError, AnyReaderError, ValueError):
                continue
            return (img.shape[1], img.shape[0])
        return None

    def _choose(self, wanted: str | None) -> ImageTopic:
        listing = "; ".join(t.describe() for t in self.topics)
        if wanted is not None:
            match = [t for t in self.topics if t.name == wanted]
            if not match:
                other = self.reader.topics.get(wanted)
                why = "not in the bag" if other is None else f"a {other.msgtype} topic, not an image"
                raise InputError(f"bag {self.path}: image topic {wanted} is {why} (image topics: {listing or 'none'})")
            topic = match[0]
        elif not self.topics:
            have = ", ".join(f"{n} ({i.msgtype})" for n, i in sorted(self.reader.topics.items())) or "no topics"
            raise InputError(f"bag {self.path} has no image topic ({' or '.join(IMAGE_TYPES)}); it has {have}")
        else:
            panoramas = [t for t in self.topics if t.size and abs(t.size[0] / t.size[1] - PANORAMA_ASPECT) <= ASPECT_TOLERANCE * PANORAMA_ASPECT]
            if len(panoramas) == 1:
                topic = panoramas[0]
            elif len(self.topics) == 1:
                topic = self.topics[0]
            else:
                raise InputError(f"bag {self.path} has {len(self.topics)} image topics; choose one with --image-topic: {listing}")
        if topic.size is None:
            raise InputError(f"bag {self.path}: none of the {topic.count} messages on {topic.name} decodes as an image")
        return topic

    def _probe(self) -> None:
        """Fix the clock and the nominal rate from the first messages' stamps."""
        stamps, first_header = [], None
        for conn, log_ns, raw in self._messages(self.connections):
            self._log_ns.append(log_ns)
            try:
                msg = self.reader.deserialize(raw, conn.msgtype)
            except AnyReaderError:
                continue
            header = header_stamp_ns(msg)
            if first_header is None:
                first_header = header
                self.clock = BagClock(log_ns, use_receive_time=True) if header == 0 else BagClock(header)
            stamps.append(log_ns if self.clock.use_receive_time else header)
            if len(stamps) >= PROBE_MESSAGES:
                break
        if first_header is None:
            raise InputError(f"bag {self.path}: no message on {self.topic.name} deserialises as {self.topic.msgtype}")
        steps = [(b - a) / 1e9 for a, b in zip(stamps, stamps[1:]) if b > a]
        self.period_s = statistics.median(steps) if steps else None
        self.fps = round(1.0 / self.period_s, 3) if self.period_s else None

    # -- reading --------------------------------------------------------------------------------
    def _messages(self, conns, start: int | None = None):
        """reader.messages with the reader's failures mid-file turned into InputError."""
        gen = self.reader.messages(conns, start=start)
        while True:
            try:
                item = next(gen)
            except StopIteration:
                return
            except (AnyReaderError, OSError, ValueError, KeyError, IndexError) as exc:
                raise InputError(f"bag {self.path} is damaged after message {len(self._log_ns)} of its image topic "
                                 f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__}); {REPAIR_HINT}") from None
            yield item

    def _stamp(self, msg, log_ns: int) -> int:
        if self.clock.use_receive_time:
            return log_ns
        header = header_stamp_ns(msg)
        if header == 0:
            self.stamp_stats.zero_stamps += 1
            return log_ns + self._offset_ns
        self._offset_ns = header - log_ns
        return header

    def __next__(self) -> Frame:
        for conn, log_ns, raw in self._gen:
            i = self._next
            self._next += 1
            if i == len(self._log_ns):
                self._log_ns.append(log_ns)
            try:
                msg = self.reader.deserialize(raw, conn.msgtype)
                stamp = self._stamp(msg, log_ns)
                self.stamp_stats.add(stamp, self.period_s)
                img = decode_image(msg)
            except (ImageDecodeError, AnyReaderError, ValueError) as exc:
                self.skipped += 1
                self.last_decode_error = f"message {i}: {exc}"
                continue
            self._yielded += 1
            return Frame(i, self.clock.seconds(stamp), img)
        raise StopIteration

    def seek(self, index: int) -> None:
        """Continue from message `index` of the image topic (0-based); past the end: exhausted."""
        index = max(0, min(int(index), self.frame_count))
        while len(self._log_ns) <= index < self.frame_count:
            if not self._scan_further():
                index = len(self._log_ns)
                break
        self._next = index
        self.stamp_stats._prev_ns = None
        if index >= len(self._log_ns):
            self._gen = iter(())
            return
        start = self._log_ns[index]
        # messages sharing this receive time that come before `index`
        rank = index - bisect.bisect_left(self._log_ns, start)
        self._gen = self._messages(self.connections, start=start)
        for _ in range(rank):
            next(self._gen, None)

    def _scan_further(self) -> bool:
        """Learn the receive times of all the remaining messages without decoding them (one pass,
        so later seeks cost nothing); False when there were none."""
        known = len(self._log_ns)
        start = self._log_ns[-1] if known else None
        rank = known - bisect.bisect_left(self._log_ns, start) if known else 0
        added = False
        for k, (_, log_ns, _) in enumerate(self._messages(self.connections, start=start)):
            if k < rank:
                continue
            self._log_ns.append(log_ns)
            added = True
        return added

    def stamp_ns(self, t: float) -> int:
        """The bag stamp (ns) of a frame time t from this source."""
        return self.clock.stamp_ns(t)

    def close(self) -> None:
        if self.reader is not None:
            self.reader.close()
            self.reader = None

    def describe(self) -> dict:
        return {
            **super().describe(),
            "storage": self.storage,
            "image_topic": self.topic.name,
            "image_type": self.topic.msgtype,
            "image_size": list(self.topic.size),
            "fps_estimated": True,
            "clock": "receive time (the image headers carry no stamp)" if self.clock.use_receive_time else "header stamps",
            "time_origin_ns": self.clock.origin_ns,
            "stamps": self.stamp_stats.to_json(),
            "last_decode_error": self.last_decode_error,
        }


def _storage_name(reader: AnyReader) -> str:
    if not reader.is2:
        return "rosbag1"
    path = reader.paths[0]
    if path.is_dir():
        files = _storage_files(path)
        return files[0].suffix.lstrip(".").replace("db3", "sqlite3") if files else "rosbag2"
    return path.suffix.lstrip(".").replace("db3", "sqlite3")
