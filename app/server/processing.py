"""The per-frame processor of a session: pipeline.runner.TrackingPipeline, re-configurable live.

Run-time parameters are names of fields in pipeline/config.py (`score_threshold`,
`tile_overlap_px`, `gate_px`, ... or `section.field` when a name is in two sections);
`apply_params` puts them into a PanotrackConfig with dataclasses.replace, refusing unknown
names and wrong types with a one-line error. `SessionPipeline.configure` applies a change
between frames without losing the tracker's state: a new strategy object (and, when detector
values change, a new estimator), new config objects for the tracker and target stages.
"""
from __future__ import annotations

import dataclasses

from pipeline.config import PanotrackConfig
from pipeline.errors import InputError, PanotrackError
from pipeline.types import FrameResult

from .settings import Settings

FROZEN_SECTIONS = ("camera",)  # the camera model cannot change under a running tracker


def _sections(config: PanotrackConfig) -> list[str]:
    return [f.name for f in dataclasses.fields(config) if dataclasses.is_dataclass(getattr(config, f.name))]


def tunable_params(config: PanotrackConfig | None = None) -> dict[str, tuple[str, str]]:
    """accepted name -> (section, field) for every scalar config field a session may change."""
    cfg = config or PanotrackConfig()
    out: dict[str, tuple[str, str]] = {}
    seen: dict[str, int] = {}
    for sec in _sections(cfg):
        if sec in FROZEN_SECTIONS:
            continue
        for f in dataclasses.fields(getattr(cfg, sec)):
            if isinstance(getattr(getattr(cfg, sec), f.name), (int, float, str, bool)):
                out[f"{sec}.{f.name}"] = (sec, f.name)
                seen[f.name] = seen.get(f.name, 0) + 1
                out.setdefault(f.name, (sec, f.name))
    for name, n in seen.items():
        if n > 1:
            out.pop(name, None)  # ambiguous: only the dotted form
    return out


def apply_params(config: PanotrackConfig, params: dict) -> PanotrackConfig:
    names = tunable_params(config)
    changes: dict[str, dict] = {}
    for key, value in (params or {}).items():
        where = names.get(key)
        if where is None:
            raise InputError(f"params: unknown parameter {key!r} (see GET /api/info for the list)")
        sec, name = where
        old = getattr(getattr(config, sec), name)
        try:
            if isinstance(old, bool):
                value = value if isinstance(value, bool) else str(value).lower() in ("1", "true", "yes")
            else:
                value = type(old)(value)
        except (TypeError, ValueError):
            raise InputError(f"params: {key} must be a {type(old).__name__}, not {value!r}") from None
        changes.setdefault(sec, {})[name] = value
    for sec, ch in changes.items():
        config = dataclasses.replace(config, **{sec: dataclasses.replace(getattr(config, sec), **ch)})
    return config


class SessionPipeline:
    """TrackingPipeline plus live re-configuration, and the analysed regions in `extra`."""

    def __init__(self, strategy: str, params: dict, model_path: str | None = None):
        from pipeline.runner import TrackingPipeline

        self.model_path = model_path
        self.config = apply_params(PanotrackConfig(), params)
        self.pipeline = TrackingPipeline(config=self.config, strategy_name=strategy, model_path=model_path)
        self._wrap_detect()

    def _wrap_detect(self) -> None:
        strat = self.pipeline.strategy
        inner = strat.detect
        self._regions: list = []

        def detect(frame, camera):
            det = inner(frame, camera)
            self._regions = list(det.regions)
            return det

        strat.detect = detect

    def configure(self, strategy: str | None = None, **params) -> None:
        from pipeline.detection.pose import PoseEstimator
        from pipeline.detection.strategies import make_strategy

        p = self.pipeline
        new = apply_params(self.config, params)
        if new.detector != self.config.detector or (strategy and strategy != p.strategy_name):
            estimator = p.strategy.estimator
            if new.detector != self.config.detector:
                estimator = PoseEstimator(self.model_path, new.detector)
            old_target = getattr(p.strategy, "target", None)
            p.strategy = make_strategy(strategy or p.strategy_name, estimator, new.detector)
            p.strategy_name = strategy or p.strategy_name
            if old_target is not None:
                p.strategy.set_target(old_target)
            self._wrap_detect()
        if p.tracker is not None and new.tracker != self.config.tracker:
            p.tracker.config = new.tracker
        if p.target is not None and new.target != self.config.target and hasattr(p.target, "config"):
            p.target.config = new.target
        p.config = new
        self.config = new

    def process(self, frame, index: int, t: float) -> FrameResult:
        r = self.pipeline.process(frame, index, t)
        r.extra["regions"] = [[round(float(v), 1) for v in box] for box in self._regions]
        return r


def pipeline_factory(settings: Settings):
    """(strategy, params) -> SessionPipeline; a missing model is a ModelError on the session."""

    def make(strategy: str, params: dict):
        try:
            return SessionPipeline(strategy, params, settings.model_path)
        except ImportError as exc:
            raise PanotrackError(f"the tracking pipeline is not available ({exc})") from exc

    return make
