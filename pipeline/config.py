"""All tunable values in one place, with where each comes from.

Paper = Bacchin et al.; ref = the paper's reference code (bach05/PanoramicVideoPeopleTracking). Each stage takes its
own section; `PanotrackConfig` bundles them. Values are plain dataclasses so a run can override
them (`dataclasses.replace`) without global state.
"""
from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Literal, Mapping, TypeVar

from .errors import InputError
from .param_ranges import CORES, UNIT, Flag, Pair, Range, between, count, declare_ranges, positive, ranges_of

# The names a user may give for each choice (CLI choices, API models, config values). Each is
# resolved once, where the stage is built, into the object that does the work.
StrategyName = Literal["full", "tiles", "roi"]
AssociationName = Literal["gnn", "greedy"]  # pipeline.tracking.association.ASSIGNERS
DistanceName = Literal["mahalanobis", "nll", "pixel"]  # ... .DISTANCES
BirthRuleName = Literal["ref", "gated"]  # pipeline.tracking.tracker.BIRTH_RULES
FilterBackendName = Literal["batched", "filterpy"]  # pipeline.tracking.filters.FILTER_BACKENDS
TargetRuleName = Literal["first", "closest_ahead"]  # pipeline.tracking.target.TARGET_RULES
EgomotionMode = Literal["visual", "none"]
# pipeline.detection.backends / backend_choice: "auto" = the fastest that passes the accuracy check here
BackendName = Literal["auto", "onnxruntime", "openvino"]
PrecisionName = Literal["auto", "fp32", "bf16", "int8"]
STRATEGY_NAMES: tuple[str, ...] = typing.get_args(StrategyName)

# Pixel lengths in this file are for a panorama PIXEL_REF_WIDTH columns wide (the paper's and
# the reference code's; a person 1 m away is 150 px wide there); other widths scale them.
PIXEL_REF_WIDTH = 1920


def pixel_scale(width: int) -> float:
    """Factor from the config's pixel lengths to a `width`-columns-wide frame's."""
    return width / PIXEL_REF_WIDTH


T = TypeVar("T")


def by_name(registry: Mapping[str, T], name: str, what: str) -> T:
    """registry[name]; ValueError naming `what` and the valid names otherwise."""
    try:
        return registry[name]
    except (KeyError, TypeError):
        raise ValueError(f"{what} must be one of {', '.join(map(repr, registry))}, not {name!r}") from None


@dataclass(frozen=True)
class CameraConfig:
    """Equirectangular camera on the robot (paper eq. 2-4)."""

    fov_h_deg: float = 360.0
    fov_v_deg: float = 180.0
    height_m: float = 1.2  # paper: camera 1.2 m above the ground
    ankle_height_m: float = 0.10  # k, ref code value


# Ranges (pipeline/param_ranges.py): every value is checked against these by check_config, for the
# command line, the server's sessions and `params` alike; a field left out is only refused when
# not finite (tests/pipeline/test_param_ranges.py asks every tunable field to declare one).
declare_ranges(
    CameraConfig,
    fov_h_deg=Range(0.0, 360.0, lo_open=True, unit="deg"),
    fov_v_deg=Range(0.0, 180.0, lo_open=True, unit="deg"),
    height_m=positive(10.0, "m"),  # a camera on the ground (0) or below it puts everyone at infinity
    ankle_height_m=between(0.0, 1.0, "m"),  # and below the camera (check_config)
)


