"""The 3D view (viser): robot, ground, tracks with skeletons, detections and ground truth.

`TrackScene` draws on any viser server: static parts once, then `update(result, gt)` per frame,
with every handle created once and updated in place inside `server.atomic()` (one message burst
per frame). `SceneView` owns the live server, bound to 127.0.0.1 on an internal port that answers
only requests carrying this process's key (viser_adapter.py); the browser reaches it only through the
FastAPI proxy at /viser/ (same origin, the share tunnel hidden), which holds the key.
`export_recording` replays results through a private server with the scene serializer and
returns a `.viser` recording.

Scene tree names (tests look for these): /robot, /ground/grid, /ground/rings,
/tracks/<id>/body|label|trail|velocity|skeleton|ellipse, /detections, /ground_truth/<id>/marker|error, /status/frame (text "frame <n> · <strategy>").

Each track's ground ellipse is its 2σ position uncertainty (95 % of the mass for a 2-D Gaussian
is at 2.45σ; 2σ holds 86 %): the covariance C = V diag(λ1, λ2) Vᵀ from the track's `cov` drawn as
p(a) = V diag(2√λ1, 2√λ2) (cos a, sin a). A click on a person's box in the live view selects them
in the page (`on_select`).
"""
from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import CameraConfig
from panotrack.pipeline.io.annotations import AnnotationSet, ground_truth_person
from panotrack.pipeline.types import COCO_SKELETON, FrameResult

from panotrack.app.server.view3d.lift import lift_keypoints, limb_segments
from panotrack.app.server.view3d.viser_adapter import new_key, start_server, stop_server, sweep_replay_buffer

log = logging.getLogger("panotrack.server")

HEAD_M = 0.25  # person-height marker = neck height + head
BODY_W = 0.35
RING_MAX_M = 10
GT_MATCH_M = 2.0  # a ground-truth person's error line goes to the nearest track within this
ELLIPSE_SIGMAS = 2.0
TOMBSTONE_SWEEP_EVERY = 25  # frames between two sweeps of viser's replay buffer (besides removals)
ELLIPSE_STEPS = 48
_UNIT_CIRCLE = np.stack([np.cos(np.linspace(0, 2 * np.pi, ELLIPSE_STEPS + 1)),
                         np.sin(np.linspace(0, 2 * np.pi, ELLIPSE_STEPS + 1))])  # (2, steps + 1)
COLORS = {
    "target": (235, 90, 30),
    "track": (40, 120, 230),
    "tentative": (150, 150, 170),
    "gt": (30, 170, 60),
    "detection": (120, 120, 120),
    "error": (220, 30, 30),
    "robot": (70, 70, 80),
}


@dataclass
class _TrackNodes:
    """One track's handles. The children hang under the /tracks/<id> frame, so moving the person
    is one position update; everything else is sent only when it changes (kind, text, height),
    and the segment arrays keep a fixed length (unused limbs / trail steps are zero-length), so
    their colours are sent once."""

    root: object
    body: object
    label: object
    trail: object
    velocity: object
    skeleton: object
    ellipse: object
    positions: deque
    kind: str = ""
    top: float = 0.0
    text: str = ""
    vel_visible: bool = True
    skel_visible: bool = True

    def handles(self) -> tuple:
        return (self.body, self.label, self.trail, self.velocity, self.skeleton, self.ellipse, self.root)


def _circle(r: float, n: int = 72) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n + 1)
    p = np.stack([r * np.cos(a), r * np.sin(a), np.full_like(a, 0.005)], axis=1)
    return np.stack([p[:-1], p[1:]], axis=1)


