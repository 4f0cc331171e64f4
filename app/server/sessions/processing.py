"""The per-frame processor of a session: pipeline.runner.TrackingPipeline, re-configurable live.

Run-time parameters are names of fields in pipeline/config.py (`score_threshold`,
`tile_overlap_px`, `gate_px`, ... or `section.field` when a name is in two sections; see
`pipeline.config.apply_params`). `SessionPipeline.configure` hands a change to
`TrackingPipeline.reconfigure`, which applies it between frames without losing the tracks.
"""
from __future__ import annotations

from panotrack.pipeline.config import PanotrackConfig, apply_params
from panotrack.pipeline.errors import PanotrackError
from panotrack.pipeline.types import FrameResult

from panotrack.app.server.settings import Settings


class SessionPipeline:
    """TrackingPipeline under the session's protocol (`configure`, `process`, `hand_over`,
    `snapshot` / `restore`), with the analysed regions in each result's `extra` (the page draws
    them; tracks JSONL carries them as `regions`)."""

    def __init__(self, strategy: str, params: dict, model_path: str | None = None, odometry=None):
        from panotrack.pipeline.runner import TrackingPipeline

        self.pipeline = TrackingPipeline(config=apply_params(PanotrackConfig(), params), strategy_name=strategy,
                                         model_path=model_path, odometry=odometry)

    @property
    def config(self) -> PanotrackConfig:
        return self.pipeline.config

    def configure(self, strategy: str | None = None, **params) -> None:
        self.pipeline.reconfigure(strategy, **params)

    def hand_over(self, track_id: int | None) -> None:
        self.pipeline.hand_over(track_id)

    def snapshot(self):
        return self.pipeline.snapshot()

    def restore(self, snap) -> None:
        self.pipeline.restore(snap)

    def process(self, frame, index: int, t: float) -> FrameResult:
        r = self.pipeline.process(frame, index, t)
        r.extra["regions"] = [[round(float(v), 1) for v in box] for box in r.regions]
        return r


def pipeline_factory(settings: Settings):
    """(strategy, params, odometry=None) -> SessionPipeline; a missing model is a ModelError on the
    session. odometry: a ROS bag's own (source_open.OpenedSource.odometry)."""

    def make(strategy: str, params: dict, odometry=None):
        # the server's backend and precision unless the session asks for others
        params = {"detector.backend": settings.backend, "precision": settings.precision, **(params or {})}
        try:
            return SessionPipeline(strategy, params, settings.model_path, odometry)
        except ImportError as exc:
            raise PanotrackError(f"the tracking pipeline is not available ({exc})") from exc

    return make
