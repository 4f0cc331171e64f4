"""People as upright billboards, warped into the panorama by per-pixel ray casting.

A person at (x, y) (robot frame), range rho, bearing theta_p, is a vertical plane through the
body axis facing the camera: normal n = (cos theta_p, sin theta_p, 0), lateral axis
e = (sin theta_p, -cos theta_p, 0) (the camera's right, the person's left). The ray of column
c (azimuth theta_c) and row r (elevation phi_r) meets it at horizontal distance
rho / cos(theta_c - theta_p), at

    l = rho tan(theta_p - theta_c)                      lateral offset (m)
    z = h + rho tan(phi_r) / cos(theta_c - theta_p)     height (m)

and samples the cut-out at (cut-out pixels, a right, b down)

    b = b_A - (z - k) / s
    a = a_A + l / s + (a_N - a_A) (z - k) / (h_N - k)

with s = (h_N - k) / (b_A - b_N) metres per cut-out pixel: the cut-out's ankle midpoint A lands
exactly on (x, y, k) and its neck N exactly on (x, y, h_N), the 3D points whose projections are
the ground truth (the shear term keeps a leaning photo's neck on the body axis).

The feet: the photo shows the shoes below the ankle 0.2-0.26 m long at the billboard's scale
(the feet lie on the ground, foreshortened toward the photo's camera). A flat billboard would
hang them 0.1-0.16 m through the floor, and a camera looking almost horizontally at a far
person then sees 0.2-0.26 m of shoe under the ankle instead of ~0.1 m: the pose model placed the
ankles of people beyond ~3 m ~4 % of their neck-to-ankle length too low, ranges ~5 % short. So
the billboard bends at the floor: below the ankle it goes down to z = 0 (the ankle's height k),
then lies on the floor toward the camera. With t the distance along it below the ankle,

    b = b_A + t / s,   t = k - z on the vertical part (z >= 0),
                       t = k + (rho / g - rho_f) on the floor (rho_f = h / -tan(phi_r), where the
                       ray meets the floor; rho / g, where it meets the billboard's plane)

so the soles lie on the floor in front of the body, as a standing person's do. People are
drawn far to near over the background, each pixel only where the billboard is nearer than the
background's depth. A far person samples a pre-shrunk copy of the cut-out (INTER_AREA pyramid)
so that a 400-px photo becomes a 40-px person without aliasing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..camera import EquirectCamera
from .people import CutOut, Looks, looks_of
from .script import PersonTruth

MAX_LEVEL = 4  # cut-out pyramid: 1, 1/2, ..., 1/16
FOOT_ON_FLOOR = 0.98  # a foot pixel counts as 2 % nearer than the floor under it (see draw)
SHADOW_SIGMA_M = 0.2  # contact shadow: a Gaussian blob on the floor around the feet
SHADOW_DARK = 0.45  # darkening at its centre


@dataclass
class PreparedCutOut:
    """A cut-out with its pyramid (level i is 2^-i the size), premultiplied float BGR + alpha."""

    cutout: CutOut
    levels: list[np.ndarray]  # (h_i, w_i, 4) float32: B*a, G*a, R*a, a (a in 0..1)

    @classmethod
    def of(cls, c: CutOut) -> "PreparedCutOut":
        f = c.bgra.astype(np.float32)
        a = f[..., 3:4] / 255.0
        pm = np.concatenate([f[..., :3] * a, a], axis=2)
        levels = [pm]
        for _ in range(MAX_LEVEL):
            h, w = levels[-1].shape[:2]
            if min(h, w) < 8:
                break
            levels.append(cv2.resize(levels[-1], (max(1, w // 2), max(1, h // 2)), interpolation=cv2.INTER_AREA))
        return cls(c, levels)


class PeopleRenderer:
    """Draws people into a frame. Pure per call; the ray tables are computed once."""

    def __init__(self, camera: EquirectCamera):
        self.camera = camera
        W, H = camera.width, camera.height
        theta, _ = camera.pixel_to_bearing(np.arange(W) + 0.5, 0.0)
        _, phi = camera.pixel_to_bearing(0.0, np.arange(H) + 0.5)
        self.theta = np.radians(theta)  # column centres' azimuth (robot frame)
        self.tan_phi = np.tan(np.radians(phi))

    def billboard_window(self, c: CutOut, p: PersonTruth) -> tuple[np.ndarray, slice] | None:
        """Columns (wrapped indices) and rows that the person's billboard can cover."""
        cam = self.camera
        h, k = cam.height_m, cam.ankle_height_m
        rho = math.hypot(p.x, p.y)
        if rho < 0.3:
            return None
        (aN, bN), (aA, bA) = c.neck, c.ankle
        s = (p.neck_height - k) / (bA - bN)
        hgt, wid = c.bgra.shape[:2]
        z_top, z_bot = k + bA * s, k - (hgt - bA) * s
        shear = (aN - aA) / (p.neck_height - k)
        ls = [(a - aA - shear * (z - k)) * s for a in (0.0, wid) for z in (z_top, z_bot)]
        th = math.atan2(p.y, p.x)
        W = cam.width
        # bearing th - atan(l / rho) -> column; the +-1 px margin covers bilinear footprints
        u_lo = (math.pi - (th - math.atan(min(ls) / rho))) / (2 * math.pi) * W
        u_hi = (math.pi - (th - math.atan(max(ls) / rho))) / (2 * math.pi) * W
        cols = np.arange(int(math.floor(u_lo)) - 1, int(math.ceil(u_hi)) + 1) % W
        g_min = math.cos(math.atan(max(abs(min(ls)), abs(max(ls))) / rho))
        tops = [(z_top - h) / rho, (z_top - h) * g_min / rho]
        bots = [(z_bot - h) / rho, (z_bot - h) * g_min / rho]
        if z_bot < 0:  # the feet on the floor reach -z_bot toward the camera (see draw)
            bots.append(-h / max(rho + z_bot, 0.05))
        tp = -self.tan_phi
        r0 = int(np.searchsorted(tp, -max(tops), side="left")) - 1
        r1 = int(np.searchsorted(tp, -min(bots), side="right")) + 1
        return cols, slice(max(0, r0), min(cam.height, r1))

    def draw(self, frame: np.ndarray, depth: np.ndarray | None, prepared: PreparedCutOut, p: PersonTruth) -> None:
        """Composite one person into frame (H x W x 3 uint8) in place."""
        cam = self.camera
        c = prepared.cutout
        win = self.billboard_window(c, p)
        if win is None:
            return
        cols, rows = win
        h, k = cam.height_m, cam.ankle_height_m
        rho = math.hypot(p.x, p.y)
        th = math.atan2(p.y, p.x)
        (aN, bN), (aA, bA) = c.neck, c.ankle
        s = (p.neck_height - k) / (bA - bN)
        shear = (aN - aA) / (p.neck_height - k)
        dth = np.remainder(th - self.theta[cols] + math.pi, 2 * math.pi) - math.pi  # theta_p - theta_c
        g = np.cos(dth)
        l = rho * np.tan(dth)
        z = h + rho * self.tan_phi[rows][:, None] / g[None, :]
        # pyramid level: cut-out pixels per panorama pixel (laterally) ~ 2*pi*rho / (s W)
        ratio = 2 * math.pi * rho / (s * cam.width)
        level = int(np.clip(math.floor(math.log2(max(ratio, 1e-6))), 0, len(prepared.levels) - 1))
        img = prepared.levels[level]
        f = 1.0 / 2**level
        # below the floor the ray meets the feet lying on it (module docstring), not the plane
        tp = self.tan_phi[rows][:, None]
        floor = np.where(tp < 0, h / np.maximum(-tp, 1e-9), np.inf)
        on_floor = z < 0.0
        t = np.where(on_floor, k + np.maximum((rho / g)[None, :] - floor, 0.0), k - z)
        a = aA + l[None, :] / s + shear * (np.maximum(z, 0.0) - k)
        b = bA + t / s
        # continuous cut-out coordinates -> the scaled level's pixel-centre indices
        mapa = (a * f - 0.5).astype(np.float32)
        mapb = (b * f - 0.5).astype(np.float32)
        samp = cv2.remap(img, mapa, mapb, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
        alpha = samp[..., 3]
        if depth is not None:
            # The photo's shoes reach below the ankle plane toward the camera; on the billboard
            # they fall below z = 0. They lie on the floor in front of the body, so a foot pixel
            # is compared with the floor point its ray meets, not with the billboard: the floor
            # does not hide the person's own feet, nearer clutter still does.
            hidden = depth[rows][:, cols] < np.minimum((rho / g)[None, :], FOOT_ON_FLOOR * floor)
            alpha = np.where(hidden, 0.0, alpha)
        if not np.any(alpha > 0):
            return
        ix = np.ix_(np.arange(rows.start, rows.stop), cols)
        dst = frame[ix].astype(np.float32)
        colour = np.where(hidden[..., None], 0.0, samp[..., :3]) if depth is not None else samp[..., :3]
        out = colour + dst * (1.0 - alpha[..., None])
        frame[ix] = np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def draw_shadow(self, frame: np.ndarray, depth: np.ndarray | None, p: PersonTruth) -> None:
        """A soft contact shadow on the floor around (x, y): the billboard looks stood, not pasted.

        Floor point of pixel (r, c): rho_r (cos theta_c, sin theta_c), rho_r = h / -tan(phi_r);
        darkening SHADOW_DARK * exp(-d^2 / 2 sigma^2) with d its distance to the person, only
        where the floor itself is what the pixel shows (depth equals rho_r)."""
        cam = self.camera
        rho = math.hypot(p.x, p.y)
        reach = 3.0 * SHADOW_SIGMA_M
        if rho <= reach + 0.05:
            return
        th = math.atan2(p.y, p.x)
        h = cam.height_m
        W = cam.width
        half = math.asin(min(1.0, reach / rho))
        u_lo = (math.pi - (th + half)) / (2 * math.pi) * W
        u_hi = (math.pi - (th - half)) / (2 * math.pi) * W
        cols = np.arange(int(math.floor(u_lo)) - 1, int(math.ceil(u_hi)) + 2) % W
        tp = -self.tan_phi
        r0 = int(np.searchsorted(tp, h / (rho + reach), side="left"))
        r1 = int(np.searchsorted(tp, h / (rho - reach), side="right"))
        rows = slice(max(0, r0), min(cam.height, r1))
        if rows.stop <= rows.start:
            return
        ground = h / -self.tan_phi[rows]
        gx = ground[:, None] * np.cos(self.theta[cols])[None, :]
        gy = ground[:, None] * np.sin(self.theta[cols])[None, :]
        w = SHADOW_DARK * np.exp(-((gx - p.x) ** 2 + (gy - p.y) ** 2) / (2 * SHADOW_SIGMA_M**2))
        ix = np.ix_(np.arange(rows.start, rows.stop), cols)
        if depth is not None:
            w = np.where(np.abs(depth[ix] - ground[:, None]) < 0.02 * ground[:, None], w, 0.0)
        frame[ix] = (frame[ix].astype(np.float32) * (1.0 - w[..., None]) + 0.5).astype(np.uint8)

    def draw_all(self, frame: np.ndarray, depth: np.ndarray | None, people: list[tuple[PreparedCutOut, PersonTruth]]) -> None:
        """Shadows first, then people far to near: a nearer person covers a farther one."""
        for _, p in people:
            self.draw_shadow(frame, depth, p)
        for prepared, p in sorted(people, key=lambda cp: -math.hypot(cp[1].x, cp[1].y)):
            self.draw(frame, depth, prepared, p)


class SceneRenderer:
    """Frame i of a scene: background for the robot's pose, then the people at their truth."""

    def __init__(self, scene, cutouts: list[CutOut] | Looks | None = None, cache=None):
        from .background import BackgroundRenderer, build_environment
        from .people import scene_looks

        self.scene = scene
        self.camera = scene.camera()
        if cutouts is None:
            # the video's side/back people only where the scene asks for them (they need vtest.avi)
            looks = scene_looks(cache, views=any(p.view != "front" for p in scene.people))
        else:
            looks = cutouts if isinstance(cutouts, Looks) else cutout_looks(cutouts)
        self.looks = looks.map(PreparedCutOut.of)
        self.prepared = list(self.looks.front)
        self.environment = build_environment(scene)
        self.background = BackgroundRenderer(self.environment, self.camera)
        self.people = PeopleRenderer(self.camera)

    def render(self, frame: int) -> tuple[np.ndarray, list[PersonTruth]]:
        """-> (H x W x 3 uint8 BGR image, the frame's ground truth)."""
        truth = self.scene.truth_at(frame)
        bg, depth = self.background.render(self.scene.robot_pose_at(frame))
        img = bg.copy()
        self.people.draw_all(img, depth, [(self.prepared_for(p), p) for p in truth])
        return img, truth

    def prepared_for(self, p: PersonTruth) -> PreparedCutOut:
        """The cut-out drawn for a person: by appearance, drawn view, facing and posture (Looks.pick)."""
        return self.looks.pick(p.appearance, p.view, p.facing, p.posture)


def cutout_looks(cutouts: list[CutOut]) -> Looks:
    """Looks from a plain list (tests, scene-recall): its front views are the front table (all of
    it when none is marked front), its side/back ones the side/back tables."""
    front = [c for c in cutouts if c.view == "front"] or list(cutouts)
    return looks_of(front, [c for c in cutouts if c.view in ("side", "back")])