@dataclass(frozen=True)
class DetectorConfig:
    """Pose model and the FULL / TILES / ROI strategies."""

    full_size: tuple[int, int] = (640, 320)  # paper: full image re-scaled to 640x320
    tile_count: int = 3  # paper: three equal tiles
    tile_overlap_px: int = 150  # paper: 150 px at full resolution (width of a person at 1 m)
    # Rows kept by TILES as fractions of H (paper: upper and lower bands dropped).
    tile_band: tuple[float, float] = (0.25, 0.75)
    tile_input_size: tuple[int, int] | None = None  # (w, h) fed to the model; None = chosen by strategy
    roi_size: tuple[int, int] = (576, 192)  # paper: ROI 576x192 at full resolution
    roi_follow_gate_px: float = 288.0  # ROI follows its own target only this far (half the crop)
    # ROI zoom (pipeline/detection/looks.py, docs/detection.md): the crop is roi_size for a person
    # whose predicted neck-to-ankle length is roi_zoom_ref_px (about 4 m away), roi_size / z with
    # z = ref / length clipped to [roi_zoom_min, roi_zoom_max] otherwise (0 = no zoom, the paper)
    roi_zoom_ref_px: float = 100.0  # neck-to-ankle length (px) at which the crop is roi_size (0 = no zoom)
    roi_zoom_min: float = 1.0  # the crop is at most roi_size / this (1: never larger than the paper's)
    roi_zoom_max: float = 3.0  # ... and at least roi_size / this (the largest magnification)
    roi_zoom_from_px: float = 50.0  # ... and only for people shorter than this (about 8 m; 0 = always)
    # Bystanders in ROI: extra crops of the ROI input per frame on tracked bystanders and on scan
    # strips round the horizon (0 = the paper's ROI), in one batch with the target's crop
    roi_looks: int = 1  # extra crops per frame beside the target's (0 = the paper's ROI)
    roi_looks_max: int = 4  # with a time budget, at most this many
    roi_budget_ms: float = 0.0  # > 0: as many looks as fit this per-frame time (ms, whole pipeline)
    roi_track_period: int = 3  # a bystander is due for a look every this many frames ...
    roi_tentative_period: int = 2  # ... a tentative one (to be confirmed) every this many ...
    roi_scan_period: int = 8  # ... a scan strip every this many (the larger s / period goes first)
    roi_scan_count: int = 4  # scan strips round the horizon
    roi_scan_centre: float = 0.555  # their rows are centred at this fraction of H (people >= ~2.5 m)
    roi_far_scan_count: int = 8  # far scan strips, roi_size / roi_far_scan_zoom each, magnified
    roi_far_scan_zoom: float = 2.0  # their magnification (crop = roi_size / this)
    roi_far_scan_centre: float = 0.505  # their rows' centre (fraction of H): people beyond ~8 m
    roi_far_scan_period: int = 16  # a far strip is due for a look every this many frames
    roi_full_reach_px: float = 150.0  # the 640x320 frame sees people at least this long (neck-ankle, ~2.5 m)
    merge_threshold: float = 0.9  # paper: theta_1 for eq. 1
    # A crop's copy of a person whose torso centre is this close to the crop's left/right border
    # yields to another crop's copy of them (half the TILES overlap minus 16 px; 0 = paper only).
    cut_copy_strip_px: float = 59.0
    # ... and one whose person box reaches this close to a crop's top or bottom edge (inside the
    # frame) is cut there: the ROI crop is shorter than a person within ~2 m (0 = off).
    cut_copy_touch_px: float = 2.0
    score_threshold: float = 0.25  # person box confidence
    nms_iou: float = 0.45  # overlap above which the pose model's duplicate boxes are suppressed (NMS)
    keypoint_threshold: float = 0.3  # a joint counts as seen above this score
    threads: int = 0  # inference threads (onnxruntime intra-op, OpenVINO); 0 = every core this process may use
    backend: BackendName = "auto"  # inference runtime: "onnxruntime", "openvino" or "auto" (the fastest that agrees with onnxruntime fp32 here; README, Speed)
    precision: PrecisionName = "auto"  # "fp32", "bf16", "int8" (OpenVINO; int8 once `model check` quantised the model) or "auto" (the measured best)
    thread_spinning: bool = True  # busy-wait between ops (faster; False is kinder to a shared CPU)


