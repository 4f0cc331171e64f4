"""Equirectangular frames with real person pixels, made from ordinary photos.

A photo is treated as a pinhole camera with horizontal field of view `hfov_deg`, looking at
bearing `bearing_deg` (DESIGN.md convention: 0 = forward, positive to the left) and elevation
`elevation_deg`, and reprojected onto the sphere:

    ray(u, v) = (cos phi cos theta, cos phi sin theta, sin phi)        panorama pixel -> ray
    x_c = ray . right,  y_c = ray . down,  z_c = ray . forward             camera coordinates
    photo pixel = (c_x + f x_c / z_c, c_y + f y_c / z_c),  f = (w/2) / tan(hfov/2)

A smaller hfov makes smaller (farther-looking) people. `anchor_x` puts that photo column, rather
than the centre, at the bearing: a person can be stood exactly on the 0/360 seam. The forward map
`PlacedPhoto.to_panorama` carries photo keypoints into the panorama (reference positions for
recall measurements). This is the default input of `panotrack detect` and `bench-detect`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..camera import EquirectCamera
from ..detection.model_store import FETCH_HINT, assets_dir
from ..errors import InputError
from ..wrap import du_wrap


@dataclass(frozen=True)
class PhotoPlacement:
    bearing_deg: float
    hfov_deg: float
    elevation_deg: float = 0.0
    anchor_x: float | None = None  # photo column placed at bearing_deg (None: the centre)


@dataclass(frozen=True)
class PlacedPhoto:
    """One photo on the sphere: its pinhole camera and rotation."""

    name: str
    photo_size: tuple[int, int]  # (w, h)
    placement: PhotoPlacement
    camera: EquirectCamera

    @property
    def focal_px(self) -> float:
        return (self.photo_size[0] / 2.0) / np.tan(np.radians(self.placement.hfov_deg) / 2.0)

    @property
    def centre_bearing_deg(self) -> float:
        p = self.placement
        if p.anchor_x is None:
            return p.bearing_deg
        return p.bearing_deg + float(np.degrees(np.arctan((p.anchor_x - self.photo_size[0] / 2.0) / self.focal_px)))

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forward, right, down) unit vectors of the photo's camera in the robot frame."""
        t = np.radians(self.centre_bearing_deg)
        e = np.radians(self.placement.elevation_deg)
        fwd = np.array([np.cos(e) * np.cos(t), np.cos(e) * np.sin(t), np.sin(e)])
        right = np.array([np.sin(t), -np.cos(t), 0.0])
        down = np.cross(fwd, right)  # x fwd, y left, z up: fwd x right points down
        return fwd, right, down

    def to_panorama(self, xs, ys) -> tuple[np.ndarray, np.ndarray]:
        """Photo pixels -> panorama pixels (u in [0, W))."""
        fwd, right, down = self.basis()
        cx, cy = self.photo_size[0] / 2.0, self.photo_size[1] / 2.0
        f = self.focal_px
        xs = np.asarray(xs, dtype=float)[..., None]
        ys = np.asarray(ys, dtype=float)[..., None]
        ray = fwd + (xs - cx) / f * right + (ys - cy) / f * down
        theta = np.degrees(np.arctan2(ray[..., 1], ray[..., 0]))
        phi = np.degrees(np.arctan2(ray[..., 2], np.hypot(ray[..., 0], ray[..., 1])))
        return self.camera.bearing_to_pixel(theta, phi)

    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """Panorama columns (wrapping) and rows the photo covers: the span of its border's image
        plus a margin (the whole frame when the photo comes near a pole or is very wide)."""
        W, H = self.camera.width, self.camera.height
        half_v = float(np.degrees(np.arctan(self.photo_size[1] / 2.0 / self.focal_px)))
        if self.placement.hfov_deg >= 150.0 or abs(self.placement.elevation_deg) + half_v >= 75.0:
            return np.arange(W), np.arange(H)
        w, h = self.photo_size
        t = np.linspace(0.0, 1.0, 64)
        xs = np.concatenate([t * w, t * w, np.zeros_like(t), np.full_like(t, w)])
        ys = np.concatenate([np.zeros_like(t), np.full_like(t, h), t * h, t * h])
        us, vs = self.to_panorama(xs, ys)
        uc, _ = self.to_panorama(w / 2.0, h / 2.0)
        d = du_wrap(us, uc, W)
        margin = 4
        lo, hi = int(np.floor(uc + d.min())) - margin, int(np.ceil(uc + d.max())) + margin
        if hi - lo >= W:
            cols = np.arange(W)
        else:
            cols = np.arange(lo, hi + 1) % W
        rows = np.arange(max(0, int(vs.min()) - margin), min(H, int(np.ceil(vs.max())) + margin + 1))
        return cols, rows

    def remap_tables(self, cols: np.ndarray | None = None, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """cv2.remap tables: for every panorama pixel (of the given columns and rows; default all)
        the photo pixel it shows (-1 = behind the camera)."""
        W, H = self.camera.width, self.camera.height
        u = (np.arange(W) if cols is None else cols).astype(np.float32) + 0.5
        v = (np.arange(H) if rows is None else rows).astype(np.float32) + 0.5
        theta, phi = self.camera.pixel_to_bearing(u[None, :], v[:, None])
        theta, phi = np.radians(theta), np.radians(phi)
        cphi = np.cos(phi)
        ray = np.stack(np.broadcast_arrays(cphi * np.cos(theta), cphi * np.sin(theta), np.sin(phi)), axis=-1)
        fwd, right, down = self.basis()
        z = ray @ fwd
        f = self.focal_px
        with np.errstate(divide="ignore", invalid="ignore"):
            px = self.photo_size[0] / 2.0 + f * (ray @ right) / z - 0.5
            py = self.photo_size[1] / 2.0 + f * (ray @ down) / z - 0.5
        behind = z <= 1e-6
        px[behind] = -1.0
        py[behind] = -1.0
        return px.astype(np.float32), py.astype(np.float32)


@dataclass
class Panorama:
    image: np.ndarray  # H x W x 3 BGR
    photos: list[PlacedPhoto] = field(default_factory=list)

    @property
    def camera(self) -> EquirectCamera:
        return EquirectCamera(self.image.shape[1], self.image.shape[0])


def background(width: int, height: int, seed: int = 0) -> np.ndarray:
    """A plain room: lighter walls above the horizon, a darker floor, smooth low-contrast blotches."""
    rng = np.random.default_rng(seed)
    grey = rng.integers(0, 40, size=(12, 24, 1), dtype=np.int16)
    tint = rng.integers(0, 8, size=(12, 24, 3), dtype=np.int16)
    coarse = (grey + tint).astype(np.uint8)
    img = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC).astype(np.int16)
    rows = np.linspace(0.0, 1.0, height)[:, None, None]
    base = np.where(rows < 0.5, 165, 95)
    return np.clip(img + base, 0, 255).astype(np.uint8)


