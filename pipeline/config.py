"""All tunable values in one place, with where each comes from.

Paper = Bacchin et al.; ref = the paper's reference code (shared FACTS.md). Each stage takes its
own section; `PanotrackConfig` bundles them. Values are plain dataclasses so a run can override
them (`dataclasses.replace`) without global state.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class CameraConfig:
    """Equirectangular camera on the robot (paper eq. 2-4)."""

    fov_h_deg: float = 360.0
    fov_v_deg: float = 180.0
    height_m: float = 1.2  # paper: camera 1.2 m above the ground
    ankle_height_m: float = 0.10  # k, ref code value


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
    merge_threshold: float = 0.9  # paper: theta_1 for eq. 1
    score_threshold: float = 0.25  # person box confidence
    nms_iou: float = 0.45
    keypoint_threshold: float = 0.3  # a joint counts as seen above this score


@dataclass(frozen=True)
class TrackerConfig:
    """UKF per person + association (ref code defaults, FACTS.md)."""

    measurement_var_px2: float = 100.0  # R = 100 px^2
    process_var: float = 0.01  # Q per step on position and velocity
    init_pos_var: float = 0.25
    init_vel_var: float = 0.25
    init_neck_var: float = 0.1
    gate_px: float = 300.0  # wrapped pixel distance gate
    gate_mahalanobis2: float = 9.0
    birth_min_px: float = 50.0  # new track only this far from every predicted measurement
    confirm_after: int = 5  # a track counts after more than this many corrections
    delete_trace: float = 3.0  # deleted when trace(P) >= this
    default_person_height_m: float = 1.5  # initial neck height when no neck is seen


@dataclass(frozen=True)
class TargetConfig:
    """Target choice and re-identification."""

    rule: str = "first"  # "first" (paper) or "closest_ahead" (MonoPTrack)
    ahead_max_range_m: float = 3.0
    ahead_max_bearing_deg: float = 45.0
    reid_train_samples: int = 10  # ref code: classifier trains on 10 samples
    crop_height_factor: float = 1.25  # body crop height = 1.25 (ankle_v - neck_v)
    crop_width_factor: float = 0.25  # width = a quarter of the height


@dataclass(frozen=True)
class PanotrackConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
