"""Scene descriptions: who walks where, how the robot moves, and the exact ground truth per frame.

World frame: x, y on the ground plane (m), z up; the robot's pose is (x, y, yaw) in it, yaw in
radians, counter-clockwise, the robot's forward axis is (cos yaw, sin yaw). A person at world
(X, Y) is, in the robot frame (DESIGN.md: x forward, y left),

    x =  cos(yaw) (X - x_r) + sin(yaw) (Y - y_r)
    y = -sin(yaw) (X - x_r) + cos(yaw) (Y - y_r)

A person is a vertical segment: ankles at height k (camera.ankle_height_m), neck (the shoulders'
midpoint) at NECK_FRACTION * stature standing, lower when seated (PersonScript.neck_height). The
drawn view (front, side, back: resolve_view) only picks the picture; the billboard always faces
the camera (render.py), and the nominal ankles are placed as for a front view, the person's left
ankle on the camera's right: with rho = |(x, y)| and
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
HIP_FRACTION = 0.53  # hip joint over stature (the same tables; observation_sim's hips)
SEAT_HEIGHT_M = 0.45  # a chair's or bench's seat
HIP_ABOVE_SEAT_M = 0.08  # a seated person's hip joint above the seat (the buttocks' thickness)
POSTURES = ("standing", "sitting")
VIEWS = ("front", "side", "back", "auto")
STILL_SPEED = 0.2  # m/s relative to the robot: slower, an "auto" person faces the camera
VIEW_DT = 0.2  # s, the half-interval of the finite difference that gives an "auto" view's motion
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
    """One person: `appearance` indexes the cut-out variants (render.people), `path` the walk.

    `view` is how the camera sees them: "front" (the photo's people, the default), "side" or
    "back" (video_people.py), or "auto": from their motion relative to the robot (resolve_view).
    `posture` "sitting" puts the neck at seat height + torso (neck_height) and draws a seated
    cut-out (people.seated). view and posture are left out of the repr, so the scenes that
    use neither keep the cache digest (cache.py) they had before the two existed.
    """

    id: int
    is_target: bool
    height_m: float
    appearance: int
    path: Path2D
    view: str = field(default="front", repr=False)
    posture: str = field(default="standing", repr=False)

    def __post_init__(self):
        if self.view not in VIEWS:
            raise InputError(f"person {self.id}: view must be one of {', '.join(VIEWS)}, got {self.view!r}")
        if self.posture not in POSTURES:
            raise InputError(f"person {self.id}: posture must be one of {', '.join(POSTURES)}, got {self.posture!r}")

    @property
    def neck_height(self) -> float:
        """Standing: NECK_FRACTION * stature. Sitting: the hip joint at SEAT_HEIGHT_M +
        HIP_ABOVE_SEAT_M, the torso (hip to neck, (NECK_FRACTION - HIP_FRACTION) * stature) upright
        above it: 1.75 m -> 0.45 + 0.08 + 0.29 * 1.75 = 1.0375 m (standing 1.435 m)."""
        if self.posture == "sitting":
            return SEAT_HEIGHT_M + HIP_ABOVE_SEAT_M + (NECK_FRACTION - HIP_FRACTION) * self.height_m
        return NECK_FRACTION * self.height_m


def resolve_view(view: str, posture: str, vr: float, vt: float, appearance: int) -> tuple[str, int]:
    """(scripted view, posture, radial and tangential speed relative to the robot m/s, appearance)
    -> (drawn view, facing).

    vr > 0: moving away; vt > 0: the bearing grows (counter-clockwise), i.e. the person moves to
    the image's left (u = (pi - theta) W / 2 pi), so facing = -sign(vt) (+1: image-right).
    - sitting: "front" (the seated cut-outs are front views);
    - "front" / "back": as scripted, facing 0;
    - "side": facing from the motion; standing still, +1 for even appearances, -1 for odd;
    - "auto": slower than STILL_SPEED -> "front"; else |vr| >= |vt| -> "back" if moving away,
      "front" if approaching; else "side" with the motion's facing.
    """
    if posture == "sitting":
        return "front", 0
    if view in ("front", "back"):
        return view, 0
    moving = math.hypot(vr, vt) >= STILL_SPEED
    if view == "side":
        if moving and vt != 0:
            return "side", -int(math.copysign(1, vt))
        return "side", 1 if appearance % 2 == 0 else -1
    if not moving:
        return "front", 0
    if abs(vr) >= abs(vt):
        return ("back" if vr > 0 else "front"), 0
    return "side", -int(math.copysign(1, vt))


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
    view: str = "front"  # as drawn (resolve_view): "front" | "side" | "back"
    facing: int = 0  # side view: +1 faces image-right, -1 image-left
    posture: str = "standing"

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
        cam = self.camera()
        rows = []
        for p in self.people:
            wx, wy = p.path.position(t)
            rows.append((p, wx, wy, *self._relative(p, t)))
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
            view, facing = "front", 0
            if p.view != "front" or p.posture != "standing":
                view, facing = resolve_view(p.view, p.posture, *self._radial_tangential(p, t), p.appearance)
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
                    view=view,
                    facing=facing,
                    posture=p.posture,
                )
            )
        return out

    def _relative(self, p: PersonScript, t: float) -> tuple[float, float]:
        """The person's (x, y) in the robot frame at time t (module docstring)."""
        rx, ry, yaw = self.robot.pose(t)
        wx, wy = p.path.position(t)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = wx - rx, wy - ry
        return (c * dx + s * dy, -s * dx + c * dy)

    def _radial_tangential(self, p: PersonScript, t: float) -> tuple[float, float]:
        """(vr, vt) m/s of the person relative to the robot, central differences over +-VIEW_DT:
        vr = d rho / dt, vt = rho d theta / dt (theta wrapped)."""
        t0, t1 = max(0.0, t - VIEW_DT), t + VIEW_DT
        (x0, y0), (x1, y1) = self._relative(p, t0), self._relative(p, t1)
        r0, r1 = math.hypot(x0, y0), math.hypot(x1, y1)
        dth = (math.atan2(y1, x1) - math.atan2(y0, x0) + math.pi) % (2 * math.pi) - math.pi
        return ((r1 - r0) / (t1 - t0), 0.5 * (r0 + r1) * dth / (t1 - t0))


def wrap_col(u, width: int):
    """Column -> [0, W), also for tiny negatives where np.mod rounds up to exactly W."""
    u = np.mod(np.asarray(u, dtype=float), width)
    return np.where(u >= width, u - width, u)


def speeds(path: Path2D, times: Sequence[float]) -> np.ndarray:
    """Finite-difference speed (m/s) of a path over successive times (for tests and checks)."""
    pts = np.array([path.position(t) for t in times])
    return np.hypot(*np.diff(pts, axis=0).T) / np.diff(np.asarray(times, dtype=float))
