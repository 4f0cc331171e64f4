"""Scene backgrounds: a textured world (floor, walls or building fronts, clutter, ceiling or sky)
rendered into the equirectangular panorama by ray casting, with a depth buffer.

The panorama's rays are separable: column c has azimuth theta_c (robot frame), row r has
elevation phi_r. A ray leaves the camera at C = (x_r, y_r, h) with horizontal direction
alpha_c = theta_c + yaw, and at horizontal distance t it is at height z = h + t tan(phi_r). So
every vertical surface needs one 2D ray/segment intersection per column (t_c), and a pixel hits
it where z lies within the surface's height range; the floor is hit at t = h / -tan(phi_r), the
ceiling at t = (H_c - h) / tan(phi_r). All texture lookups become one cv2.remap from an atlas.

Geometry keeps clear of the people: walls and clutter stand outside the bounding box of every
trajectory (plus a margin), so the segment from the camera to a person, which lies inside that
convex box, never crosses them, and the ground truth's `visible` flag only needs people
(occlusion.py). The depth buffer is still used when people are drawn (render.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..camera import EquirectCamera
from . import textures as tx
from .script import Scene

FAR = np.float32(1e6)  # depth of the sky
PERSON_MARGIN_M = 0.6  # walls and clutter stay this far beyond every trajectory


@dataclass(frozen=True)
class Tile:
    """One texture in the atlas."""

    x0: int
    y0: int
    w: int
    h: int
    px_per_m: float


@dataclass(frozen=True)
class Segment:
    """A vertical rectangle over the ground segment p0 -> p1, heights z0..z1 (a wall, a facade)."""

    p0: tuple[float, float]
    p1: tuple[float, float]
    z0: float
    z1: float
    tile: int
    offset_m: float = 0.0  # where along its texture the segment starts (shared textures)


@dataclass(frozen=True)
class Block:
    """A solid axis-aligned box standing on the ground (cabinet, car, bench, tree canopy)."""

    x0: float
    y0: float
    x1: float
    y1: float
    z0: float
    z1: float
    tile: int


@dataclass
class Environment:
    kind: str  # "indoor" | "outdoor"
    atlas: np.ndarray
    tiles: list[Tile]
    segments: list[Segment]
    blocks: list[Block]
    floor_tiles: tuple[int, int, int]  # near (< 4 m), mid (< 9 m), far: pre-blurred copies
    ceiling_height: float | None = None
    ceiling_tile: int | None = None
    sky_tile: int | None = None
    bounds: tuple[float, float, float, float] = (0, 0, 0, 0)  # the people's box (x0, y0, x1, y1)
    notes: dict = field(default_factory=dict)


class _AtlasBuilder:
    """Textures stacked into one atlas, top to bottom; `extending` continues a built one."""

    def __init__(self):
        self.images: list[tuple[int, np.ndarray]] = []  # (top row, pixels)
        self.tiles: list[Tile] = []
        self.y = 0

    @classmethod
    def extending(cls, env: "Environment") -> "_AtlasBuilder":
        """A builder whose atlas starts as env's (same tiles, same rows): added tiles go below."""
        ab = cls()
        ab.images.append((0, env.atlas))
        ab.tiles = list(env.tiles)
        ab.y = env.atlas.shape[0]
        return ab

    def add(self, img: np.ndarray, px_per_m: float) -> int:
        h, w = img.shape[:2]
        self.tiles.append(Tile(0, self.y, w, h, px_per_m))
        # two wrapped columns and rows past the tile: a bilinear lookup at x in [w-1, w) blends
        # column w-1 with column 0, as a repeating texture should
        self.images.append((self.y, np.pad(img, ((0, 2), (0, 2), (0, 0)), mode="wrap")))
        self.y += h + 4
        return len(self.tiles) - 1

    def build(self) -> np.ndarray:
        w = max(im.shape[1] for _, im in self.images)
        atlas = np.zeros((self.y, w, 3), np.uint8)
        for y0, im in self.images:
            atlas[y0 : y0 + im.shape[0], : im.shape[1]] = im
        return atlas


