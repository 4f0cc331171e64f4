"""Scene descriptions: who walks where, how the robot moves, and the exact ground truth per frame.

World frame: x, y on the ground plane (m), z up; the robot's pose is (x, y, yaw) in it, yaw in
radians, counter-clockwise, the robot's forward axis is (cos yaw, sin yaw). A person at world
(X, Y) is, in the robot frame (DESIGN.md: x forward, y left),

    x =  cos(yaw) (X - x_r) + sin(yaw) (Y - y_r)
    y = -sin(yaw) (X - x_r) + cos(yaw) (Y - y_r)

A person is a vertical segment: ankles at height k (camera.ankle_height_m), neck (the shoulders'
midpoint) at NECK_FRACTION * stature. Everybody faces the camera (billboards, see render.py), so
the person's left ankle is on the camera's right: with rho = |(x, y)| and
delta = asin(ANKLE_HALF_GAP / rho) the ankles lie on the circle of radius rho at bearings
theta -+ delta (left, right). Both ankles are then exactly rho away and their pixel midpoint is
the projection of the ankle midpoint (x, y, k): the annotation's camera-model ground truth
(annotations.ground_truth_person) gives back (x, y) exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol, Sequence

import numpy as np

from ..camera import EquirectCamera
from ..errors import InputError
from .occlusion import occluded_fractions

NECK_FRACTION = 0.82  # shoulders' midpoint over stature (anthropometric tables: 0.81-0.83)
ANKLE_HALF_GAP = 0.10  # m, half the sideways distance between the ankles
BODY_HALF_WIDTH = 0.22  # m, half the shoulder width, for occlusion
OCCLUDED_ABOVE = 0.6  # a person more than this fraction covered by nearer people is not visible
Point = tuple[float, float]


class Path2D(Protocol):
    """Anything that gives a world ground position (x, y) m at time t s."""

    def position(self, t: float) -> Point: ...


# -- person paths ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Stand:
    """Standing still at (x, y)."""

    x: float
    y: float

    def position(self, t: float) -> Point:
        return (float(self.x), float(self.y))


@dataclass(frozen=True)
class Walk:
    """Walking a polyline at a constant speed, corners rounded.

    Each inner corner P is replaced by a quadratic Bezier arc from the point `corner_m` before P
    to the point `corner_m` after it (at most half of either segment), control point P: the
    route is smooth and leaves the waypoints by at most ~corner_m / 2. Before `start_s` the
    person stands at the first point; after the end they stand at the last point, or, with
    `loop`, walk the route again (a loop is closed back to its first point). Speed is exactly
    `speed` m/s along the route (arc-length parametrised).
    """

    waypoints: tuple[Point, ...]
    speed: float = 1.0
    start_s: float = 0.0
    loop: bool = False
    corner_m: float = 0.6

    def __post_init__(self):
        if len(self.waypoints) < 2:
            raise InputError("a Walk needs at least two waypoints")
        if not self.speed > 0:
            raise InputError(f"walking speed must be > 0 m/s, got {self.speed}")

    @cached_property
    def _route(self) -> tuple[np.ndarray, np.ndarray]:
        pts = np.asarray(self.waypoints, dtype=float)
        if self.loop and not np.allclose(pts[0], pts[-1]):
            pts = np.vstack([pts, pts[:1]])
        pts = _round_corners(pts, self.corner_m, closed=self.loop)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        return pts, np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length_m(self) -> float:
        return float(self._route[1][-1])

    def position(self, t: float) -> Point:
        pts, s = self._route
        d = max(0.0, (t - self.start_s) * self.speed)
        if self.loop and s[-1] > 0:
            d = math.fmod(d, s[-1])
        d = min(d, s[-1])
        return (float(np.interp(d, s, pts[:, 0])), float(np.interp(d, s, pts[:, 1])))


def _round_corners(pts: np.ndarray, r: float, closed: bool, samples: int = 12) -> np.ndarray:
    """Polyline -> the same with each corner replaced by a sampled quadratic Bezier arc."""
    n = len(pts)
    if n < 3 or r <= 0:
        return pts
    corners = range(0, n - 1) if closed else range(1, n - 1)
    arcs = {}
    for i in corners:
        p = pts[i]
        a = pts[i - 1] if i > 0 else pts[-2]
        b = pts[i + 1]
        la, lb = np.linalg.norm(a - p), np.linalg.norm(b - p)
        if la < 1e-9 or lb < 1e-9:
            continue
        p0 = p + (a - p) * min(r, la / 2) / la
        p2 = p + (b - p) * min(r, lb / 2) / lb
        s = np.linspace(0.0, 1.0, samples)[:, None]
        arcs[i] = (1 - s) ** 2 * p0 + 2 * s * (1 - s) * p + s**2 * p2
    out = []
    for i in range(n - 1 if closed else n):
        out.extend(arcs[i] if i in arcs else [pts[i]])
    if closed:
        out.append(out[0])
    return np.asarray(out, dtype=float)


@dataclass(frozen=True)
class Circle:
    """Walking a circle of `radius` around (cx, cy) at `speed` m/s, counter-clockwise if ccw."""

    cx: float
    cy: float
    radius: float
    speed: float = 1.0
    start_deg: float = 0.0
    ccw: bool = True
    start_s: float = 0.0

    def position(self, t: float) -> Point:
        w = self.speed / self.radius * (1.0 if self.ccw else -1.0)
        a = math.radians(self.start_deg) + w * max(0.0, t - self.start_s)
        return (self.cx + self.radius * math.cos(a), self.cy + self.radius * math.sin(a))


# -- the robot -------------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotPath:
    """Robot pose (x, y, yaw) in the world: keyframes (t s, x m, y m, yaw deg), eased in between.

    Between two keyframes the pose follows a smoothstep s = 3a^2 - 2a^3 of the time fraction a,
    so velocity is continuous (zero at each keyframe, 1.5x the mean at mid-leg). Yaw keyframes
    are not wrapped: 0 -> 270 deg turns 270 deg left. Before the first / after the last
    keyframe the robot stands still.
    """

    keyframes: tuple[tuple[float, float, float, float], ...] = ((0.0, 0.0, 0.0, 0.0),)

    def __post_init__(self):
        ts = [k[0] for k in self.keyframes]
        if not ts or any(b <= a for a, b in zip(ts, ts[1:])):
            raise InputError("robot keyframes need strictly increasing times")

    @classmethod
    def static(cls, x: float = 0.0, y: float = 0.0, yaw_deg: float = 0.0) -> "RobotPath":
        return cls(((0.0, x, y, yaw_deg),))

    @property
    def moves(self) -> bool:
        k = np.asarray(self.keyframes)
        return bool(len(k) > 1 and np.ptp(k[:, 1:], axis=0).max() > 0)

    @property
    def translates(self) -> bool:
        k = np.asarray(self.keyframes)
        return bool(len(k) > 1 and np.ptp(k[:, 1:3], axis=0).max() > 0)

    def pose(self, t: float) -> tuple[float, float, float]:
        """-> (x m, y m, yaw rad)."""
        k = self.keyframes
        if t <= k[0][0]:
            a, b, f = k[0], k[0], 0.0
        elif t >= k[-1][0]:
            a, b, f = k[-1], k[-1], 0.0
        else:
            i = int(np.searchsorted([kf[0] for kf in k], t, side="right")) - 1
            a, b = k[i], k[i + 1]
            r = (t - a[0]) / (b[0] - a[0])
            f = r * r * (3.0 - 2.0 * r)
        x = a[1] + f * (b[1] - a[1])
        y = a[2] + f * (b[2] - a[2])
        yaw = a[3] + f * (b[3] - a[3])
        return (float(x), float(y), math.radians(yaw))


# -- people and scenes -----------------------------------------------------------------------


@dataclass(frozen=True)
class PersonScript:
    """One person: `appearance` indexes the cut-out variants (render.people), `path` the walk."""

    id: int
    is_target: bool
    height_m: float
    appearance: int
    path: Path2D

    @property
    def neck_height(self) -> float:
        return NECK_FRACTION * self.height_m


@dataclass(frozen=True)
class PersonTruth:
    """Exact ground truth of one person in one frame. Pixels are (u, v) with u in [0, W)."""

    id: int
    is_target: bool
    x: float  # robot frame, m
    y: float
    world_x: float
    world_y: float
    neck_height: float
    neck_px: Point
    ankle_px: Point  # the ankle midpoint (x, y, k) projected
    left_ankle_px: Point
    right_ankle_px: Point
    visible: bool  # False when mostly hidden behind nearer people
    occluded: float = 0.0  # fraction of the body's bearing extent covered by nearer people
    height_m: float = 0.0
    appearance: int = 0

    @property
    def distance(self) -> float:
        return math.hypot(self.x, self.y)

    @property
    def bearing_deg(self) -> float:
        return math.degrees(math.atan2(self.y, self.x))


@dataclass(frozen=True)
class Scene:
    """A scripted scene. Frame i is at t = i / fps; n_frames = round(duration_s * fps)."""

    name: str
    description: str
    duration_s: float
    people: tuple[PersonScript, ...]
    robot: RobotPath = field(default_factory=RobotPath)
    fps: float = 30.0
    width: int = 1920
    height: int = 960
    environment: str = "indoor"  # "indoor" | "outdoor"
    seed: int = 0
    camera_height_m: float = 1.2  # paper: Ricoh Theta Z1 1.2 m above the ground
    ankle_height_m: float = 0.10

    def __post_init__(self):
        if self.environment not in ("indoor", "outdoor"):
            raise InputError(f"scene environment must be 'indoor' or 'outdoor', got {self.environment!r}")
        if not self.duration_s > 0:
            raise InputError(f"scene duration must be > 0 s, got {self.duration_s}")
        if not self.fps > 0:
            raise InputError(f"scene fps must be > 0, got {self.fps}")
        ids = [p.id for p in self.people]
        if len(set(ids)) != len(ids):
            raise InputError(f"scene {self.name!r}: person ids must be unique, got {ids}")

    @property
    def n_frames(self) -> int:
        return max(1, int(round(self.duration_s * self.fps)))

    @property
    def target_id(self) -> int | None:
        return next((p.id for p in self.people if p.is_target), None)

    def camera(self) -> EquirectCamera:
        return EquirectCamera(self.width, self.height, height_m=self.camera_height_m, ankle_height_m=self.ankle_height_m)

    def time_of(self, frame: int) -> float:
        return frame / self.fps

    def robot_pose_at(self, frame: int) -> tuple[float, float, float]:
        """-> (x m, y m, yaw rad) of the robot in the world at frame."""
        return self.robot.pose(self.time_of(frame))

    def truth_at(self, frame: int) -> list[PersonTruth]:
        """Exact ground truth of every person at frame (see the module docstring)."""
        t = self.time_of(frame)
        rx, ry, yaw = self.robot.pose(t)
        cam = self.camera()
        c, s = math.cos(yaw), math.sin(yaw)
        rows = []
        for p in self.people:
            wx, wy = p.path.position(t)
            dx, dy = wx - rx, wy - ry
            rows.append((p, wx, wy, c * dx + s * dy, -s * dx + c * dy))
        dist = np.array([math.hypot(r[3], r[4]) for r in rows])
        bear = np.array([math.atan2(r[4], r[3]) for r in rows])
        occ = occluded_fractions(dist, bear, BODY_HALF_WIDTH)
        out = []
        for (p, wx, wy, x, y), rho, th, o in zip(rows, dist, bear, occ):
            hn = p.neck_height
            nu, nv = cam.project(x, y, hn)
            au, av = cam.project(x, y, cam.ankle_height_m)
            delta = math.asin(min(1.0, ANKLE_HALF_GAP / max(rho, 1e-6)))
            lx, ly = rho * math.cos(th - delta), rho * math.sin(th - delta)
            rx_, ry_ = rho * math.cos(th + delta), rho * math.sin(th + delta)
            lu, lv = cam.project(lx, ly, cam.ankle_height_m)
            ru, rv = cam.project(rx_, ry_, cam.ankle_height_m)
            W = cam.width
            nu, au, lu, ru = (float(wrap_col(c_, W)) for c_ in (nu, au, lu, ru))
            out.append(
                PersonTruth(
                    id=p.id,
                    is_target=p.is_target,
                    x=float(x),
                    y=float(y),
                    world_x=float(wx),
                    world_y=float(wy),
                    neck_height=float(hn),
                    neck_px=(float(nu), float(nv)),
                    ankle_px=(float(au), float(av)),
                    left_ankle_px=(float(lu), float(lv)),
                    right_ankle_px=(float(ru), float(rv)),
                    visible=bool(o <= OCCLUDED_ABOVE),
                    occluded=float(o),
                    height_m=float(p.height_m),
                    appearance=int(p.appearance),
                )
            )
        return out


def wrap_col(u, width: int):
    """Column -> [0, W), also for tiny negatives where np.mod rounds up to exactly W."""
    u = np.mod(np.asarray(u, dtype=float), width)
    return np.where(u >= width, u - width, u)


def speeds(path: Path2D, times: Sequence[float]) -> np.ndarray:
    """Finite-difference speed (m/s) of a path over successive times (for tests and checks)."""
    pts = np.array([path.position(t) for t in times])
    return np.hypot(*np.diff(pts, axis=0).T) / np.diff(np.asarray(times, dtype=float))
