"""Unscented Kalman filter of one person, with the paper's wrap-around fix (section 3.4).

State (ground frame): s = [x, y, vx, vy, h_N] (m, m/s, neck height m).
Motion, constant velocity:  x' = x + vx dt,  y' = y + vy dt,  Q = diag(q, q, q, q, q_h) dt / dt_ref.
Measurement: z = h(s) = [neck_u, neck_v, ankle_u, ankle_v] = camera.observe(world_to_robot(pose, x, y), h_N),
or any subset of it (the neck alone when the ankles are hidden); R = r I (px^2), r sized from the
person's predicted neck-to-ankle length (`measurement_var`).

Wrap-around: the sigma points are ground-frame states (no wrap), but their projections Z_k may fall on
both sides of the seam. Before averaging, every u of Z_k is moved within W/2 of the u of Z_0 (the
projection of the mean) by +-W, so

    z_mean = sum_k Wm_k Z_k (mod W on u),  S = sum_k Wc_k dz_k dz_k^T + R,  Pxz = sum_k Wc_k dx_k dz_k^T,

with dz_k = Z_k - z_mean and the innovation y = z - z_mean wrapped into [-W/2, W/2) on u.

Two backends with the same maths: `BatchUKF` (numpy, all tracks at once, used by the tracker) and
`FilterpyPersonUKF` (one filterpy UnscentedKalmanFilter, the reference; tests check they agree).
The motion model is linear, so the unscented prediction equals F P F^T + Q exactly; the batch
backend uses the closed form.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from filterpy.kalman.unscented_transform import unscented_transform

from ..camera import EquirectCamera
from ..config import TrackerConfig, pixel_scale
from .ground_frame import Pose2D

DIM_X = 5
DIM_Z = 4
NECK = (0, 1)
ANKLE = (2, 3)
FULL = (0, 1, 2, 3)
# Which measurement entries are columns (u), for each entry of the full measurement vector.
IS_U = np.array([True, False, True, False])


def sigma_points(config: TrackerConfig) -> MerweScaledSigmaPoints:
    """Merwe scaled sigma points over the ground-frame state (no angle in it: plain subtraction)."""
    return MerweScaledSigmaPoints(DIM_X, config.sigma_alpha, config.sigma_beta, config.sigma_kappa, subtract=np.subtract)


def process_noise(config: TrackerConfig, dt: float) -> np.ndarray:
    q = config.process_var
    scale = max(dt, 0.0) / config.process_ref_dt_s
    return np.diag([q, q, q, q, config.process_neck_var]) * scale


def transition(dt: float) -> np.ndarray:
    F = np.eye(DIM_X)
    F[0, 2] = F[1, 3] = dt
    return F


def measurement_var(camera: EquirectCamera, config: TrackerConfig, extent_px=None):
    """Keypoint noise variance (px^2) for a person whose neck-to-ankle length is extent_px:

        r = r_ref * clip((extent_px / e_ref)^2, r_min / r_ref, 1)

    r_ref = measurement_var_px2 (the reference code's 100 px^2), e_ref = measurement_ref_extent_px,
    r_min = measurement_min_var_px2, all scaled with the frame width. A pose model's keypoint error
    is a fraction of the person's size (COCO's OKS scales it by the object's scale), so a fixed
    10 px, right for a person 2.5 m away, is ten times a 12 m person's real error: their filter then
    barely listens to its measurements and lags a turn by metres. e_ref = 0 or an unknown extent:
    r_ref (the reference code)."""
    ps2 = pixel_scale(camera.width) ** 2
    r_ref = config.measurement_var_px2 * ps2
    if config.measurement_ref_extent_px <= 0 or extent_px is None:
        return r_ref
    e = np.asarray(extent_px, dtype=float)
    frac = np.clip((e / (config.measurement_ref_extent_px * pixel_scale(camera.width))) ** 2, 0.0, 1.0)
    r = np.maximum(r_ref * frac, min(config.measurement_min_var_px2 * ps2, r_ref))
    return np.where(np.isfinite(e) & (e > 0), r, r_ref)


def predicted_extent(camera: EquirectCamera, pose: Pose2D, x: np.ndarray) -> np.ndarray:
    """ankle_v - neck_v of h(x) for states x (..., 5): the extent R is sized from (both backends)."""
    z = observe_states(camera, pose, np.asarray(x, dtype=float))
    return z[..., 3] - z[..., 1]


def measurement_noise(camera: EquirectCamera, config: TrackerConfig, dims=FULL, extent_px: float | None = None) -> np.ndarray:
    return np.eye(len(dims)) * float(measurement_var(camera, config, extent_px))


def observe_states(camera: EquirectCamera, pose: Pose2D, states: np.ndarray) -> np.ndarray:
    """h(s) for states (..., 5) -> (..., 4) [neck_u, neck_v, ankle_u, ankle_v]."""
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    dx = states[..., 0] - pose.x
    dy = states[..., 1] - pose.y
    xr = c * dx + s * dy
    yr = -s * dx + c * dy
    out = np.empty(np.shape(xr) + (4,))
    out[..., 0], out[..., 1], out[..., 2], out[..., 3] = camera.observe(xr, yr, states[..., 4])
    return out


def _period(camera: EquirectCamera) -> float | None:
    return float(camera.width) if camera.wraps else None


def wrap_residual(a, b, is_u: np.ndarray, period: float | None) -> np.ndarray:
    """a - b with the u entries wrapped into [-W/2, W/2) (the paper's wrapped innovation)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if period is None:
        return d
    wrapped = np.mod(d + period / 2.0, period) - period / 2.0
    return np.where(is_u, wrapped, d)


def wrapped_mean(Z: np.ndarray, Wm: np.ndarray, is_u: np.ndarray, period: float | None) -> np.ndarray:
    """Weighted mean of sigma measurements Z (..., K, d) on the circle.

    Each u is first moved by +-W to within W/2 of the u of Z_0 (the projected mean), so points that
    fell on the other side of the seam count from the correct side; the mean is then wrapped into [0, W).
    """
    if period is None:
        return np.einsum("k,...kd->...d", Wm, Z)
    ref = Z[..., :1, :]
    Zu = ref + wrap_residual(Z, ref, is_u, period)
    mean = np.einsum("k,...kd->...d", Wm, Zu)
    return np.where(is_u, np.mod(mean, period), mean)


@dataclass
class MeasurementPrediction:
    """The unscented transform of the state through h for N tracks (full 4-vector).

    z (N, 4) predicted measurement, S (N, 4, 4) innovation covariance including R,
    Pxz (N, 5, 4) state-measurement cross covariance. Sub-blocks give the neck-only or ankle-only
    measurement exactly (R is diagonal).
    """

    z: np.ndarray
    S: np.ndarray
    Pxz: np.ndarray


def _safe_cholesky(A: np.ndarray) -> np.ndarray:
    """Batched lower Cholesky; a matrix that is not numerically positive definite is repaired."""
    A = 0.5 * (A + np.swapaxes(A, -1, -2))
    try:
        return np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(A)
        w = np.maximum(w, 1e-9)
        return np.linalg.cholesky((V * w[..., None, :]) @ np.swapaxes(V, -1, -2))


class BatchUKF:
    """The UKF maths for many tracks at once (numpy). Pure: states are passed in and returned."""

    def __init__(self, camera: EquirectCamera, config: TrackerConfig = TrackerConfig()):
        self.camera = camera
        self.config = config
        pts = sigma_points(config)
        self.Wm = pts.Wm
        self.Wc = pts.Wc
        self.lam = config.sigma_alpha**2 * (DIM_X + config.sigma_kappa) - DIM_X
        self.period = _period(camera)
        self.R = measurement_noise(camera, config)

    def predict(self, x: np.ndarray, P: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """x (N, 5), P (N, 5, 5) -> prior after dt seconds (closed form of the linear UT)."""
        F = transition(dt)
        x = x @ F.T
        P = F @ P @ F.T + process_noise(self.config, dt)
        return x, 0.5 * (P + np.swapaxes(P, -1, -2))

    def sigmas(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Merwe sigma points (N, 11, 5), ordered as filterpy's: x, x + L_k, x - L_k."""
        L = _safe_cholesky((DIM_X + self.lam) * P)
        cols = np.swapaxes(L, -1, -2)  # row k = k-th column of L = filterpy's U[k]
        return np.concatenate([x[:, None, :], x[:, None, :] + cols, x[:, None, :] - cols], axis=1)

    def predict_measurement(self, x: np.ndarray, P: np.ndarray, pose: Pose2D) -> MeasurementPrediction:
        X = self.sigmas(x, P)
        Z = observe_states(self.camera, pose, X)
        z = wrapped_mean(Z, self.Wm, IS_U, self.period)
        dz = wrap_residual(Z, z[:, None, :], IS_U, self.period)
        dx = X - x[:, None, :]
        dzw = dz * self.Wc[None, :, None]
        # sigma point 0 is the mean itself: its projection is h(x), the extent R is sized from
        r = measurement_var(self.camera, self.config, Z[:, 0, 3] - Z[:, 0, 1])
        r = r if np.shape(r) == (len(x),) else np.full(len(x), r)
        S = np.swapaxes(dzw, 1, 2) @ dz + r[:, None, None] * np.eye(DIM_Z)  # sum_k Wc_k dz_k dz_k^T + R
        Pxz = np.swapaxes(dx, 1, 2) @ dzw  # sum_k Wc_k dx_k dz_k^T
        return MeasurementPrediction(z, S, Pxz)

    def update(self, x: np.ndarray, P: np.ndarray, pred_z: np.ndarray, S: np.ndarray, Pxz: np.ndarray,
               z: np.ndarray, dims) -> tuple[np.ndarray, np.ndarray, float]:
        """One track's correction with measurement z on entries dims; returns x, P and d^2."""
        idx = list(dims)
        Ss = S[np.ix_(idx, idx)]
        y = wrap_residual(z, pred_z[idx], IS_U[idx], self.period)
        K = np.linalg.solve(Ss, Pxz[:, idx].T).T
        x = x + K @ y
        P = P - K @ Ss @ K.T
        d2 = float(y @ np.linalg.solve(Ss, y))
        return x, 0.5 * (P + P.T), d2


    def update_many(self, x: np.ndarray, P: np.ndarray, pred_z: np.ndarray, S: np.ndarray, Pxz: np.ndarray,
                    z: np.ndarray, dims) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`update` for K tracks observed on the same entries dims: x (K, 5), z (K, len(dims))."""
        idx = list(dims)
        Ss = S[:, idx][:, :, idx]
        y = wrap_residual(z, pred_z[:, idx], IS_U[idx], self.period)
        Pxz_s = Pxz[:, :, idx]
        K = np.swapaxes(np.linalg.solve(Ss, np.swapaxes(Pxz_s, -1, -2)), -1, -2)  # (K, 5, d)
        x = x + np.einsum("kij,kj->ki", K, y)
        P = P - K @ Ss @ np.swapaxes(K, -1, -2)
        d2 = np.einsum("ki,ki->k", y, np.linalg.solve(Ss, y[..., None])[..., 0])
        return x, 0.5 * (P + np.swapaxes(P, -1, -2)), d2


class FilterpyPersonUKF:
    """One person's filter as a filterpy UnscentedKalmanFilter with the wrap-around hooks.

    The reference backend: `residual_z` wraps u, `z_mean_fn` averages on the circle, the sigma
    points use `MerweScaledSigmaPoints(subtract=np.subtract)` (the state has no angle).
    """

    def __init__(self, camera: EquirectCamera, config: TrackerConfig, x0: np.ndarray, P0: np.ndarray):
        self.camera = camera
        self.config = config
        self.period = _period(camera)
        self.pose = Pose2D()
        self._dims = FULL
        self.kf = UnscentedKalmanFilter(
            dim_x=DIM_X, dim_z=DIM_Z, dt=config.process_ref_dt_s, hx=self._hx, fx=self._fx,
            points=sigma_points(config), z_mean_fn=self._z_mean, residual_z=self._residual_z,
        )
        self.kf.x = np.asarray(x0, dtype=float).copy()
        self.kf.P = np.asarray(P0, dtype=float).copy()
        self.kf.R = measurement_noise(camera, config)
        self.kf.sigmas_f = self.kf.points_fn.sigma_points(self.kf.x, self.kf.P)

    # filterpy hooks ----------------------------------------------------------------------------
    @staticmethod
    def _fx(s, dt):
        return transition(dt) @ s

    def _hx(self, s):
        return observe_states(self.camera, self.pose, np.asarray(s)[None, :])[0][list(self._dims)]

    def _z_mean(self, sigmas, Wm):
        return wrapped_mean(np.asarray(sigmas), Wm, IS_U[list(self._dims)], self.period)

    def _residual_z(self, a, b):
        return wrap_residual(a, b, IS_U[list(self._dims)], self.period)

    # filter ------------------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self.kf.x

    @property
    def P(self) -> np.ndarray:
        return self.kf.P

    def predict(self, dt: float) -> None:
        self.kf.Q = process_noise(self.config, dt)
        self.kf.predict(dt=dt)

    def predict_measurement(self, pose: Pose2D, dims=FULL) -> tuple[np.ndarray, np.ndarray]:
        """(z_mean, S) of the unscented transform of the current sigma points through h."""
        self.pose, self._dims = pose, tuple(dims)
        Z = np.array([self._hx(s) for s in self.kf.sigmas_f])
        R = measurement_noise(self.camera, self.config, dims, predicted_extent(self.camera, pose, self.kf.x))
        return unscented_transform(Z, self.kf.Wm, self.kf.Wc, R, self._z_mean, self._residual_z)

    def update(self, z: np.ndarray, pose: Pose2D, dims=FULL) -> None:
        self.pose, self._dims = pose, tuple(dims)
        R = measurement_noise(self.camera, self.config, dims, predicted_extent(self.camera, pose, self.kf.x))
        self.kf.update(np.asarray(z, dtype=float), R=R)
        # filterpy regenerates sigma points only in predict; a second update in one step needs fresh ones
        self.kf.sigmas_f = self.kf.points_fn.sigma_points(self.kf.x, self.kf.P)