def trajectory_bounds(scene: Scene, step_s: float = 0.25) -> tuple[float, float, float, float]:
    """World box holding every person's and the robot's ground position over the scene."""
    ts = np.arange(0.0, scene.duration_s + step_s, step_s)
    pts = [p.path.position(t) for p in scene.people for t in ts]
    pts += [scene.robot.pose(t)[:2] for t in ts]
    a = np.asarray(pts, dtype=float)
    return float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 0].max()), float(a[:, 1].max())


def build_environment(scene: Scene) -> Environment:
    """The scene's world, deterministic from its seed and name."""
    rng = np.random.default_rng([scene.seed, sum(map(ord, scene.name)), 17])
    bx0, by0, bx1, by1 = trajectory_bounds(scene)
    bx0, by0, bx1, by1 = bx0 - PERSON_MARGIN_M, by0 - PERSON_MARGIN_M, bx1 + PERSON_MARGIN_M, by1 + PERSON_MARGIN_M
    if scene.environment == "indoor":
        env = _indoor(rng, (bx0, by0, bx1, by1))
    else:
        env = _outdoor(rng, (bx0, by0, bx1, by1))
    _add_seats(env, scene)
    return env


SEAT_SIZE_M = 0.45  # a seat's footprint side; its height is script.SEAT_HEIGHT_M
SEAT_BEHIND_M = 0.35  # the seat's centre behind a seated person's billboard (their hips over it)


def _add_seats(env: Environment, scene: Scene) -> None:
    """A seat (a solid box, SEAT_SIZE_M square, SEAT_HEIGHT_M high) under every seated person who
    stays put: centred SEAT_BEHIND_M beyond the person along the ray from the robot's start, so
    its near face is ~0.1 m behind the billboard (the person is drawn over it) and the seated
    hips are over it. Added after everything else is drawn from the seed: scenes without seated
    people keep their exact world."""
    from .script import SEAT_HEIGHT_M, Stand

    seated = [p for p in scene.people if p.posture == "sitting" and isinstance(p.path, Stand)]
    if not seated:
        return
    ab = _AtlasBuilder.extending(env)
    ab_tile = ab.add(np.full((32, 32, 3), (60, 90, 130), np.uint8), 40.0)  # a brown wooden seat
    env.atlas, env.tiles = ab.build(), ab.tiles
    rx, ry, _ = scene.robot.pose(0.0)
    half = SEAT_SIZE_M / 2
    for p in seated:
        dx, dy = p.path.x - rx, p.path.y - ry
        d = max(math.hypot(dx, dy), 1e-6)
        cx, cy = p.path.x + SEAT_BEHIND_M * dx / d, p.path.y + SEAT_BEHIND_M * dy / d
        env.blocks.append(Block(cx - half, cy - half, cx + half, cy + half, 0.0, SEAT_HEIGHT_M, ab_tile))


def _floor_tiles(ab: _AtlasBuilder, t: tx.Texture) -> tuple[int, int, int]:
    return (ab.add(t.image, t.px_per_m), ab.add(tx.blurred(t, 2.0).image, t.px_per_m), ab.add(tx.blurred(t, 5.0).image, t.px_per_m))


