"""Equirectangular camera model (paper, section 3.3, eq. 2-4).

Conventions (DESIGN.md): pixel (u, v), u right, v down; bearing theta (azimuth, degrees, 0 at the
centre column = robot forward, positive to the left) and phi (elevation, degrees, positive up).
Robot frame x forward, y left, z up, origin on the ground under the camera.

    theta = FoV_H/2 - FoV_H/W * u       (paper: 180 - FoV_H/W * u, the same for FoV_H = 360)
    phi   = FoV_V/2 - FoV_V/H * v       (paper: 90  - FoV_V/H * v, the same for FoV_V = 180)
    rho   = (h - k) / tan(-phi_ankle)   ground distance of the ankle midpoint, ankle height k
    h_N   = h + rho * tan(phi_neck)     neck height
    X, Y  = rho cos(theta), rho sin(theta)

The inverse, 3D point -> pixel, is what the tracker's observation model uses: the ankle midpoint
of a person at (x, y) is the point (x, y, k), the neck is (x, y, h_N).

All functions take scalars or numpy arrays and return float arrays (NaN where undefined, e.g. an
"ankle" at or above the horizon has no ground position).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import CameraConfig
from .errors import FrameSizeError

# Smallest frame we accept: below this a person cannot be a handful of pixels.
MIN_FRAME_SIDE = 16
# A frame may be squeezed (e.g. 16:9 from a full sphere) but not beyond this ratio between
# horizontal and vertical degrees per pixel.
MAX_PIXEL_ASPECT = 2.0


def check_frame_size(width: int, height: int, config: CameraConfig = CameraConfig()) -> None:
    """Raise FrameSizeError when a W x H frame cannot span the configured FoV."""
    if width < MIN_FRAME_SIDE or height < MIN_FRAME_SIDE:
        raise FrameSizeError(
            f"frame is {width}x{height} px; at least {MIN_FRAME_SIDE}x{MIN_FRAME_SIDE} is needed"
        )
    aspect = (config.fov_h_deg / width) / (config.fov_v_deg / height)
    if not (1.0 / MAX_PIXEL_ASPECT <= aspect <= MAX_PIXEL_ASPECT):
        expect_w = round(height * config.fov_h_deg / config.fov_v_deg)
        raise FrameSizeError(
            f"frame is {width}x{height} px, which does not fit a {config.fov_h_deg:g}x"
            f"{config.fov_v_deg:g} deg field of view (expected about {expect_w}x{height}); "
            "set the camera FoV to match the video"
        )


@dataclass(frozen=True)
class EquirectCamera:
    """The camera model for one frame size. Pure: no state beyond its parameters."""

    width: int
    height: int
    fov_h_deg: float = 360.0
    fov_v_deg: float = 180.0
    height_m: float = 1.2
    ankle_height_m: float = 0.10

    @classmethod
    def for_frame(cls, width: int, height: int, config: CameraConfig = CameraConfig()) -> "EquirectCamera":
        """Validated constructor: raises FrameSizeError for a frame that does not fit the FoV."""
        check_frame_size(width, height, config)
        return cls(width, height, config.fov_h_deg, config.fov_v_deg, config.height_m, config.ankle_height_m)

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def wraps(self) -> bool:
        """True when column W is column 0 (a full 360 deg panorama)."""
        return self.fov_h_deg >= 360.0

    @property
    def deg_per_px_u(self) -> float:
        return self.fov_h_deg / self.width

    @property
    def deg_per_px_v(self) -> float:
        return self.fov_v_deg / self.height

    # -- pixel <-> bearing (eq. 2, first two terms) --------------------------------------------
    def pixel_to_bearing(self, u, v):
        """(u, v) px -> (theta, phi) deg."""
        return self.azimuth(u), self.elevation(v)

    def azimuth(self, u):
        """Column u px -> theta deg (pixel_to_bearing's first half)."""
        theta = self.fov_h_deg / 2.0 - self.deg_per_px_u * np.asarray(u, dtype=float)
        return wrap_deg(theta) if self.wraps else theta

    def elevation(self, v):
        """Row v px -> phi deg (pixel_to_bearing's second half)."""
        return self.fov_v_deg / 2.0 - self.deg_per_px_v * np.asarray(v, dtype=float)

    def bearing_to_pixel(self, theta, phi):
        """(theta, phi) deg -> (u, v) px; u in [0, W) on a wrapping panorama."""
        return self._column(theta), self._row(phi)

    def _column(self, theta):
        u = (self.fov_h_deg / 2.0 - np.asarray(theta, dtype=float)) / self.deg_per_px_u
        if self.wraps:
            u = np.mod(u, self.width)
            u = u - self.width * (u >= self.width)  # np.mod(-1e-14, W) rounds up to exactly W
        return u

    def _row(self, phi):
        return (self.fov_v_deg / 2.0 - np.asarray(phi, dtype=float)) / self.deg_per_px_v

    # -- ground position and neck height (eq. 2-4) ---------------------------------------------
    def ground_distance(self, v_ankle):
        """rho = (h - k) / tan(-phi_ankle); NaN at or above the horizon."""
        down = np.tan(np.radians(-self.elevation(v_ankle)))
        return np.divide(self.height_m - self.ankle_height_m, down, out=np.full_like(down, np.nan), where=down > 0)

    def ground_position(self, u_ankle, v_ankle):
        """Ankle midpoint pixel -> (x, y) m in the robot frame (eq. 4); NaN where undefined."""
        rho = self.ground_distance(v_ankle)
        t = np.radians(self.azimuth(u_ankle))
        return rho * np.cos(t), rho * np.sin(t)

    def neck_height(self, rho, v_neck):
        """h_N = h + rho * tan(phi_neck) (eq. 3)."""
        return self.height_m + np.asarray(rho, dtype=float) * np.tan(np.radians(self.elevation(v_neck)))

    # -- 3D -> pixel (the inverse, for the tracker's observation model) ------------------------
    def project(self, x, y, z):
        """A point (x, y, z) m in the robot frame -> (u, v) px."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        z = np.asarray(z, dtype=float)
        rho = np.hypot(x, y)
        theta = np.degrees(np.arctan2(y, x))
        phi = np.degrees(np.arctan2(z - self.height_m, rho))
        return self.bearing_to_pixel(theta, phi)

    def observe(self, x, y, neck_height):
        """Person at (x, y) with neck height h_N -> (neck_u, neck_v, ankle_u, ankle_v) px: `project`
        of the neck and of the ankle point, sharing what they have in common (rho, theta and so
        the column: neck_u == ankle_u), the same numbers at half the cost (the tracker's hot path)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        rho = np.hypot(x, y)
        u = self._column(np.degrees(np.arctan2(y, x)))
        nv = self._row(np.degrees(np.arctan2(np.asarray(neck_height, dtype=float) - self.height_m, rho)))
        av = self._row(np.degrees(np.arctan2(np.asarray(self.ankle_height_m, dtype=float) - self.height_m, rho)))
        return u, nv, u.copy(), av

    def person_from_pixels(self, neck, ankle):
        """Neck and ankle-midpoint pixels -> (x, y, h_N), the paper's 3D person; NaN if undefined."""
        x, y = self.ground_position(ankle[0], ankle[1])
        rho = np.hypot(x, y)
        return x, y, self.neck_height(rho, neck[1])


def wrap_deg(angle):
    """Angle in degrees -> (-180, 180]."""
    a = np.mod(np.asarray(angle, dtype=float) + 180.0, 360.0) - 180.0
    return np.where(a == -180.0, 180.0, a)
