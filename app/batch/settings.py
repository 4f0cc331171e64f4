"""The settings of a batch run that decide its outputs, and their fingerprint.

A finished input is redone only when its fingerprint changes: the strategy, the frame limit, the
tracker's choices, the full pipeline configuration, the model file (size and modification
time) and panotrack's version. How the work is spread (workers, inference threads, pool or Ray)
is left out: it changes how fast the tracks come, not what they are.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

from panotrack.pipeline.config import PanotrackConfig


def panotrack_version() -> str:
    try:
        return metadata.version("panotrack")
    except metadata.PackageNotFoundError:  # run from a checkout that is not installed
        return "0+unknown"


@dataclass(frozen=True)
class BatchSettings:
    strategy: str = "roi"
    model: str | None = None  # None: $PANOTRACK_MODEL, else the cache
    max_frames: int | None = None
    association: str | None = None
    target_rule: str | None = None
    egomotion: str | None = None
    detections: bool = False
    out_bags: bool = False  # also <name>.rosbag2/ per input (the `track --out-bag` output)
    bag_images: bool = False  # with out_bags: /panotrack/image too
    # ROS bag inputs (docs/robot.md): None / defaults = chosen from each bag
    image_topic: str | None = None
    odom_topic: str | None = None
    odom_frame: str = "odom"
    base_frame: str = "base_link"

    def config(self, threads: int = 0) -> PanotrackConfig:
        """The pipeline configuration, with `threads` onnxruntime intra-op threads (0 = all cores)."""
        c = PanotrackConfig()
        if self.association:
            c = replace(c, tracker=replace(c.tracker, association=self.association))
        if self.target_rule:
            c = replace(c, target=replace(c.target, rule=self.target_rule))
        return replace(c, detector=replace(c.detector, threads=threads))

    def to_json(self) -> dict:
        return dataclasses.asdict(self)

    def fingerprint(self, model_path: Path) -> str:
        """sha256 (16 hex digits) of everything that decides the outputs (module docstring)."""
        config = dataclasses.asdict(self.config())
        for speed_only in ("threads", "thread_spinning"):
            config["detector"].pop(speed_only, None)
        st = model_path.stat()
        doc = {"settings": self.to_json() | {"model": None}, "config": config, "version": panotrack_version(),
               "model": {"name": model_path.name, "size": st.st_size, "mtime_ns": st.st_mtime_ns}}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]