def _indoor(rng, inner) -> Environment:
    ab = _AtlasBuilder()
    floors = _floor_tiles(ab, tx.tiled_floor(rng))
    ceil_h = 3.0
    ceil = tx.ceiling(rng)
    ceil_tile = ab.add(ceil.image, ceil.px_per_m)
    gap = 1.8  # free band between the people's box and the walls, holding the clutter
    x0, y0, x1, y1 = inner[0] - gap, inner[1] - gap, inner[2] + gap, inner[3] + gap
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    segments = []
    for (a, b) in zip(corners, corners[1:] + corners[:1]):
        length = math.dist(a, b)
        t = tx.wall(rng, length, ceil_h)
        segments.append(Segment(a, b, 0.0, ceil_h, ab.add(t.image, t.px_per_m)))
    materials = [ab.add(tx.solid(rng, tx._rand_colour(rng, 50, 200), stripes=True).image, 40.0) for _ in range(3)]
    blocks = []
    for side in range(4):  # cabinets, boxes and tables against each wall
        for _ in range(int(rng.integers(1, 4))):
            length, depth, height = rng.uniform(0.6, 1.8), rng.uniform(0.4, 0.7), rng.choice([0.75, 0.9, 1.4, 2.0])
            mat = int(rng.choice(materials))
            if side in (0, 2):  # along y = y0 or y = y1
                cx = rng.uniform(x0 + 0.5, x1 - 0.5 - length)
                yy = y0 + 0.05 if side == 0 else y1 - 0.05 - depth
                blocks.append(Block(cx, yy, cx + length, yy + depth, 0.0, float(height), mat))
            else:
                cy = rng.uniform(y0 + 0.5, y1 - 0.5 - length)
                xx = x1 - 0.05 - depth if side == 1 else x0 + 0.05
                blocks.append(Block(xx, cy, xx + depth, cy + length, 0.0, float(height), mat))
    return Environment("indoor", ab.build(), ab.tiles, segments, blocks, floors, ceil_h, ceil_tile, None, inner)


def _outdoor(rng, inner) -> Environment:
    ab = _AtlasBuilder()
    floors = _floor_tiles(ab, tx.paving(rng))
    sky_tile = ab.add(tx.sky(rng), 1.0)
    segments = []
    # a few facade textures, shared by the blocks (each at its own offset): a small atlas keeps
    # the per-frame lookups in cache
    fronts = []
    for _ in range(4):
        t = tx.facade(rng, 16.0, 26.0, ppm=16.0)
        fronts.append(ab.add(t.image, t.px_per_m))
    # building fronts 10-16 m beyond the plaza, in blocks of varied width, height and setback
    for side in range(4):
        off = rng.uniform(10.0, 16.0)
        x0, y0, x1, y1 = inner[0] - off, inner[1] - off, inner[2] + off, inner[3] + off
        a, b = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)][side], [(x1, y0), (x1, y1), (x0, y1), (x0, y0)][side]
        length = math.dist(a, b)
        s = 0.0
        while s < length - 1.0:
            w = min(length - s, rng.uniform(8.0, 20.0))
            height = rng.uniform(8.0, 24.0)
            back = rng.uniform(0.0, 3.0)
            ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
            nx, ny = uy, -ux  # outward normal of a counter-clockwise ring
            p0 = (a[0] + ux * s + nx * back, a[1] + uy * s + ny * back)
            p1 = (a[0] + ux * (s + w) + nx * back, a[1] + uy * (s + w) + ny * back)
            segments.append(Segment(p0, p1, 0.0, height, int(rng.choice(fronts)), float(rng.uniform(0, 16.0))))
            s += w + rng.uniform(0.0, 4.0)
    cars = [ab.add(tx.solid(rng, tx._rand_colour(rng, 30, 230), stripes=True).image, 40.0) for _ in range(3)]
    green = ab.add(tx.solid(rng, (40, 120, 50)).image, 30.0)
    bark = ab.add(tx.solid(rng, (40, 60, 90)).image, 40.0)
    metal = ab.add(tx.solid(rng, (70, 70, 70)).image, 40.0)
    blocks = []
    gap = 2.5  # clutter stands in the band 0.5..gap m beyond the people's box
    for _ in range(int(rng.integers(8, 14))):
        kind = rng.choice(["car", "tree", "hedge", "post", "bench"], p=[0.3, 0.25, 0.15, 0.15, 0.15])
        side = int(rng.integers(0, 4))
        size = {"car": (4.2, 1.8, 1.45), "tree": (0.35, 0.35, 2.6), "hedge": (3.0, 0.8, 0.9), "post": (0.15, 0.15, 4.0), "bench": (1.8, 0.5, 0.45)}[kind]
        along, across, height = size
        mat = {"car": int(rng.choice(cars)), "tree": bark, "hedge": green, "post": metal, "bench": int(rng.choice(cars))}[kind]
        band = rng.uniform(0.5, gap - across)
        if side in (0, 2):
            cx = rng.uniform(inner[0] - 3, inner[2] + 3 - along)
            yy = inner[1] - band - across if side == 0 else inner[3] + band
            box = (cx, yy, cx + along, yy + across)
        else:
            cy = rng.uniform(inner[1] - 3, inner[3] + 3 - along)
            xx = inner[2] + band if side == 1 else inner[0] - band - across
            box = (xx, cy, xx + across, cy + along)
        blocks.append(Block(*box, 0.0, height, mat))
        if kind == "tree":
            cxm, cym = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
            blocks.append(Block(cxm - 1.3, cym - 1.3, cxm + 1.3, cym + 1.3, 2.4, 5.0, green))
    return Environment("outdoor", ab.build(), ab.tiles, segments, blocks, floors, None, None, sky_tile, inner)