_SIZE = Range(32, 4096, integer=True, unit="px")  # a model input side: 32000 px would need ~34 GiB
declare_ranges(
    DetectorConfig,
    full_size=Pair(_SIZE),
    tile_count=count(1, 16),
    tile_overlap_px=Range(0, 1920, integer=True, unit="px"),
    tile_band=Pair(UNIT, increasing=True),
    tile_input_size=Pair(Range(32, 4096, integer=True, multiple=32, unit="px"), optional=True),
    roi_size=Pair(_SIZE),
    roi_follow_gate_px=between(0.0, 10000.0, "px"),
    roi_zoom_ref_px=between(0.0, 1000.0, "px"),
    roi_zoom_min=between(0.1, 1.0),
    roi_zoom_max=between(1.0, 8.0),
    roi_zoom_from_px=between(0.0, 1000.0, "px"),
    roi_looks=count(0, 16),
    roi_looks_max=count(0, 16),
    roi_budget_ms=between(0.0, 10000.0, "ms"),
    roi_track_period=count(1, 1000000),
    roi_tentative_period=count(1, 1000000),
    roi_scan_period=count(1, 1000000),
    roi_scan_count=count(0, 16),
    roi_scan_centre=UNIT,
    roi_far_scan_count=count(0, 32),
    roi_far_scan_zoom=between(1.0, 8.0),
    roi_far_scan_centre=UNIT,
    roi_far_scan_period=count(1, 1000000),
    roi_full_reach_px=between(0.0, 4000.0, "px"),
    merge_threshold=UNIT,
    cut_copy_strip_px=between(0.0, 1000.0, "px"),
    cut_copy_touch_px=between(0.0, 1000.0, "px"),
    score_threshold=UNIT,
    nms_iou=UNIT,
    keypoint_threshold=UNIT,
    threads=count(0, CORES),
    thread_spinning=Flag(),
)


@dataclass(frozen=True)
class TrackerConfig:
    """UKF per person + association (the reference code's defaults)."""

    measurement_var_px2: float = 100.0  # R = 100 px^2 for a person measurement_ref_extent_px long or longer ...
    measurement_ref_extent_px: float = 150.0  # ... x (length / this)^2 for a shorter (farther) one (0 = fixed R, ref code) ...
    measurement_min_var_px2: float = 4.0  # ... but not below this
    process_var: float = 0.01  # Q per step on position and velocity
    init_pos_var: float = 0.25  # initial variance of a new track's position (m^2, ref code)
    init_vel_var: float = 0.25  # initial variance of a new track's velocity ((m/s)^2, ref code)
    init_neck_var: float = 0.1  # initial variance of a new track's neck height (m^2, ref code)
    gate_px: float = 300.0  # wrapped pixel distance gate
    gate_mahalanobis2: float = 9.0  # Mahalanobis distance^2 gate of the association (ref code)
    birth_min_px: float = 50.0  # new track only this far from every predicted measurement
    confirm_after: int = 5  # a track counts after more than this many corrections
    delete_trace: float = 3.0  # deleted when trace(P) >= this (m^2, up to delete_ref_range_m) ...
    delete_ref_range_m: float = 4.0  # ... and beyond, >= delete_trace x (range / this)^2: fixed pixel noise is a
    # ground error growing with range (bearing ~ range, range ~ range^2); 0 = the ref code's fixed limit
    default_person_height_m: float = 1.5  # initial neck height when no neck is seen
    # Beyond the ref code. Its pixel values above scale with pixel_scale(W), so a 640-wide video
    # keeps the same angular noise and gates.
    process_neck_var: float = 1e-4  # Q on the neck height per step (it barely changes)
    process_ref_dt_s: float = 1.0 / 30.0  # Q is "per step" at this frame period; scaled by dt / this
    sigma_alpha: float = 0.5  # Merwe scaled sigma points (filterpy MerweScaledSigmaPoints)
    sigma_beta: float = 2.0  # ... beta (2 is optimal for a Gaussian)
    sigma_kappa: float = 0.0  # ... kappa
    association: AssociationName = "gnn"  # "gnn" (Hungarian, scipy) or "greedy" (ref code)
    distance: DistanceName = "mahalanobis"  # association cost: "mahalanobis" (d^2), "nll" (d^2 + ln det S), "pixel"
    backend: FilterBackendName = "batched"  # "batched" (vectorised UT, same maths) or "filterpy" (one UKF object per track)
    max_gap_s: float = 1.0  # a timestamp jump larger than this re-initialises every track
    # "ref": no birth within birth_min_px of a predicted ankle; "gated": ... unless the detection is
    # also outside that track's Mahalanobis gate (someone stepping out from behind another person)
    birth_rule: BirthRuleName = "gated"
    protected_delete_factor: float = 1.0  # protected tracks (the target) die at delete_trace x this
    tentative_max_misses: int = 10  # an unconfirmed track missed this many frames in a row is dropped


