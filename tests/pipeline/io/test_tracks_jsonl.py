"""pipeline/io/tracks_jsonl.py: the one writer, the one reader and the loop of the tracks JSONL contract."""
import json

import numpy as np
import pytest

from panotrack.pipeline.io.sources import Frame
from panotrack.pipeline.io.tracks_jsonl import TracksWriter, read_tracks, run_video, tracks_text
from panotrack.pipeline.types import FrameResult, TrackOutput


def result(frame: int) -> FrameResult:
    kp = np.tile([100.0 + frame, 50.0, 0.9], (17, 1))
    track = TrackOutput(id=3, confirmed=True, is_target=True, x=2.0 + frame, y=-0.5, height=1.4, vx=0.1, vy=0.0,
                        neck=(101.0, 40.0), ankle=(100.0, 90.0), box=(90.0, 30.0, 110.0, 95.0), keypoints=kp,
                        extra={"age": frame})
    return FrameResult(frame=frame, t=frame / 10, image_size=(640, 320), strategy="roi", target_id=3, tracks=[track],
                       timing_ms={"total": 12.5}, extra={"bootstrap": False})


class Counter:
    """A stand-in pipeline: frame i's result says i."""

    def __init__(self):
        self.seen = []

    def process(self, image, index, t):
        self.seen.append(index)
        return result(index)


def frames(n):
    return (Frame(i, i / 10, np.zeros((320, 640, 3), np.uint8)) for i in range(n))


def test_written_lines_are_the_contract_and_read_back_as_the_same_values(tmp_path):
    path = tmp_path / "out" / "clip.tracks.jsonl"
    with TracksWriter(path) as out:
        n = run_video(Counter(), frames(4), out.write)
    assert n == 4 and out.frames == 4
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [x["frame"] for x in lines] == [0, 1, 2, 3]
    assert lines[2]["tracks"][0] == result(2).to_json()["tracks"][0]
    assert {"frame", "t", "image_size", "strategy", "target_id", "tracks", "timing_ms", "bootstrap"} <= set(lines[0])
    assert path.read_text() == tracks_text(result(i) for i in range(4))
    log = read_tracks(path, keypoints=True)
    assert sorted(log.frames) == [0, 1, 2, 3] and log.image_size == (640, 320) and log.strategy == "roi"
    back = log.frames[2].tracks[0]
    assert (back.id, back.is_target, back.x, back.neck, back.box) == (3, True, 4.0, (101.0, 40.0), (90.0, 30.0, 110.0, 95.0))
    assert back.keypoints.shape == (17, 3) and back.keypoints[0, 0] == 102.0
    assert read_tracks(path).frames[2].tracks[0].keypoints is None  # scoring reads no keypoints


def test_a_run_that_fails_leaves_the_earlier_file_and_no_temp_file(tmp_path):
    path = tmp_path / "clip.tracks.jsonl"
    path.write_text("earlier run\n")

    def fail_at_2(r):
        out.write(r)
        if r.frame == 2:
            raise RuntimeError("stage failed")

    with pytest.raises(RuntimeError):
        with TracksWriter(path) as out:
            run_video(Counter(), frames(5), fail_at_2)
    assert path.read_text() == "earlier run\n"
    assert [p.name for p in tmp_path.iterdir()] == ["clip.tracks.jsonl"]


def test_run_video_stops_after_max_frames():
    pipe = Counter()
    assert run_video(pipe, frames(10), max_frames=3) == 3 and pipe.seen == [0, 1, 2]


def test_the_model_share_is_model_time_over_wall_time():
    from panotrack.pipeline.io.tracks_jsonl import RunTally

    tally = RunTally(timings={"detect_inference": [10.0, 20.0], "total": [12.0, 25.0]})
    # 2 frames in 60 ms of wall time, 30 ms of them in the model: half of the time is not the model
    assert tally.model_share(60.0) == {"model_ms_per_frame": 15.0, "wall_ms_per_frame": 30.0, "non_model_share": 0.5}
    assert RunTally().model_share(60.0) == {}  # no model ran (nothing to share)


def test_stage_breakdown_splits_the_wall_time_into_parts_that_add_up():
    from types import SimpleNamespace

    from panotrack.pipeline.io.tracks_jsonl import LoopClock, RunTally

    tally = RunTally()
    for inference in (10.0, 14.0):  # ms; the rest of each frame the same
        tally.add(SimpleNamespace(target_id=None, tracks=[], timing_ms={
            "detect_inference": inference, "detect": inference + 2.0, "egomotion": 1.0, "track": 0.5, "reid": 0.25,
            "total": inference + 4.0}))
    clock = LoopClock(read=0.002, process=0.032, emit=0.001, decode=0.005)  # seconds, both frames
    parts = tally.stage_breakdown(clock, wall_ms=40.0)
    assert parts == {"model": 12.0, "detection_other": 2.0, "egomotion": 1.0, "tracker": 0.5, "reid": 0.25,
                     "pipeline_other": 0.25, "read_wait": 1.0, "emit": 0.5, "loop_other": 2.5, "wall": 20.0,
                     "decode": 2.5}
    assert sum(v for k, v in parts.items() if k not in ("wall", "decode")) == pytest.approx(parts["wall"])
    assert RunTally().stage_breakdown(clock, 40.0) == {}
