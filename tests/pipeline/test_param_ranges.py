"""Every run-time parameter has a range (pipeline/config.py, checked by pipeline/param_ranges.py):
the values of issue 16's probe that a session once accepted and then died of are refused, with a
message naming the parameter, its range and the value."""
from __future__ import annotations

import dataclasses

import pytest

from panotrack.pipeline.config import (CameraConfig, DetectorConfig, MPLTConfig, PanotrackConfig, ScorerConfig, literal_names,
                             apply_params, check_config, check_section, tunable_params)
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.param_ranges import Flag, Pair, Range, ranges_of, usable_cores


def test_every_tunable_parameter_declares_its_range_or_is_an_enum():
    """A new field in pipeline/config.py must say its range next to its section (declare_ranges)."""
    cfg = PanotrackConfig()
    missing = {f"{sec}.{field}" for sec, field in tunable_params(cfg).values()
               if field not in ranges_of(type(getattr(cfg, sec))) and not literal_names(type(getattr(cfg, sec)), field)}
    assert not missing, f"no range declared for: {sorted(missing)}"


def test_the_defaults_are_inside_their_ranges():
    check_config(PanotrackConfig())
    check_section(ScorerConfig())
    check_section(MPLTConfig())


@pytest.mark.parametrize("params, says", [
    ({"threads": 100000}, "threads must be an integer in [0, "),  # ~50 MB/s of onnxruntime threads before
    ({"tile_count": 0}, "tile_count must be an integer in [1, 16], not 0"),  # ZeroDivisionError before
    ({"tile_count": 1e999}, "tile_count must be a finite number"),
    ({"tile_count": 2.5}, "tile_count must be an integer"),
    ({"score_threshold": -1}, "score_threshold must be a number in [0, 1], not -1"),
    ({"score_threshold": float("nan")}, "score_threshold must be a finite number"),
    ({"nms_iou": -3}, "nms_iou must be a number in [0, 1]"),  # cv2.error before
    ({"confirm_after": -1}, "confirm_after must be an integer in [0, 1000]"),
    ({"sigma_alpha": 0}, "sigma_alpha must be a number in (0, 1]"),  # ValueError in the UKF before
    ({"association": "nope"}, "association must be one of 'gnn', 'greedy', not 'nope'"),
    ({"rule": "nope"}, "rule must be one of 'first', 'closest_ahead'"),
    ({"association": 3}, "association must be one of"),
    ({"thread_spinning": "nope"}, "thread_spinning must be true or false"),
    ({"gate_px": "wide"}, "gate_px must be a number"),
    ({"tile_overlap_px": True}, "tile_overlap_px must be an integer"),
])
def test_out_of_range_params_are_refused_naming_the_parameter(params, says):
    with pytest.raises(InputError) as exc:
        apply_params(PanotrackConfig(), params)
    assert str(exc.value).startswith("params: ") and says in str(exc.value), str(exc.value)


def test_threads_are_bounded_by_the_cores_this_process_may_use():
    n = usable_cores()
    assert apply_params(PanotrackConfig(), {"threads": n}).detector.threads == n
    with pytest.raises(InputError, match="the cores this process may use"):
        apply_params(PanotrackConfig(), {"threads": n + 1})


def test_values_in_range_are_converted_to_the_fields_type():
    cfg = apply_params(PanotrackConfig(), {"tile_count": 4.0, "score_threshold": "0.4", "gate_px": 200, "thread_spinning": "false"})
    assert cfg.detector.tile_count == 4 and isinstance(cfg.detector.tile_count, int)
    assert cfg.detector.score_threshold == 0.4
    assert cfg.tracker.gate_px == 200.0 and isinstance(cfg.tracker.gate_px, float)
    assert cfg.detector.thread_spinning is False
    # the ends of a closed range are in it
    cfg = apply_params(PanotrackConfig(), {"score_threshold": 0, "nms_iou": 1, "tile_count": 16})
    assert (cfg.detector.score_threshold, cfg.detector.nms_iou, cfg.detector.tile_count) == (0.0, 1.0, 16)


def test_camera_ranges_are_physical():
    for bad, says in [(dict(height_m=-1), "height_m"), (dict(height_m=0), "height_m"), (dict(fov_h_deg=0), "fov_h_deg"),
                      (dict(fov_h_deg=1e308), "fov_h_deg"), (dict(ankle_height_m=5), "ankle_height_m"),
                      (dict(height_m=0.3, ankle_height_m=0.5), "below the camera")]:
        with pytest.raises(InputError, match=says):
            check_section(dataclasses.replace(CameraConfig(), **bad), "camera.")


def test_sizes_are_bounded_and_bands_increase():
    with pytest.raises(InputError, match=r"tile_input_size\[0\] must be an integer in \[32, 4096\] and a multiple of 32"):
        check_section(dataclasses.replace(DetectorConfig(), tile_input_size=(32000, 32000)))
    with pytest.raises(InputError, match="increasing"):
        check_section(dataclasses.replace(DetectorConfig(), tile_band=(0.8, 0.2)))
    check_section(dataclasses.replace(DetectorConfig(), tile_input_size=(544, 352)))


def test_range_descriptions():
    assert Range(0.0, 1.0).describe() == "[0, 1]"
    assert Range(0.0, 5.0, lo_open=True, unit="m").describe() == "(0, 5] m"
    assert Range().describe() == "(-inf, inf)"
    assert Pair(Range(0, 1), optional=True).check("x", None) is None
    assert Flag().check("x", 1) is True and Flag().check("x", "off") is False