declare_ranges(
    TrackerConfig,
    measurement_var_px2=positive(1e6, "px^2"),
    measurement_ref_extent_px=between(0.0, 4000.0, "px"),
    measurement_min_var_px2=positive(1e6, "px^2"),
    process_var=positive(100.0),
    init_pos_var=positive(100.0, "m^2"),
    init_vel_var=positive(100.0, "(m/s)^2"),
    init_neck_var=positive(100.0, "m^2"),
    gate_px=positive(10000.0, "px"),
    gate_mahalanobis2=positive(10000.0),
    birth_min_px=between(0.0, 10000.0, "px"),
    confirm_after=count(0, 1000),
    delete_trace=positive(1e6),
    delete_ref_range_m=between(0.0, 1000.0, "m"),
    default_person_height_m=positive(3.0, "m"),
    process_neck_var=between(0.0, 100.0),
    process_ref_dt_s=positive(10.0, "s"),
    sigma_alpha=positive(1.0),
    sigma_beta=between(0.0, 10.0),
    sigma_kappa=Range(-5.0, 100.0, lo_open=True),  # n + kappa > 0 for the 5-state UKF
    max_gap_s=positive(3600.0, "s"),
    protected_delete_factor=positive(100.0),
    tentative_max_misses=count(1, 10000),
)


@dataclass(frozen=True)
class TargetConfig:
    """Target choice and re-identification."""

    rule: TargetRuleName = "first"  # "first" (paper) or "closest_ahead" (MonoPTrack)
    ahead_max_range_m: float = 3.0  # closest_ahead: the target is chosen within this range (ref code)
    ahead_max_bearing_deg: float = 45.0  # closest_ahead: ... and within this bearing of straight ahead (ref code)
    reid_train_samples: int = 10  # ref code: classifier trains on 10 samples
    crop_height_factor: float = 1.25  # body crop height = 1.25 (ankle_v - neck_v)
    crop_width_factor: float = 0.25  # width = a quarter of the height
    # Beyond the ref code (pipeline/tracking/target.py, reid.py).
    reid_accept: float = 0.70  # appearance similarity (0..1) a track needs to inherit the target
    reid_margin: float = 0.05  # ... and it must beat its similarity to every other known person by this
    # a track matched within this ground distance of the target is the target tracked twice, not
    # "another person" for re-id (two bodies are at least a shoulder width, ~0.45 m, apart)
    same_spot_m: float = 0.35
    reid_update_min: float = 0.55  # the model only learns from target crops at least this similar
    reid_learning_rate: float = 0.05  # running-mean rate once trained
    lost_after_misses: int = 15  # the target counts as lost after this many frames without a detection
    min_crop_px: int = 8  # body crops narrower/shorter than this are not used for appearance
    # Until a target is chosen, ROI detects with this strategy ("" = ROI's own full frame at
    # 640x320, the paper): the downscaled frame misses people beyond 3-4 m, so the "first person
    # detected" would be whoever happens to be near, not the person ahead.
    roi_bootstrap: StrategyName | Literal[""] = "tiles"
    # The target is chosen once a track has this many corrections. 6 = when it is confirmed (ref
    # code). Fewer would be closer to the paper's "from the first frame", but then the near
    # bystander of far_target is chosen before the far target has been seen (M1 0.99 -> 0 at 2).
    choose_after_corrections: int = 6


declare_ranges(
    TargetConfig,
    ahead_max_range_m=positive(100.0, "m"),
    ahead_max_bearing_deg=positive(180.0, "deg"),
    reid_train_samples=count(1, 1000),
    crop_height_factor=positive(10.0),
    crop_width_factor=positive(10.0),
    reid_accept=UNIT,
    reid_margin=UNIT,
    same_spot_m=between(0.0, 10.0, "m"),
    reid_update_min=UNIT,
    reid_learning_rate=UNIT,
    lost_after_misses=count(1, 100000),
    min_crop_px=count(1, 4096),
    choose_after_corrections=count(1, 1000),
)


