"""Pinhole views cut from an equirectangular panorama (the MPLT baseline's four cameras).

View k looks at yaw ψ_k = k · 360°/n (k = 0 forward, then to the left: θ > 0 is left), level, from
the camera centre (0, 0, h). Its axes in the robot frame:

    forward d = (cos ψ, sin ψ, 0),  right r = (sin ψ, −cos ψ, 0),  down = (0, 0, −1)

With a w × H_v view spanning fov = 360°/n horizontally, f = (w / 2) / tan(fov / 2) (square
pixels), principal point (w/2, H_v/2):

    pixel (u, v)  ->  ray  d + ((u − c_u)/f) r + ((v − c_v)/f) down
    point P       ->  (X_c, Y_c, Z_c) = ((P − C)·r, (P − C)·down, (P − C)·d),
                      u = c_u + f X_c / Z_c,  v = c_v + f Y_c / Z_c

The view image is the panorama resampled along those rays (cv2.remap with BORDER_WRAP on
precomputed maps, so the back view, which straddles the seam, is whole).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..camera import EquirectCamera


@dataclass(frozen=True)
class PerspectiveView:
    yaw_deg: float
    width: int
    height: int
    fov_deg: float
    camera_height_m: float

    @property
    def focal_px(self) -> float:
        return (self.width / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = math.radians(self.yaw_deg)
        return (np.array([math.cos(p), math.sin(p), 0.0]), np.array([math.sin(p), -math.cos(p), 0.0]),
                np.array([0.0, 0.0, -1.0]))

    def rays(self, u, v) -> np.ndarray:
        """Pixel(s) -> ray directions (..., 3) in the robot frame (not normalised)."""
        d, r, down = self.axes
        f = self.focal_px
        a = (np.asarray(u, dtype=float) - self.width / 2.0) / f
        b = (np.asarray(v, dtype=float) - self.height / 2.0) / f
        return d + a[..., None] * r + b[..., None] * down

    def pixel_to_bearing(self, u, v):
        """View pixel(s) -> (θ, φ) degrees, the panorama's bearing convention."""
        ray = self.rays(u, v)
        theta = np.degrees(np.arctan2(ray[..., 1], ray[..., 0]))
        phi = np.degrees(np.arctan2(ray[..., 2], np.hypot(ray[..., 0], ray[..., 1])))
        return theta, phi

    def project(self, x, y, z):
        """3D point(s) in the robot frame -> (u, v, depth Z_c) in this view; Z_c <= 0 is behind."""
        d, r, down = self.axes
        rel = np.stack(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float),
                                           np.asarray(z, float) - self.camera_height_m), axis=-1)
        zc, xc, yc = rel @ d, rel @ r, rel @ down
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.width / 2.0 + self.focal_px * xc / zc
            v = self.height / 2.0 + self.focal_px * yc / zc
        return u, v, zc

    def point_at_depth(self, u, v, depth):
        """The 3D point on the ray of pixel (u, v) at optical depth Z_c = depth."""
        return np.array([0.0, 0.0, self.camera_height_m]) + np.asarray(depth, float)[..., None] * self.rays(u, v)


def person_from_box(view: PerspectiveView, box, person_height_m: float) -> tuple[float, float]:
    """MPLT's pinhole localisation: (x, y) of a person from the box centre and a constant height.

    Z_c = f · H_person / (v1 − v0): a standing person is parallel to the image plane of a level
    camera, so her image height is exactly f H / Z_c; the box centre is the image of her middle.
    """
    u0, v0, u1, v1 = box
    h_px = max(v1 - v0, 1e-6)
    depth = view.focal_px * person_height_m / h_px
    p = view.point_at_depth((u0 + u1) / 2.0, (v0 + v1) / 2.0, depth)
    return float(p[0]), float(p[1])


@dataclass
class PanoramaSplitter:
    """n level pinhole views covering 360° without overlap, and their remap tables."""

    camera: EquirectCamera
    n_views: int = 4
    views: list[PerspectiveView] = field(init=False)
    _maps: list[tuple[np.ndarray, np.ndarray]] = field(init=False, repr=False)

    def __post_init__(self):
        w = int(round(self.camera.width / self.n_views))
        fov = 360.0 / self.n_views
        self.views = [PerspectiveView(k * fov, w, self.camera.height, fov, self.camera.height_m) for k in range(self.n_views)]
        self._maps = []
        for view in self.views:
            vv, uu = np.mgrid[0 : view.height, 0 : view.width].astype(float)
            theta, phi = view.pixel_to_bearing(uu + 0.5, vv + 0.5)  # pixel centres
            ue, ve = self.camera.bearing_to_pixel(theta, phi)
            # remap samples at integer coordinates = pixel centres of the panorama
            self._maps.append(((ue - 0.5).astype(np.float32), (ve - 0.5).astype(np.float32)))

    def split(self, frame: np.ndarray) -> list[np.ndarray]:
        """The panorama -> n view images (H x W/n x 3 each)."""
        return [cv2.remap(frame, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP) for mx, my in self._maps]

    def to_panorama(self, k: int, u, v):
        """View-k pixel(s) -> panorama pixel(s) (u in [0, W))."""
        theta, phi = self.views[k].pixel_to_bearing(u, v)
        return self.camera.bearing_to_pixel(theta, phi)
