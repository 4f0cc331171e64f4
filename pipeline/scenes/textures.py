"""Procedural textures for the scene backgrounds (numpy + OpenCV, deterministic from a seed).

Every texture is a BGR uint8 tile that repeats, with its scale in pixels per metre. They carry
the texture the later visual yaw estimate needs: vertical edges (doors, shelves, windows,
posters) at the height of the horizon band, and non-repeating noise so that no two headings
look alike.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Texture:
    image: np.ndarray  # (h, w, 3) uint8 BGR, tiles seamlessly in u (walls) or both axes (ground)
    px_per_m: float


def value_noise(rng: np.random.Generator, h: int, w: int, cells: int, octaves: int = 3) -> np.ndarray:
    """(h, w) float32 in about [-1, 1]: octaves of smoothly interpolated random grids, tiling."""
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        n = max(2, cells * 2**o)
        grid = rng.uniform(-1, 1, size=(n, n)).astype(np.float32)
        # resize a 3 x 3 repeat and keep the middle: the result tiles seamlessly
        big = cv2.resize(np.tile(grid, (3, 3)), (3 * w, 3 * h), interpolation=cv2.INTER_CUBIC)[h : 2 * h, w : 2 * w]
        out += amp * big
        total += amp
        amp *= 0.5
    return out / total


def _shade(base_bgr, noise: np.ndarray, strength: float) -> np.ndarray:
    img = np.asarray(base_bgr, np.float32)[None, None, :] * (1.0 + strength * noise[..., None])
    return np.clip(img, 0, 255).astype(np.uint8)


def _rand_colour(rng, lo=40, hi=220) -> tuple[int, int, int]:
    return tuple(int(c) for c in rng.integers(lo, hi, size=3))


def tiled_floor(rng, tile_m: float = 0.6, ppm: float = 80.0, size: int = 480) -> Texture:
    """Ceramic tiles: per-tile tone, dark grout lines, fine noise."""
    n = int(round(size / (tile_m * ppm)))
    cell = size // n
    base = np.array(_rand_colour(rng, 120, 200), np.float32)
    tones = rng.uniform(0.85, 1.1, size=(n, n)).astype(np.float32)
    tone = cv2.resize(tones, (n * cell, n * cell), interpolation=cv2.INTER_NEAREST)
    img = base[None, None, :] * tone[..., None] * (1.0 + 0.12 * value_noise(rng, n * cell, n * cell, 8, 4)[..., None])
    # thin grout: right under the camera a 1 cm line spans a hundred panorama rows
    img[::cell, :] *= 0.6
    img[:, ::cell] *= 0.6
    return Texture(np.clip(img, 0, 255).astype(np.uint8), n * cell / (n * tile_m))


def paving(rng, ppm: float = 80.0, size: int = 512) -> Texture:
    """Outdoor paving: offset bricks 0.4 x 0.2 m, stone tones, dirt noise."""
    bw, bh = int(0.4 * ppm), int(0.2 * ppm)
    nx, ny = size // bw, size // bh
    w, h = nx * bw, ny * bh
    img = np.zeros((h, w, 3), np.float32)
    base = np.array(_rand_colour(rng, 90, 160), np.float32)
    for j in range(ny):
        off = (bw // 2) * (j % 2)
        for i in range(nx + 1):
            x0 = (i * bw + off) % w
            c = base * rng.uniform(0.75, 1.2) + rng.uniform(-12, 12, size=3)
            xs = (np.arange(x0, x0 + bw) % w)
            img[j * bh : (j + 1) * bh, xs] = c
    img *= 1.0 + 0.18 * value_noise(rng, h, w, 6, 4)[..., None]
    img[::bh, :] *= 0.55
    for j in range(ny):
        off = (bw // 2) * (j % 2)
        img[j * bh : (j + 1) * bh, off::bw] *= 0.55
    return Texture(np.clip(img, 0, 255).astype(np.uint8), w / (nx * 0.4))


def wall(rng, length_m: float, height_m: float, ppm: float = 64.0, shelves: bool = True) -> Texture:
    """An indoor wall: paint with faint noise, baseboard, doors, framed posters, book shelves."""
    w, h = int(round(length_m * ppm)), int(round(height_m * ppm))
    img = _shade(_rand_colour(rng, 150, 235), value_noise(rng, h, w, max(2, int(length_m)), 3), 0.06).astype(np.float32)
    z = lambda m: int(round(h - m * ppm))  # height m above the floor -> row
    x = 0.3
    while x < length_m - 1.2:
        kind = rng.choice(["door", "poster", "shelf", "gap"], p=[0.2, 0.35, 0.3 if shelves else 0.0, 0.15 if shelves else 0.45])
        if kind == "door":
            dw = 0.9
            c = np.array(_rand_colour(rng, 50, 170), np.float32)
            x0, x1 = int(x * ppm), int((x + dw) * ppm)
            img[z(2.1) : z(0.0), x0:x1] = c
            img[z(2.1) : z(2.1) + 3, x0 - 3 : x1 + 3] = c * 0.5  # frame
            img[z(2.1) : z(0.0), x0 - 3 : x0] = c * 0.5
            img[z(2.1) : z(0.0), x1 : x1 + 3] = c * 0.5
            hx = x1 - int(0.1 * ppm)
            img[z(1.05) : z(0.95), hx - 3 : hx] = (200, 200, 210)
            x += dw + rng.uniform(0.3, 1.0)
        elif kind == "poster":
            pw, ph = rng.uniform(0.5, 1.2), rng.uniform(0.5, 0.9)
            z0 = rng.uniform(1.1, 1.5)
            x0, x1 = int(x * ppm), int((x + pw) * ppm)
            r0, r1 = z(z0 + ph), z(z0)
            img[r0 - 3 : r1 + 3, x0 - 3 : x1 + 3] = _rand_colour(rng, 10, 60)
            pat = rng.integers(0, 255, size=(int(rng.integers(2, 6)), int(rng.integers(2, 6)), 3)).astype(np.float32)
            img[r0:r1, x0:x1] = cv2.resize(pat, (x1 - x0, r1 - r0), interpolation=cv2.INTER_NEAREST)
            x += pw + rng.uniform(0.3, 1.0)
        elif kind == "shelf":
            sw = rng.uniform(1.0, 2.0)
            x0, x1 = int(x * ppm), int((x + sw) * ppm)
            wood = np.array(_rand_colour(rng, 60, 140), np.float32)
            img[z(2.0) : z(0.0), x0:x1] = wood * 0.6
            for top in (0.4, 0.8, 1.2, 1.6, 2.0):
                img[z(top) : z(top) + 3, x0:x1] = wood
                xb = x0 + 3
                while xb < x1 - 6:
                    bwid = int(rng.integers(3, 9))
                    bh = rng.uniform(0.2, 0.34)
                    img[z(top - 0.38 + bh) : z(top - 0.38), xb : min(x1 - 3, xb + bwid)] = _rand_colour(rng, 30, 230)
                    xb += bwid + int(rng.integers(0, 2))
            x += sw + rng.uniform(0.3, 1.0)
        else:
            x += rng.uniform(0.5, 1.5)
    img[z(0.1) :, :] = np.array(_rand_colour(rng, 30, 90), np.float32)  # baseboard
    return Texture(np.clip(img, 0, 255).astype(np.uint8), ppm)


def ceiling(rng, ppm: float = 40.0, size: int = 480) -> Texture:
    """Suspended ceiling: off-white panels 0.6 m with bright light panels."""
    cell = int(0.6 * ppm)
    n = size // cell
    img = np.full((n * cell, n * cell, 3), 215, np.float32)
    img *= 1.0 + 0.04 * value_noise(rng, n * cell, n * cell, 4, 2)[..., None]
    for i in range(n):
        for j in range(n):
            if rng.random() < 0.15:
                img[i * cell + 2 : (i + 1) * cell - 2, j * cell + 2 : (j + 1) * cell - 2] = 252
    img[::cell, :] *= 0.7
    img[:, ::cell] *= 0.7
    return Texture(np.clip(img, 0, 255).astype(np.uint8), ppm)


def facade(rng, length_m: float, height_m: float, ppm: float = 24.0) -> Texture:
    """A building front: rendered wall colour, a grid of windows with frames, a shop floor."""
    w, h = int(round(length_m * ppm)), int(round(height_m * ppm))
    img = _shade(_rand_colour(rng, 90, 220), value_noise(rng, h, w, max(2, int(length_m / 3)), 3), 0.08).astype(np.float32)
    floor_h = rng.uniform(2.8, 3.4)
    win_w, win_h = rng.uniform(0.9, 1.6), rng.uniform(1.2, 1.8)
    pitch = win_w + rng.uniform(0.8, 2.0)
    glass = np.array(_rand_colour(rng, 30, 90), np.float32)
    frame = np.array(_rand_colour(rng, 150, 250), np.float32)
    z = lambda m: int(round(h - m * ppm))
    # shop windows and doors on the ground floor: big dark panes
    xs = 0.5
    while xs < length_m - 2.5:
        sw = rng.uniform(1.5, 3.5)
        img[z(2.6) : z(0.2), int(xs * ppm) : int((xs + sw) * ppm)] = glass * rng.uniform(0.6, 1.2)
        img[z(2.9) : z(2.6), int(xs * ppm) : int((xs + sw) * ppm)] = _rand_colour(rng, 20, 240)  # sign
        xs += sw + rng.uniform(0.6, 2.0)
    level = 1
    while (level + 1) * floor_h < height_m:
        zb = level * floor_h + 0.9
        x = pitch / 2
        while x + win_w < length_m:
            r0, r1, c0, c1 = z(zb + win_h), z(zb), int(x * ppm), int((x + win_w) * ppm)
            img[r0 - 2 : r1 + 2, c0 - 2 : c1 + 2] = frame
            img[r0:r1, c0:c1] = glass * rng.uniform(0.7, 1.5)
            img[r0:r1, (c0 + c1) // 2] = frame
            x += pitch
        level += 1
    return Texture(np.clip(img, 0, 255).astype(np.uint8), ppm)


def sky(rng, width: int = 1440, height: int = 360) -> np.ndarray:
    """Sky over 360 deg azimuth x 90 deg elevation (row 0 = zenith): gradient and clouds."""
    el = np.linspace(1.0, 0.0, height, dtype=np.float32)[:, None]
    top, horizon = np.array([200, 140, 70], np.float32), np.array([235, 215, 195], np.float32)
    img = horizon[None, None] + (top - horizon)[None, None] * (el[..., None] ** 0.6)
    img = np.broadcast_to(img, (height, width, 3)).copy()
    clouds = np.clip(value_noise(rng, height, width, 6, 4) * 1.8 - 0.2, 0, 1)[..., None]
    img = img * (1 - 0.8 * clouds) + 245 * 0.8 * clouds
    return np.clip(img, 0, 255).astype(np.uint8)


def solid(rng, base, ppm: float = 40.0, size: int = 128, stripes: bool = False) -> Texture:
    """Clutter material (cabinet, car, hedge): a colour with noise, optionally panel lines."""
    img = _shade(base, value_noise(rng, size, size, 4, 3), 0.15).astype(np.float32)
    if stripes:
        img[:: size // 4, :] *= 0.5
        img[:, :: size // 3] *= 0.6
    return Texture(np.clip(img, 0, 255).astype(np.uint8), ppm)


def blurred(t: Texture, sigma: float) -> Texture:
    """A pre-filtered copy for far surfaces (a poor man's mipmap: far floors do not shimmer)."""
    p = int(3 * sigma) + 1
    big = np.pad(t.image, ((p, p), (p, p), (0, 0)), mode="wrap")  # the tile repeats: blur across its edges
    return Texture(np.ascontiguousarray(cv2.GaussianBlur(big, (0, 0), sigma)[p:-p, p:-p]), t.px_per_m)
