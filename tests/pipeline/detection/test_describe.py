"""Skeleton -> Detection through the camera model (paper eq. 2-4), numbers computed by hand."""
from __future__ import annotations

import pytest

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.detection.describe import describe

from skeletons import skeleton

CAM = EquirectCamera(1920, 960)  # h = 1.2 m, k = 0.10 m


def test_neck_ankle_bearing_position_and_height():
    s = skeleton({
        "left_shoulder": (950, 440), "right_shoulder": (970, 440),
        "left_ankle": (955, 633), "right_ankle": (965, 633),
    })
    d = describe(s, CAM, 0.3)
    assert d.neck == pytest.approx((960, 440))
    assert d.ankle == pytest.approx((960, 633))
    assert d.bearing_deg == pytest.approx(0.0)  # centre column = forward
    # phi_ankle = 90 - 633 * 180/960 = -28.6875 deg; rho = (1.2 - 0.1) / tan(28.6875 deg) = 2.01023
    assert d.x == pytest.approx(2.01023, abs=1e-4)
    assert d.y == pytest.approx(0.0, abs=1e-9)
    # phi_neck = 90 - 440 * 0.1875 = 7.5 deg; h_N = 1.2 + 2.01023 * tan(7.5 deg) = 1.46465
    assert d.height == pytest.approx(1.46465, abs=1e-4)


def test_neck_on_the_seam_is_averaged_on_the_circle():
    s = skeleton({"left_shoulder": (1910, 440), "right_shoulder": (10, 440), "left_ankle": (1915, 633)})
    d = describe(s, CAM, 0.3)
    assert d.neck == pytest.approx((0.0, 440), abs=1e-6) or d.neck == pytest.approx((1920.0, 440), abs=1e-6)
    assert abs(d.bearing_deg) == pytest.approx(180.0)  # behind the robot
    assert d.ankle == pytest.approx((1915, 633))  # one ankle alone is the ankle point
    assert d.x == pytest.approx(-2.01, abs=0.01)  # behind: x < 0


def test_person_to_the_left_is_at_positive_y():
    # u = 480 is theta = 90 deg (left)
    s = skeleton({"left_shoulder": (475, 440), "right_shoulder": (485, 440), "left_ankle": (478, 633), "right_ankle": (482, 633)})
    d = describe(s, CAM, 0.3)
    assert d.bearing_deg == pytest.approx(90.0)
    assert d.x == pytest.approx(0.0, abs=1e-6) and d.y == pytest.approx(2.01023, abs=1e-4)


def test_missing_joints_give_none_not_nan():
    one_shoulder = skeleton({"left_shoulder": (950, 440), "nose": (955, 420)}, box=(930, 400, 990, 700))
    d = describe(one_shoulder, CAM, 0.3)
    assert d.neck is None and d.ankle is None and d.x is None and d.height is None
    assert d.bearing_deg == pytest.approx(180 - 960 * 0.1875)  # box centre u = 960
    # an "ankle" above the horizon has no ground position
    up = describe(skeleton({"left_shoulder": (950, 300), "right_shoulder": (970, 300), "left_ankle": (960, 400)}), CAM, 0.3)
    assert up.ankle is not None and up.x is None and up.y is None and up.height is None
    assert up.to_json()["x"] is None


def test_a_frame_at_once_equals_one_by_one():
    from panotrack.pipeline.detection.describe import describe_all

    people = [
        skeleton({"left_shoulder": (950, 440), "right_shoulder": (970, 440), "left_ankle": (955, 633), "right_ankle": (965, 633)}),
        skeleton({"left_shoulder": (1910, 440), "right_shoulder": (10, 440), "left_ankle": (1915, 633)}),
        skeleton({"left_shoulder": (950, 440), "nose": (955, 420)}, box=(930, 400, 990, 700)),
        skeleton({"right_shoulder": (300, 450), "left_shoulder": (320, 450), "right_ankle": (310, 700)}),
    ]
    together = describe_all(people, CAM, 0.3)
    for d, s in zip(together, people):
        alone = describe(s, CAM, 0.3)
        assert (d.neck, d.ankle, d.x, d.y, d.height) == (alone.neck, alone.ankle, alone.x, alone.y, alone.height)
        assert d.bearing_deg == pytest.approx(alone.bearing_deg)
    assert together[3].ankle == pytest.approx((310, 700))  # the right ankle alone