@dataclass(frozen=True)
class EgomotionConfig:
    """Robot pose for the ground frame: odometry, or the yaw seen in the panorama (tracker section)."""

    mode: EgomotionMode = "visual"  # "visual" (yaw from the panorama), "none" (robot frame = ground frame, paper)
    band: tuple[float, float] = (0.30, 0.50)  # rows (fractions of H) of the horizon band: walls, above people's legs
    band_width_px: int = 512  # the band is downscaled to this many columns
    band_height_px: int = 32  # ... and to this many rows
    min_score: float = 0.3  # normalised correlation peak below this: no reliable estimate, yaw kept
    max_step_deg: float = 30.0  # a frame-to-frame turn larger than this is rejected as a bad estimate
    keyframe_deg: float = 20.0  # new keyframe once the turn since the last one exceeds this
    keyframe_min_score: float = 0.6  # ... or the match against it gets this weak


declare_ranges(
    EgomotionConfig,
    band=Pair(UNIT, increasing=True),
    band_width_px=count(16, 4096),
    band_height_px=count(4, 1024),
    min_score=between(-1.0, 1.0),
    max_step_deg=positive(180.0, "deg"),
    keyframe_deg=positive(180.0, "deg"),
    keyframe_min_score=between(-1.0, 1.0),
)


@dataclass(frozen=True)
class ScorerConfig:
    """Matching tracks to ground truth (M1/M2/M3, MOT metrics); docs/scorer.md explains the gate."""

    # A reported track is on the annotated person when both gates hold: bearing, and range
    # relative to distance (a fixed metric gate would be too strict far away, where one pixel
    # of ankle error is tens of centimetres).
    gate_bearing_deg: float = 10.0
    gate_range_abs_m: float = 0.5
    gate_range_rel: float = 0.25
    distance_bin_m: float = 1.0  # error-vs-distance bins (paper Fig. 6-7)
    mot_confirmed_only: bool = True  # MOT metrics count confirmed tracks only


declare_ranges(
    ScorerConfig,
    gate_bearing_deg=positive(180.0, "deg"),
    gate_range_abs_m=between(0.0, 100.0, "m"),
    gate_range_rel=between(0.0, 10.0),
    distance_bin_m=positive(100.0, "m"),
    mot_confirmed_only=Flag(),
)


@dataclass(frozen=True)
class MPLTConfig:
    """The MPLT-style baseline (Yang et al., as the paper ran it): four 90 deg pinhole views."""

    views: int = 4  # front, left, back, right, non-overlapping 90 deg each
    # Each view is W/views x H pixels (480x960 from 1920x960, as the paper ran it), fed to the pose
    # model at that size rounded up to multiples of 32 (None) or at this (w, h).
    model_input: tuple[int, int] | None = None
    person_height_m: float = 1.70  # constant height of the pinhole model
    process_var: float = 0.05  # constant-velocity KF, per step (m^2)
    measurement_var_m2: float = 0.09
    gate_m: float = 1.5  # association gate on ground distance
    appearance_weight: float = 0.5  # cost = (1-w) d/gate + w * Bhattacharyya distance
    hist_bins: tuple[int, int] = (16, 8)  # hue x saturation histogram
    confirm_hits: int = 3
    max_misses: int = 10
    reid_max_distance: float = 0.5  # Bhattacharyya distance to re-assign a lost target


declare_ranges(
    MPLTConfig,
    views=count(1, 16),
    model_input=Pair(Range(32, 4096, integer=True, multiple=32, unit="px"), optional=True),
    person_height_m=positive(3.0, "m"),
    process_var=positive(100.0),
    measurement_var_m2=positive(100.0),
    gate_m=positive(100.0, "m"),
    appearance_weight=UNIT,
    hist_bins=Pair(count(1, 256)),
    confirm_hits=count(1, 1000),
    max_misses=count(1, 100000),
    reid_max_distance=UNIT,
)