def _runs(cols: np.ndarray) -> list[tuple[int, int]]:
    """Sorted column indices -> contiguous (start, stop) runs (a surface behind the robot is two)."""
    breaks = np.flatnonzero(np.diff(cols) > 1)
    starts = np.concatenate([[cols[0]], cols[breaks + 1]])
    stops = np.concatenate([cols[breaks] + 1, [cols[-1] + 1]])
    return [(int(a), int(b)) for a, b in zip(starts, stops)]


def _wrap(x: np.ndarray, period: float) -> np.ndarray:
    """x mod period in [0, period); floor-based (np.mod on float32 is ~30x slower)."""
    return x - period * np.floor(x * (1.0 / period))


def _wrap_inplace(x: np.ndarray, period: float) -> None:
    q = np.floor(x * np.float32(1.0 / period))
    q *= np.float32(period)
    x -= q


class BackgroundRenderer:
    """Renders an Environment for a robot pose: -> (BGR image, horizontal depth per pixel)."""

    def __init__(self, env: Environment, camera: EquirectCamera):
        self.env = env
        self.camera = camera
        W, H = camera.width, camera.height
        # ray directions once: pixel centres (i + 0.5) in the camera model's continuous coordinates
        theta, _ = camera.pixel_to_bearing(np.arange(W) + 0.5, 0.0)
        _, phi = camera.pixel_to_bearing(0.0, np.arange(H) + 0.5)
        self.theta = np.radians(theta)
        self.phi = np.radians(phi)
        self.tan_phi = np.tan(self.phi).astype(np.float64)
        self.tan_phi32 = self.tan_phi.astype(np.float32)
        self.below = np.flatnonzero(self.tan_phi < 0)
        self.above = np.flatnonzero(self.tan_phi > 0)
        self._base: tuple | None = None  # (x, y, yaw, image, depth) of the last full render
        self._cols = np.arange(W, dtype=np.float32)[None, :].repeat(H, axis=0)
        self._rows = np.arange(H, dtype=np.float32)[:, None].repeat(W, axis=1)

    def render(self, pose: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """pose = (x, y, yaw rad) in the world -> (H x W x 3 uint8, H x W float32 depth m).

        A new position renders the world again; a pure turn since the last render is a
        circular shift of it by yaw * W / 2 pi columns (to the right for a left turn).
        """
        x, y, yaw = (float(p) for p in pose)
        if self._base is not None and abs(self._base[0] - x) < 1e-9 and abs(self._base[1] - y) < 1e-9:
            dyaw = yaw - self._base[2]
            if abs(dyaw) < 1e-12:
                return self._base[3], self._base[4]
            shift = np.float32(dyaw / (2 * np.pi) * self.camera.width)
            mapx = self._cols - shift
            img = cv2.remap(self._base[3], mapx, self._rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
            depth = cv2.remap(self._base[4], mapx, self._rows, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP)
            return img, depth
        img, depth = self._render(x, y, yaw)
        self._base = (x, y, yaw, img, depth)
        return img, depth

    def _render(self, xr: float, yr: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        env, cam = self.env, self.camera
        W, H, h = cam.width, cam.height, cam.height_m
        tiles = env.tiles
        alpha = self.theta + yaw
        dx, dy = np.cos(alpha), np.sin(alpha)
        mapx = np.zeros((H, W), np.float32)
        mapy = np.zeros((H, W), np.float32)
        depth = np.full((H, W), FAR, np.float32)

        dxf, dyf = dx.astype(np.float32), dy.astype(np.float32)

        def plane(r0: int, dist: np.ndarray, tile_index: int):
            """Rows r0.. r0+len(dist) hit a horizontal plane at horizontal distances dist."""
            if len(dist) == 0:
                return
            t = tiles[tile_index]
            rows = slice(r0, r0 + len(dist))
            d = (dist.astype(np.float32) * np.float32(t.px_per_m))[:, None]
            mx = mapx[rows]
            np.multiply(d, dxf[None, :], out=mx)
            mx += np.float32(xr * t.px_per_m)
            _wrap_inplace(mx, t.w)
            mx += np.float32(t.x0)
            my = mapy[rows]
            np.multiply(d, dyf[None, :], out=my)
            my += np.float32(yr * t.px_per_m)
            _wrap_inplace(my, t.h)
            my += np.float32(t.y0)
            depth[rows] = dist.astype(np.float32)[:, None]

        # floor: rows below the horizon are contiguous, distance grows towards the horizon
        rb = self.below
        dist = h / -self.tan_phi[rb]
        near, mid, far = env.floor_tiles
        for lo, hi, tile in ((0.0, 4.0, near), (4.0, 9.0, mid), (9.0, np.inf, far)):
            sel = np.flatnonzero((dist >= lo) & (dist < hi))
            if sel.size:
                plane(int(rb[sel[0]]), dist[sel], tile)
        # ceiling or sky
        ra = self.above
        if env.ceiling_height is not None:
            plane(int(ra[0]), (env.ceiling_height - h) / self.tan_phi[ra], env.ceiling_tile)
        else:
            t = tiles[env.sky_tile]
            sx = t.x0 + np.mod(alpha, 2 * np.pi) / (2 * np.pi) * (t.w - 1)
            sy = t.y0 + np.clip(1.0 - self.phi[ra] / (np.pi / 2), 0, 1) * (t.h - 1)
            mapx[ra] = sx[None, :]
            mapy[ra] = sy[:, None]
            depth[ra] = FAR

        for seg in env.segments:
            self._segment(seg, xr, yr, dx, dy, mapx, mapy, depth)
        for blk in env.blocks:
            self._block(blk, xr, yr, dx, dy, mapx, mapy, depth)
        img = cv2.remap(env.atlas, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return img, depth

    def _rows_for(self, zlo_over_t: float, zhi_over_t: float) -> slice:
        """Rows whose tan(phi) lies in [lo, hi] (tan(phi) decreases down the image)."""
        tp = -self.tan_phi  # increasing
        r0 = int(np.searchsorted(tp, -zhi_over_t, side="left"))
        r1 = int(np.searchsorted(tp, -zlo_over_t, side="right"))
        return slice(max(0, r0 - 1), min(len(tp), r1 + 1))

    def _segment(self, seg: Segment, xr, yr, dx, dy, mapx, mapy, depth):
        h = self.camera.height_m
        ex, ey = seg.p1[0] - seg.p0[0], seg.p1[1] - seg.p0[1]
        length = math.hypot(ex, ey)
        wx, wy = seg.p0[0] - xr, seg.p0[1] - yr
        det = -dx * ey + dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * -ey - wy * -ex) / det
            s = (dx * wy - dy * wx) / det
        cols = np.flatnonzero((np.abs(det) > 1e-12) & (t > 0.05) & (s >= 0) & (s <= 1))
        if cols.size == 0:
            return
        tile = self.env.tiles[seg.tile]
        t32 = t.astype(np.float32)
        ax_all = (tile.x0 + _wrap((s * length + seg.offset_m) * tile.px_per_m, tile.w)).astype(np.float32)
        for c0, c1 in _runs(cols):
            tc = t32[c0:c1]
            rows = self._rows_for(
                (seg.z0 - h) / float(tc.max()) if seg.z0 - h > 0 else (seg.z0 - h) / float(tc.min()),
                (seg.z1 - h) / float(tc.min()) if seg.z1 - h > 0 else (seg.z1 - h) / float(tc.max()),
            )
            z = np.float32(h) + tc[None, :] * self.tan_phi32[rows][:, None]
            dview = depth[rows, c0:c1]
            hit = (z >= seg.z0) & (z <= seg.z1) & (tc[None, :] < dview)
            if not hit.any():
                continue
            # the texture stands on the ground: a lower building shows the lower part of its front
            ay = np.float32(tile.y0) + np.clip(np.float32(tile.h) - z * np.float32(tile.px_per_m), 0, tile.h - 1)
            np.copyto(mapx[rows, c0:c1], np.broadcast_to(ax_all[c0:c1][None, :], hit.shape), where=hit)
            np.copyto(mapy[rows, c0:c1], ay, where=hit)
            np.copyto(dview, np.broadcast_to(tc[None, :], hit.shape), where=hit)

    def _block(self, b: Block, xr, yr, dx, dy, mapx, mapy, depth):
        """Solid box: the ray enters its footprint at t_in, leaves at t_out (2D slab test); it hits
        a side where z(t_in) is within z0..z1, the top where it passes z1 between t_in and t_out,
        the bottom (z0 > 0, a tree canopy) likewise from below."""
        h = self.camera.height_m
        with np.errstate(divide="ignore", invalid="ignore"):
            tx0, tx1 = (b.x0 - xr) / dx, (b.x1 - xr) / dx
            ty0, ty1 = (b.y0 - yr) / dy, (b.y1 - yr) / dy
        txn, txf = np.fmin(tx0, tx1), np.fmax(tx0, tx1)
        tyn, tyf = np.fmin(ty0, ty1), np.fmax(ty0, ty1)
        t_in = np.fmax(txn, tyn)
        t_out = np.fmin(txf, tyf)
        cols = np.flatnonzero((t_out > t_in) & (t_in > 0.05))
        if cols.size == 0:
            return
        tile = self.env.tiles[b.tile]
        for c0, c1 in _runs(cols):
            ti, to = t_in[c0:c1], t_out[c0:c1]
            x_face = txn[c0:c1] >= tyn[c0:c1]  # entered through an x = const face
            rows = self._rows_for(
                min((b.z0 - h) / ti.min(), (b.z0 - h) / to.max()), max((b.z1 - h) / ti.min(), (b.z1 - h) / to.max())
            )
            tp = self.tan_phi[rows][:, None]
            z_in = h + ti[None, :] * tp
            z_out = h + to[None, :] * tp
            side = (z_in >= b.z0) & (z_in <= b.z1)
            top = (z_in > b.z1) & (z_out <= b.z1)
            bottom = (z_in < b.z0) & (z_out >= b.z0) & (b.z0 > 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                t_top = np.where(top, (b.z1 - h) / tp, np.where(bottom, (b.z0 - h) / tp, ti[None, :]))
            t_hit = np.where(side, ti[None, :], t_top)
            dview = depth[rows, c0:c1]
            hit = (side | top | bottom) & (t_hit < dview)
            if not hit.any():
                continue
            px = xr + t_hit * dx[c0:c1][None, :]
            py = yr + t_hit * dy[c0:c1][None, :]
            along = np.where(x_face[None, :], py, px)
            ax_side = _wrap(along * tile.px_per_m, tile.w)
            ay_side = np.clip((b.z1 - z_in) * tile.px_per_m, 0, tile.h - 1)
            ax = tile.x0 + np.where(side, ax_side, _wrap(px * tile.px_per_m, tile.w))
            ay = tile.y0 + np.where(side, ay_side, _wrap(py * tile.px_per_m, tile.h))
            np.copyto(mapx[rows, c0:c1], ax, where=hit, casting="same_kind")
            np.copyto(mapy[rows, c0:c1], ay, where=hit, casting="same_kind")
            np.copyto(dview, t_hit, where=hit, casting="same_kind")
