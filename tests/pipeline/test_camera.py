"""The equirectangular camera model: the paper's eq. 2-4 on hand-computed numbers, round trips."""
import math

import numpy as np
import pytest

from panotrack.pipeline.camera import EquirectCamera, check_frame_size, wrap_deg
from panotrack.pipeline.config import CameraConfig
from panotrack.pipeline.errors import FrameSizeError

CAM = EquirectCamera(1920, 960)


def test_bearing_matches_paper_eq2():
    # theta = 180 - 360/1920 * u ; phi = 90 - 180/960 * v
    theta, phi = CAM.pixel_to_bearing(480.0, 720.0)
    assert theta == pytest.approx(90.0)  # a quarter from the left edge: the robot's left
    assert phi == pytest.approx(-45.0)
    theta, phi = CAM.pixel_to_bearing(960.0, 480.0)
    assert (theta, phi) == (pytest.approx(0.0), pytest.approx(0.0))  # centre = forward, horizon


def test_ground_distance_with_ankle_correction():
    # phi = -45 deg -> rho = (1.2 - 0.1) / tan(45 deg) = 1.1 m
    assert CAM.ground_distance(720.0) == pytest.approx(1.1)
    # u = 480 -> theta = 90: straight left, x = 0, y = 1.1
    x, y = CAM.ground_position(480.0, 720.0)
    assert x == pytest.approx(0.0, abs=1e-12) and y == pytest.approx(1.1)


def test_neck_height_eq3():
    # neck at phi = +10 deg, rho = 2 m: h_N = 1.2 + 2 tan(10 deg)
    v = (90 - 10) * 960 / 180
    assert CAM.neck_height(2.0, v) == pytest.approx(1.2 + 2 * math.tan(math.radians(10)))


def test_above_horizon_has_no_ground_position():
    x, y = CAM.ground_position(100.0, 400.0)
    assert np.isnan(x) and np.isnan(y)
    assert np.isnan(CAM.ground_distance(480.0))  # exactly on the horizon


@pytest.mark.parametrize("x,y,h", [(3.0, 0.0, 1.45), (-2.0, 0.5, 1.6), (0.3, -7.5, 1.3), (-4.0, -0.001, 1.5)])
def test_round_trip_3d_pixel_3d(x, y, h):
    nu, nv, au, av = CAM.observe(x, y, h)
    assert 0 <= nu < 1920 and 0 <= au < 1920
    gx, gy, gh = CAM.person_from_pixels((nu, nv), (au, av))
    assert (gx, gy, gh) == (pytest.approx(x, abs=1e-9), pytest.approx(y, abs=1e-9), pytest.approx(h, abs=1e-9))


def test_behind_the_robot_sits_on_the_seam():
    u, _ = CAM.project(-3.0, 0.0, 1.0)
    assert min(u, 1920 - u) == pytest.approx(0.0, abs=1e-9)
    # just left of straight back is column ~0, just right of it is column ~W
    u_left, _ = CAM.project(-3.0, 0.01, 1.0)
    u_right, _ = CAM.project(-3.0, -0.01, 1.0)
    assert u_left < 10 and u_right > 1910


def test_squeezed_frame_is_valid_and_consistent():
    cam = EquirectCamera.for_frame(1920, 1080)
    theta, phi = cam.pixel_to_bearing(960, 540)
    assert (theta, phi) == (pytest.approx(0.0), pytest.approx(0.0))
    x, y, h = cam.person_from_pixels(cam.observe(2.0, 1.0, 1.5)[:2], cam.observe(2.0, 1.0, 1.5)[2:])
    assert (x, y, h) == (pytest.approx(2.0), pytest.approx(1.0), pytest.approx(1.5))


@pytest.mark.parametrize("w,h", [(1, 1), (0, 0), (960, 1920), (1920, 200)])
def test_frame_that_does_not_fit_fov_is_a_clear_error(w, h):
    with pytest.raises(FrameSizeError, match=f"{w}x{h}"):
        check_frame_size(w, h, CameraConfig())


def test_custom_fov():
    cam = EquirectCamera(1000, 500, fov_h_deg=180.0, fov_v_deg=90.0)
    assert not cam.wraps
    theta, phi = cam.pixel_to_bearing(0.0, 0.0)
    assert (theta, phi) == (pytest.approx(90.0), pytest.approx(45.0))


def test_wrap_deg():
    assert wrap_deg(190.0) == pytest.approx(-170.0)
    assert wrap_deg(-180.0) == pytest.approx(180.0)


def test_observe_is_project_of_the_neck_and_of_the_ankle_exactly():
    # observe shares rho, theta and the column between the two points: the same numbers as two
    # project calls, to the last bit, seam (behind the robot) included
    cam = EquirectCamera(1920, 960)
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-12, 12, 500), [-3.0, -3.0, 2.0]])
    y = np.concatenate([rng.uniform(-12, 12, 500), [1e-12, -1e-12, 0.0]])
    h = rng.uniform(1.0, 1.8, x.size)
    nu, nv, au, av = cam.observe(x, y, h)
    pn, pa = cam.project(x, y, h), cam.project(x, y, cam.ankle_height_m)
    assert np.array_equal(nu, pn[0]) and np.array_equal(nv, pn[1])
    assert np.array_equal(au, pa[0]) and np.array_equal(av, pa[1])
    assert np.all((nu >= 0) & (nu < 1920))
    nu[0] = -1.0  # two arrays, not one array twice
    assert au[0] != -1.0
    assert [float(c) for c in cam.observe(3.0, 0.0, 1.5)] == [float(c) for c in (*cam.project(3.0, 0.0, 1.5), *cam.project(3.0, 0.0, 0.1))]