@dataclass(frozen=True)
class PanotrackConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    egomotion: EgomotionConfig = field(default_factory=EgomotionConfig)


# -- values by name (`panotrack serve` sessions, TrackingPipeline.reconfigure) ----------------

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
    """`config` with `params` (accepted name -> value, see tunable_params) put in, each value
    checked against its field's range and type (check_value); InputError naming an unknown name or
    a bad value."""
    names = tunable_params(config)
    changes: dict[str, dict] = {}
    if not isinstance(params or {}, Mapping):
        raise InputError(f"params must be an object of parameter names and values, not {params!r}")
    for key, value in (params or {}).items():
        where = names.get(key)
        if where is None:
            raise InputError(f"params: unknown parameter {key!r} (a field of pipeline.config, e.g. score_threshold or tracker.gate_px)")
        sec, name = where
        changes.setdefault(sec, {})[name] = check_value(type(getattr(config, sec)), name, value, f"params: {key}")
    for sec, ch in changes.items():
        config = dataclasses.replace(config, **{sec: dataclasses.replace(getattr(config, sec), **ch)})
    check_config(config, "params: ")
    return config


def check_value(section: type, name: str, value, label: str | None = None):
    """One field's value, converted to the field's type and checked against its declared range
    (pipeline/param_ranges.py) or Literal names; InputError naming `label` (default section.field)."""
    label = label or f"{_SECTION_NAMES.get(section, section.__name__)}.{name}"
    default = getattr(section(), name)
    spec = ranges_of(section).get(name)
    allowed = literal_names(section, name)
    if allowed:
        if not isinstance(value, str) or value not in allowed:
            raise InputError(f"{label} must be one of {', '.join(map(repr, allowed))}, not {value!r}")
        return value
    if spec is None:  # no declared range: the field's own type, and finite
        if isinstance(default, bool):
            spec = Flag()
        elif isinstance(default, int):
            spec = Range(integer=True)
        elif isinstance(default, float):
            spec = Range()
    if isinstance(value, str) and isinstance(spec, Range):
        try:  # a number given as text (a query string, a form): the same checks as the number
            value = float(value.strip())
        except ValueError:
            raise InputError(f"{label} must be {'an integer' if spec.integer else 'a number'} in {spec.describe()}, "
                             f"not {value!r}") from None
    if spec is None:
        return value
    out = spec.check(label, value)
    if isinstance(spec, Range) and not spec.integer and isinstance(default, float):
        out = float(out)
    return out


def check_config(config: PanotrackConfig, prefix: str = "") -> PanotrackConfig:
    """Every field of every section against its range (check_value), and the checks across fields;
    the config itself when it passes, else InputError naming the field (after `prefix`)."""
    for sec in _sections(config):
        check_section(getattr(config, sec), f"{prefix}{sec}.")
    return config


def check_section(section, prefix: str = ""):
    """One section (CameraConfig, DetectorConfig, ...) checked like check_config."""
    cls = type(section)
    for f in dataclasses.fields(section):
        check_value(cls, f.name, getattr(section, f.name), f"{prefix}{f.name}")
    if isinstance(section, CameraConfig) and not section.ankle_height_m < section.height_m:
        raise InputError(f"{prefix}ankle_height_m ({section.ankle_height_m:g} m) must be below the camera "
                         f"(height_m {section.height_m:g} m)")
    return section


_SECTION_NAMES = {CameraConfig: "camera", DetectorConfig: "detector", TrackerConfig: "tracker", TargetConfig: "target",
                  EgomotionConfig: "egomotion", ScorerConfig: "scorer", MPLTConfig: "mplt"}


def literal_names(section: type, name: str) -> tuple[str, ...]:
    """The values a Literal-typed config field allows (() for any other field)."""
    hint = typing.get_type_hints(section)[name]
    args = typing.get_args(hint) if typing.get_origin(hint) is not Literal else (hint,)
    return tuple(v for a in args if typing.get_origin(a) is Literal for v in typing.get_args(a))
