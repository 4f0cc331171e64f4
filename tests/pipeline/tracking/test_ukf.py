"""UKF with the paper's wrap-around fix: sigma points, mean and innovation on the seam."""
import numpy as np
import pytest

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import TrackerConfig
from panotrack.pipeline.tracking.ground_frame import Pose2D, robot_to_world, world_to_robot
from panotrack.pipeline.tracking.ukf import (
    FULL,
    NECK,
    BatchUKF,
    FilterpyPersonUKF,
    observe_states,
    wrap_residual,
    wrapped_mean,
)

CAM = EquirectCamera(1920, 960)
CFG = TrackerConfig()
P0 = np.diag([0.25, 0.25, 0.25, 0.25, 0.1])
IS_U = np.array([True, False, True, False])


def test_wrapped_mean_of_points_on_both_sides_of_the_seam():
    # hand-made: three sigma columns at u = 5, 1915, 15 (all within 10 px of the seam)
    Z = np.array([[5.0, 400.0], [1915.0, 400.0], [15.0, 400.0]])
    Wm = np.array([0.5, 0.25, 0.25])
    mean = wrapped_mean(Z, Wm, np.array([True, False]), 1920.0)
    # naive average: 0.5*5 + 0.25*1915 + 0.25*15 = 485 (a quarter of the image away)
    assert np.dot(Wm, Z[:, 0]) == pytest.approx(485.0)
    # on the circle: 0.5*5 + 0.25*(-5) + 0.25*15 = 5
    assert mean[0] == pytest.approx(5.0)
    assert mean[1] == pytest.approx(400.0)


def test_wrapped_mean_lands_past_the_seam_is_wrapped_into_the_image():
    Z = np.array([[2.0, 0.0], [1910.0, 0.0], [1912.0, 0.0]])
    mean = wrapped_mean(Z, np.array([1 / 3, 1 / 3, 1 / 3]), np.array([True, False]), 1920.0)
    # (2 - 10 - 8) / 3 = -5.33 -> W - 5.33
    assert mean[0] == pytest.approx(1920.0 - 16.0 / 3.0)


def test_wrapped_innovation():
    y = wrap_residual([1915.0, 500.0, 3.0, 700.0], [5.0, 490.0, 1917.0, 690.0], IS_U, 1920.0)
    np.testing.assert_allclose(y, [-10.0, 10.0, 6.0, 10.0])
    # without a wrap (FoV < 360) the difference is plain
    y = wrap_residual([1915.0, 500.0], [5.0, 490.0], np.array([True, False]), None)
    np.testing.assert_allclose(y, [1910.0, 10.0])


def _behind(u_target: float, rho: float = 3.0):
    """A state whose neck projects at column u_target (near the seam: directly behind)."""
    theta = np.radians(180.0 - 360.0 / CAM.width * u_target)
    return np.array([rho * np.cos(theta), rho * np.sin(theta), 0.0, 0.0, 1.45])


def test_person_at_u5_has_predicted_mean_near_the_seam_not_the_middle():
    ukf = BatchUKF(CAM, CFG)
    x = _behind(5.0)[None]
    pred = ukf.predict_measurement(x, P0[None], Pose2D())
    X = ukf.sigmas(x, P0[None])
    Z = observe_states(CAM, Pose2D(), X)[0]
    assert (Z[:, 0] > CAM.width / 2).any() and (Z[:, 0] < CAM.width / 2).any(), "sigma points straddle the seam"
    u = pred.z[0, 0]
    assert min(u, CAM.width - u) < 15.0, f"predicted neck u = {u:.1f}, expected near 0/W"
    # the covariance is that of a ~0.5 m position uncertainty at 3 m (~10 deg = ~53 px), not of
    # points spread over the whole panorama (~900 px)
    assert np.sqrt(pred.S[0, 0, 0]) < 120.0
    naive = np.dot(ukf.Wm, Z[:, 0])
    assert abs(naive - CAM.width / 2) < abs(u - CAM.width / 2), "the naive mean would be pulled across the image"


def test_batch_backend_equals_filterpy_on_the_seam():
    x0 = _behind(3.0)
    x0[2:4] = (0.3, -0.6)
    f = FilterpyPersonUKF(CAM, CFG, x0, P0)
    b = BatchUKF(CAM, CFG)
    pose = Pose2D(0.2, -0.1, 0.3)
    x, P = x0[None], P0[None]
    for k, z in enumerate([(1915.0, 452.0, 1914.0, 590.0), (4.0, 455.0, 2.0, 588.0), (10.0, 451.0, None, None)]):
        dims = FULL if z[2] is not None else NECK
        zz = np.array([c for c in z if c is not None])
        f.predict(1 / 30)
        x, P = b.predict(x, P, 1 / 30)
        np.testing.assert_allclose(x[0], f.x, atol=1e-9)
        np.testing.assert_allclose(P[0], f.P, atol=1e-9)
        zf, Sf = f.predict_measurement(pose, dims)
        pred = b.predict_measurement(x, P, pose)
        idx = list(dims)
        np.testing.assert_allclose(pred.z[0, idx], zf, atol=1e-6)
        np.testing.assert_allclose(pred.S[0][np.ix_(idx, idx)], Sf, atol=1e-6)
        f.update(zz, pose, dims)
        xn, Pn, _ = b.update(x[0], P[0], pred.z[0], pred.S[0], pred.Pxz[0], zz, dims)
        np.testing.assert_allclose(xn, f.x, atol=1e-7)
        np.testing.assert_allclose(Pn, f.P, atol=1e-7)
        x, P = xn[None], Pn[None]