def ellipse_segments(cov, sigmas: float = ELLIPSE_SIGMAS, z: float = 0.01) -> np.ndarray:
    """(ELLIPSE_STEPS, 2, 3) line segments of the sigmas-σ ellipse of a 2×2 covariance (module docstring)."""
    lam, vec = np.linalg.eigh(np.asarray(cov, float))
    pts = vec @ (sigmas * np.sqrt(np.clip(lam, 0.0, None))[:, None] * _UNIT_CIRCLE)  # (2, steps + 1)
    p = np.concatenate([pts.T, np.full((pts.shape[1], 1), z)], axis=1).astype(np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


class TrackScene:
    def __init__(self, server, camera_config: CameraConfig = CameraConfig(), trail_length: int = 30, on_select=None):
        self.server = server
        self.on_select = on_select  # track id -> None, called when a person is clicked in the view
        self.camera_config = camera_config
        self.trail_length = trail_length
        self._tracks: dict[int, _TrackNodes] = {}
        self._gt: dict[int, tuple[object, object]] = {}
        self._detections = None
        self._camera: EquirectCamera | None = None
        self.frames_drawn = 0
        self.last_frame: int | None = None
        self._draw_static()

    def _draw_static(self) -> None:
        sc = self.server.scene
        h = self.camera_config.height_m
        sc.add_box("/robot/base", dimensions=(0.5, 0.4, 0.3), color=COLORS["robot"], position=(0, 0, 0.15))
        sc.add_box("/robot/mast", dimensions=(0.04, 0.04, h - 0.3), color=COLORS["robot"], position=(0, 0, 0.3 + (h - 0.3) / 2))
        sc.add_icosphere("/robot/camera", radius=0.07, color=(20, 20, 20), position=(0, 0, h))
        sc.add_arrows("/robot/forward", points=np.array([[[0.3, 0, 0.3], [0.8, 0, 0.3]]], np.float32),
                      colors=COLORS["robot"], shaft_radius=0.02, head_radius=0.05, head_length=0.1)
        sc.add_grid("/ground/grid", width=2 * RING_MAX_M, height=2 * RING_MAX_M, cell_size=0.5, section_size=1.0, plane="xy")
        rings = np.concatenate([_circle(r) for r in range(1, RING_MAX_M + 1)])
        sc.add_line_segments("/ground/rings", points=rings.astype(np.float32), colors=(160, 160, 200), thickness=0.01)
        for r in (1, 2, 3, 5, RING_MAX_M):
            sc.add_label(f"/ground/ring_labels/{r}m", f"{r} m", position=(r, 0.05, 0.01), font_screen_scale=0.7)
        self._frame_label = sc.add_label("/status/frame", "no frame yet", position=(0, 0, h + 0.45), anchor="bottom-center")
        self._detections = sc.add_point_cloud("/detections", points=np.zeros((1, 3), np.float32),
                                              colors=COLORS["detection"], point_size=0.12, point_shape="circle", visible=False)

    def reset(self) -> None:
        """Forget all tracks and ground truth (a new session is shown)."""
        with self.server.atomic():
            for nodes in self._tracks.values():
                for h in nodes.handles():
                    h.remove()
            for marker, err in self._gt.values():
                marker.remove()
                err.remove()
            self._detections.visible = False
        self._tracks.clear()
        self._gt.clear()
        self.sweep_tombstones()

    def sweep_tombstones(self) -> None:
        """Drop what removed nodes left in viser's replay buffer. viser keeps every message a
        browser that connects later must replay; a removed node's creation goes, but its removal
        (and click-binding reset) stays, and viser sweeps those only when a browser connects. A
        server nobody watches for a day would keep ~8 messages for every person it ever saw, and
        the next browser would replay them all. viser's own sweep keeps any removal a connected
        browser has not received yet (its deletion floor), so calling it any time is safe."""
        sweep_replay_buffer(self.server)

    def _camera_for(self, result: FrameResult) -> EquirectCamera:
        w, h = result.image_size
        cam = self._camera
        if cam is None or (cam.width, cam.height) != (w, h):
            c = self.camera_config
            cam = self._camera = EquirectCamera(int(w), int(h), c.fov_h_deg, c.fov_v_deg, c.height_m, c.ankle_height_m)
        return cam

    def _new_track(self, tid: int, color, top: float) -> _TrackNodes:
        sc = self.server.scene
        base = f"/tracks/{tid}"
        n_trail = max(self.trail_length - 1, 1)
        nodes = _TrackNodes(
            root=sc.add_frame(base, show_axes=False),
            body=sc.add_box(f"{base}/body", dimensions=(BODY_W, BODY_W, top), color=color, opacity=0.55, position=(0, 0, top / 2)),
            label=sc.add_label(f"{base}/label", f"#{tid}", anchor="bottom-center", position=(0, 0, top + 0.05)),
            trail=sc.add_line_segments(f"{base}/trail", points=np.zeros((n_trail, 2, 3), np.float32), colors=color, thickness=0.03),
            velocity=sc.add_arrows(f"{base}/velocity", points=np.zeros((1, 2, 3), np.float32), colors=color,
                                   shaft_radius=0.025, head_radius=0.06, head_length=0.12),
            skeleton=sc.add_line_segments(f"{base}/skeleton", points=np.zeros((len(COCO_SKELETON), 2, 3), np.float32),
                                          colors=color, thickness=0.03),
            ellipse=sc.add_line_segments(f"{base}/ellipse", points=np.zeros((ELLIPSE_STEPS, 2, 3), np.float32),
                                         colors=color, thickness=0.02),
            positions=deque(maxlen=self.trail_length), top=top,
        )
        if self.on_select is not None:
            nodes.body.on_click(lambda _event, tid=tid: self.on_select(tid))
        return nodes

    def _update_track(self, nodes: _TrackNodes, t, cam: EquirectCamera) -> None:
        kind = "target" if t.is_target else ("track" if t.confirmed else "tentative")
        color = COLORS[kind]
        x, y = float(t.x), float(t.y)
        nodes.root.position = (x, y, 0.0)
        top = max(float(t.height), 0.3) + HEAD_M
        if abs(top - nodes.top) > 0.05:
            nodes.top = top
            nodes.body.dimensions = (BODY_W, BODY_W, top)
            nodes.body.position = (0.0, 0.0, top / 2)
            nodes.label.position = (0.0, 0.0, top + 0.05)
        if kind != nodes.kind:
            nodes.kind = kind
            c = np.array(color, np.uint8)
            nodes.body.color = color
            nodes.trail.colors = np.broadcast_to(c, nodes.trail.points.shape).copy()
            nodes.skeleton.colors = np.broadcast_to(c, nodes.skeleton.points.shape).copy()
            nodes.ellipse.colors = np.broadcast_to(c, nodes.ellipse.points.shape).copy()
            nodes.velocity.colors = c[None].copy()
        text = f"#{t.id} target" if t.is_target else f"#{t.id}"
        if text != nodes.text:
            nodes.text = nodes.label.text = text
        # trail: world positions -> this track's local frame, padded at the oldest point
        nodes.positions.append((x, y))
        p = np.array(nodes.positions, np.float32) - np.array([x, y], np.float32)
        p = np.concatenate([p, np.full((len(p), 1), 0.02, np.float32)], axis=1)
        n_trail = nodes.trail.points.shape[0]
        seg = np.repeat(p[:1][None], n_trail, axis=0).reshape(n_trail, 1, 3).repeat(2, axis=1)
        if len(p) > 1:
            seg[-(len(p) - 1):] = np.stack([p[:-1], p[1:]], axis=1)
        nodes.trail.points = seg
        moving = bool(np.hypot(t.vx, t.vy) > 0.05)
        if moving:
            nodes.velocity.points = np.array([[[0, 0, 0.05], [float(t.vx), float(t.vy), 0.05]]], np.float32)
        if moving != nodes.vel_visible:
            nodes.vel_visible = nodes.velocity.visible = moving
        cov = t.extra.get("cov") if isinstance(t.extra, dict) else None
        if cov is not None:
            nodes.ellipse.points = ellipse_segments(cov)
        has_skel = t.keypoints is not None
        if has_skel:
            pts = lift_keypoints(t.keypoints, cam, x, y) - np.array([x, y, 0.0])
            nodes.skeleton.points = limb_segments(pts, COCO_SKELETON)
        if has_skel != nodes.skel_visible:
            nodes.skel_visible = nodes.skeleton.visible = has_skel

    def update(self, result: FrameResult, annotations: AnnotationSet | None = None) -> None:
        cam = self._camera_for(result)
        if self.last_frame is not None and result.frame < self.last_frame:
            for nodes in self._tracks.values():  # a seek back: the trails are of the future now
                nodes.positions.clear()
        with self.server.atomic():
            seen = set()
            for t in result.tracks:
                seen.add(t.id)
                nodes = self._tracks.get(t.id)
                if nodes is None:
                    top = max(float(t.height), 0.3) + HEAD_M
                    nodes = self._tracks[t.id] = self._new_track(t.id, COLORS["tentative"], top)
                self._update_track(nodes, t, cam)
            gone = [i for i in self._tracks if i not in seen]
            for tid in gone:
                for h in self._tracks.pop(tid).handles():
                    h.remove()
            pts = [(d.x, d.y) for d in result.detections if d.x is not None and d.y is not None]
            if pts:
                self._detections.points = np.array([(x, y, 0.03) for x, y in pts], np.float32)
                self._detections.colors = np.tile(np.array(COLORS["detection"], np.uint8), (len(pts), 1))
                self._detections.visible = True
            else:
                self._detections.visible = False
            removed = self._update_gt(result, annotations) or bool(gone)
            # one text per frame: the browser test and the benchmark count 3D updates with it
            self._frame_label.text = f"frame {result.frame} · {result.strategy}"
        self.frames_drawn += 1
        self.last_frame = result.frame
        if removed or self.frames_drawn % TOMBSTONE_SWEEP_EVERY == 0:
            self.sweep_tombstones()  # now, and again later for what a browser had not received yet

    def _update_gt(self, result: FrameResult, annotations: AnnotationSet | None) -> bool:
        """Draw the ground truth of this frame; True when a person's markers were removed."""
        sc = self.server.scene
        people = []
        if annotations is not None:
            try:
                cam = annotations.camera_model(result.frame)
                for a in annotations.for_frame(result.frame):
                    g = ground_truth_person(a, cam)
                    if g is not None and np.isfinite(g[0]) and np.isfinite(g[1]):
                        people.append((a.track_id, float(g[0]), float(g[1]), a.is_target))
            except Exception as exc:  # bad ground truth must not stop the view
                log.debug("ground truth for frame %s skipped: %s", result.frame, exc)
        seen = set()
        tracks = [(float(t.x), float(t.y), t.is_target) for t in result.tracks]
        for tid, gx, gy, is_target in people:
            seen.add(tid)
            nodes = self._gt.get(tid)
            if nodes is None:
                base = f"/ground_truth/{tid}"
                nodes = (
                    sc.add_icosphere(f"{base}/marker", radius=0.15, color=COLORS["gt"], wireframe=True),
                    sc.add_line_segments(f"{base}/error", points=np.zeros((1, 2, 3), np.float32), colors=COLORS["error"], thickness=0.025),
                )
                self._gt[tid] = nodes
            marker, err = nodes
            marker.position = (gx, gy, 0.15)
            match = None
            if is_target:
                match = next(((x, y) for x, y, tg in tracks if tg), None)
            if match is None and tracks:
                d = [np.hypot(x - gx, y - gy) for x, y, _ in tracks]
                i = int(np.argmin(d))
                if d[i] <= GT_MATCH_M:
                    match = tracks[i][:2]
            if match is not None:
                err.points = np.array([[[gx, gy, 0.04], [match[0], match[1], 0.04]]], np.float32)
            err.visible = match is not None
        gone = [i for i in self._gt if i not in seen]
        for tid in gone:
            marker, err = self._gt.pop(tid)
            marker.remove()
            err.remove()
        return bool(gone)


def _new_server(port: int = 0, key: str | None = None):
    """A viser server on 127.0.0.1 whose port answers only requests carrying `key`
    (viser_adapter.py; a fresh key nobody holds when none is given: a private server)."""
    server = start_server(port, key)
    server.gui.configure_theme(show_share_button=False, show_logo=False)
    # No shadow maps: with them each frame is drawn several more times (cascades, soft filtering).
    # A GPU does not care, but a viewer without one (software WebGL on one core, as in
    # `bench-server`) draws 0.9 frames/s instead of 8 and shows one tracker frame in ten.
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    # behind and above the robot, looking ahead: forward (+x) points into the screen
    server.initial_camera.position = (-5.0, 0.0, 4.5)
    server.initial_camera.look_at = (2.0, 0.0, 0.0)
    return server


class SceneView:
    """The live 3D view: one viser server on 127.0.0.1, shown through the /viser/ proxy."""

    def __init__(self, settings):
        self.key = new_key()  # what the /viser/ws proxy shows viser's port (viser_adapter.py)
        self.server = _new_server(settings.viser_port, self.key)
        self.port = self.server.get_port()  # viser moves on silently when a port is taken
        self._lock = threading.Lock()
        self.scene = TrackScene(self.server, trail_length=settings.trail_length, on_select=self._select)
        self._status = self.server.gui.add_markdown("waiting for a session")
        self.session_id: str | None = None
        self._session = None

    def _select(self, track_id: int) -> None:
        """A person clicked in the 3D view: the pages showing this session select them too."""
        s = self._session
        if s is not None:
            s.broadcaster.publish(("select", track_id))

    def reset(self, session) -> None:
        with self._lock:
            self.session_id = session.id
            self._session = session
            self.scene.reset()
            self._status.content = f"**{session.label}**"

    def forget(self, session) -> None:
        """A deleted session: no longer shown, nor held (its frames and model are freed)."""
        with self._lock:
            if self._session is session:
                self.session_id, self._session = None, None
                self.scene.reset()

    def update(self, session, shown) -> None:
        with self._lock:
            self.scene.update(shown.result, getattr(session, "annotations", None))

    @property
    def frames_drawn(self) -> int:
        return self.scene.frames_drawn

    def stop(self) -> None:
        try:
            stop_server(self.server)
        except Exception:
            log.exception("stopping viser")


def export_recording(results: list[FrameResult], annotations: AnnotationSet | None, fps: float,
                     trail_length: int = 30) -> bytes:
    """Replay results through a private viser server with the scene serializer -> `.viser` bytes."""
    server = _new_server(0)
    try:
        scene = TrackScene(server, trail_length=trail_length)
        rec = server.get_scene_serializer()
        prev_t = None
        for r in results:
            if prev_t is not None:
                rec.insert_sleep(max(0.0, float(r.t) - prev_t) if r.t > prev_t else 1.0 / max(fps, 1e-3))
            prev_t = float(r.t)
            scene.update(r, annotations)
        rec.insert_sleep(0.5)
        return rec.serialize()
    finally:
        stop_server(server)
