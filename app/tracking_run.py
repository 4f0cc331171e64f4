"""One tracking run of an opened input into its files, the same for `track` and `batch`:

    source -> run_video(pipeline) -> per result: tracks JSONL line, robot outputs (bag, rosbridge),
    RunTally, the caller's progress callback

The output bag is finished (and renamed) before the tracks file; on any failure the bag is aborted
and the tracks file is never renamed into place (TracksWriter is atomic), so a failed run leaves
no half-written output. A source that yields no frame at all is an InputError naming it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.tracks_jsonl import PREFETCH_FRAMES, LoopClock, RunTally, TracksWriter, run_video
from panotrack.pipeline.types import FrameResult

from .robot_io import ImageKeeper, RobotOutputs


@dataclass
class RunResult:
    frames: int
    tally: RunTally
    wall_s: float  # decode to written tracks
    clock: LoopClock = field(default_factory=LoopClock)  # where the loop's time went

    @property
    def fps(self) -> float:
        return round(self.frames / self.wall_s, 2) if self.wall_s > 0 else 0.0


def track_to_files(pipe, source, outputs: RobotOutputs, tracks_path: str | Path, *, with_detections: bool = False,
                   max_frames: int | None = None, prefetch: int = PREFETCH_FRAMES,
                   on_result: Callable[[FrameResult], None] | None = None, name: str | None = None) -> RunResult:
    """Run `pipe` over the opened `source` (module docstring). `outputs` is closed here either way;
    the caller closes the source."""
    tally = RunTally()
    frames = ImageKeeper(source, outputs.wants_images)
    clock = LoopClock()
    t0 = time.perf_counter()
    ok = False
    try:
        with TracksWriter(tracks_path, with_detections=with_detections) as out:
            def on_frame(res: FrameResult) -> None:
                out.write(res)
                outputs.send(res, frames.pop(res.frame))
                tally.add(res)
                if on_result is not None:
                    on_result(res)

            n = run_video(pipe, frames, on_frame, max_frames=max_frames, prefetch=prefetch, clock=clock)
            if n == 0:
                raise InputError(f"{name if name is not None else tracks_path}: no frame could be read")
            outputs.close()  # the bag is finished (and renamed) before the tracks file
            ok = True
    finally:
        outputs.close(ok)
    return RunResult(n, tally, time.perf_counter() - t0, clock)