def test_correction_across_the_seam_moves_the_state_a_little_not_across_the_room():
    b = BatchUKF(CAM, CFG)
    x0 = _behind(5.0)[None]
    pred = b.predict_measurement(x0, P0[None], Pose2D())
    # observed 10 px to the other side of the seam: a small lateral move
    z_obs = observe_states(CAM, Pose2D(), _behind(-5.0)[None])[0]
    assert z_obs[0] > 1900
    x, P, d2 = b.update(x0[0], P0, pred.z[0], pred.S[0], pred.Pxz[0], z_obs, FULL)
    assert np.hypot(*(x[:2] - x0[0, :2])) < 0.2
    assert d2 < 1.0


def test_predict_is_constant_velocity_and_grows_covariance_with_dt():
    b = BatchUKF(CAM, CFG)
    x = np.array([[1.0, 2.0, 0.5, -1.0, 1.4]])
    x1, P1 = b.predict(x, P0[None], 0.5)
    np.testing.assert_allclose(x1[0], [1.25, 1.5, 0.5, -1.0, 1.4])
    _, P2 = b.predict(x, P0[None], 1.0)
    assert np.trace(P2[0]) > np.trace(P1[0]) > np.trace(P0)


def test_world_robot_round_trip_and_turn_direction():
    pose = Pose2D(1.0, 2.0, np.pi / 2)  # robot at (1, 2) facing +y
    xr, yr = world_to_robot(pose, 1.0, 5.0)  # 3 m along +y = straight ahead
    assert (float(xr), float(yr)) == pytest.approx((3.0, 0.0))
    wx, wy = robot_to_world(pose, xr, yr)
    assert (float(wx), float(wy)) == pytest.approx((1.0, 5.0))


def test_batched_correction_equals_one_by_one():
    b = BatchUKF(CAM, CFG)
    X = np.stack([_behind(3.0), _behind(700.0, rho=5.0), _behind(1500.0, rho=2.0)])
    P = np.stack([P0, P0 * 0.5, P0 * 2.0])
    pred = b.predict_measurement(X, P, Pose2D())
    Z = pred.z + np.array([[8.0, -3.0, 5.0, 4.0]])  # a few px off each
    Z[:, 0] = np.mod(Z[:, 0], CAM.width)
    for dims in (FULL, NECK):
        idx = list(dims)
        Xb, Pb, d2b = b.update_many(X, P, pred.z, pred.S, pred.Pxz, Z[:, idx], dims)
        for k in range(3):
            x1, P1, d21 = b.update(X[k], P[k], pred.z[k], pred.S[k], pred.Pxz[k], Z[k, idx], dims)
            np.testing.assert_allclose(Xb[k], x1, atol=1e-10)
            np.testing.assert_allclose(Pb[k], P1, atol=1e-10)
            assert d2b[k] == pytest.approx(d21)


def test_measurement_noise_is_sized_from_the_persons_predicted_length():
    """r = 100 px^2 x clip((e / 150)^2, 4 / 100, 1) at 1920 columns: 100 for e >= 150 px,
    100 x (75 / 150)^2 = 25 at 75 px, the floor 4 at 30 px or less; at 960 columns every pixel
    value halves (r_ref 25, e_ref 75, floor 1). Unknown extent or e_ref = 0: the fixed 100."""
    from panotrack.pipeline.tracking.ukf import measurement_var

    cfg = TrackerConfig()
    cam = EquirectCamera(1920, 960)
    assert measurement_var(cam, cfg, 300.0) == pytest.approx(100.0)
    assert measurement_var(cam, cfg, 150.0) == pytest.approx(100.0)
    assert measurement_var(cam, cfg, 75.0) == pytest.approx(25.0)
    assert measurement_var(cam, cfg, 30.0) == pytest.approx(4.0)
    assert measurement_var(cam, cfg, 10.0) == pytest.approx(4.0)
    assert measurement_var(cam, cfg, None) == pytest.approx(100.0)
    assert measurement_var(cam, cfg, float("nan")) == pytest.approx(100.0)
    assert measurement_var(EquirectCamera(960, 480), cfg, 37.5) == pytest.approx(6.25)
    fixed = TrackerConfig(measurement_ref_extent_px=0.0)
    assert measurement_var(cam, fixed, 30.0) == pytest.approx(100.0)
