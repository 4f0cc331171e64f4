"""pipeline/config.py: values by name, the names each choice allows, the pixel-scale reference."""
import pytest

from panotrack.pipeline.config import STRATEGY_NAMES, PanotrackConfig, TrackerConfig, apply_params, by_name, pixel_scale
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.tracking.association import ASSIGNERS, DISTANCES


def test_a_choice_by_name_must_be_one_of_its_names():
    cfg = apply_params(PanotrackConfig(), {"association": "greedy", "target.rule": "closest_ahead", "roi_bootstrap": ""})
    assert (cfg.tracker.association, cfg.target.rule, cfg.target.roi_bootstrap) == ("greedy", "closest_ahead", "")
    with pytest.raises(InputError, match="association must be one of 'gnn', 'greedy', not 'hungarian'"):
        apply_params(PanotrackConfig(), {"association": "hungarian"})
    with pytest.raises(InputError, match="roi_bootstrap must be one of 'full', 'tiles', 'roi', ''"):
        apply_params(PanotrackConfig(), {"roi_bootstrap": "mplt"})


def test_every_name_of_a_choice_resolves_to_its_object():
    assert set(ASSIGNERS) == {"gnn", "greedy"} and set(DISTANCES) == {"mahalanobis", "nll", "pixel"}
    assert by_name(DISTANCES, TrackerConfig().distance, "tracker distance") is DISTANCES["mahalanobis"]
    with pytest.raises(ValueError, match="tracker distance must be one of 'mahalanobis', 'nll', 'pixel', not 'l2'"):
        by_name(DISTANCES, "l2", "tracker distance")
    assert STRATEGY_NAMES == ("full", "tiles", "roi")


def test_pixel_lengths_are_given_for_a_1920_wide_panorama():
    assert pixel_scale(1920) == 1.0 and pixel_scale(640) == pytest.approx(1 / 3)