def place_photos(
    photos: list[tuple[str, np.ndarray, PhotoPlacement]], width: int = 1920, height: int = 960, seed: int = 0
) -> Panorama:
    """Paint each (name, photo, placement) onto a background, later ones on top."""
    cam = EquirectCamera(width, height)
    pano = background(width, height, seed)
    placed: list[PlacedPhoto] = []
    for name, photo, placement in photos:
        p = PlacedPhoto(name, (photo.shape[1], photo.shape[0]), placement, cam)
        cols, rows = p.window()
        mx, my = p.remap_tables(cols, rows)
        inside = (mx >= 0) & (my >= 0) & (mx <= photo.shape[1] - 1) & (my <= photo.shape[0] - 1)
        warped = cv2.remap(photo, mx, my, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        patch = pano[rows[:, None], cols[None, :]]
        patch[inside] = warped[inside]
        pano[rows[:, None], cols[None, :]] = patch
        placed.append(p)
    return Panorama(pano, placed)


def load_asset(name: str) -> np.ndarray:
    path = Path(assets_dir()) / name
    img = cv2.imread(str(path))
    if img is None:
        raise InputError(f"sample photo {path} is missing; {FETCH_HINT}")
    return img


# Column of the second person from the left in ultralytics' bus.jpg (810 px wide): the default
# sample stands that person on the seam.
BUS_SEAM_PERSON_X = 285.0


def default_placements() -> list[tuple[str, PhotoPlacement]]:
    """bus.jpg near (ahead), on the seam (behind) and far (to the right); zidane.jpg to the left."""
    return [
        ("bus.jpg", PhotoPlacement(bearing_deg=0.0, hfov_deg=55.0)),
        ("bus.jpg", PhotoPlacement(bearing_deg=180.0, hfov_deg=45.0, anchor_x=BUS_SEAM_PERSON_X)),
        ("bus.jpg", PhotoPlacement(bearing_deg=-90.0, hfov_deg=22.0)),
        ("zidane.jpg", PhotoPlacement(bearing_deg=85.0, hfov_deg=70.0)),
    ]


def default_sample(width: int = 1920, height: int = 960) -> Panorama:
    """The project's own test panorama (needs the assets `panotrack model fetch` provisions)."""
    cache: dict[str, np.ndarray] = {}
    items = []
    for name, placement in default_placements():
        if name not in cache:
            cache[name] = load_asset(name)
        items.append((name, cache[name], placement))
    return place_photos(items, width, height)
