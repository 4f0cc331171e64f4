"""The 3D view (viser): robot, ground, tracks with skeletons, detections and ground truth.

`TrackScene` draws on any viser server: static parts once, then `update(result, gt)` per frame,
with every handle created once and updated in place inside `server.atomic()` (one message burst
per frame). `SceneView` owns the live server, bound to 127.0.0.1 on an internal port; the browser
reaches it only through the FastAPI proxy at /viser/ (same origin, the share tunnel hidden).
`export_recording` replays results through a private server with the scene serializer and
returns a `.viser` recording.

Scene tree names (tests look for these): /robot, /ground/grid, /ground/rings,
/tracks/<id>/body|label|trail|velocity|skeleton, /detections, /ground_truth/<id>/marker|error.
"""
from __future__ import annotations

import contextlib
import io
import logging
import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from pipeline.annotations import AnnotationSet, ground_truth_person
from pipeline.camera import EquirectCamera
from pipeline.config import CameraConfig
from pipeline.types import COCO_SKELETON, FrameResult

from .lift import lift_keypoints, skeleton_segments

log = logging.getLogger("panotrack.server")

HEAD_M = 0.25  # person-height marker = neck height + head
BODY_W = 0.35
RING_MAX_M = 10
GT_MATCH_M = 2.0  # a ground-truth person's error line goes to the nearest track within this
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
    body: object
    label: object
    trail: object
    velocity: object
    skeleton: object
    positions: deque


def _circle(r: float, n: int = 72) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n + 1)
    p = np.stack([r * np.cos(a), r * np.sin(a), np.full_like(a, 0.005)], axis=1)
    return np.stack([p[:-1], p[1:]], axis=1)


def _segments_or_dummy(segs: np.ndarray) -> tuple[np.ndarray, bool]:
    """viser needs at least one segment; an empty set is a hidden zero-length one."""
    if len(segs):
        return segs.astype(np.float32), True
    return np.zeros((1, 2, 3), np.float32), False


class TrackScene:
    def __init__(self, server, camera_config: CameraConfig = CameraConfig(), trail_length: int = 30):
        self.server = server
        self.camera_config = camera_config
        self.trail_length = trail_length
        self._tracks: dict[int, _TrackNodes] = {}
        self._gt: dict[int, tuple[object, object]] = {}
        self._detections = None
        self._camera: EquirectCamera | None = None
        self.frames_drawn = 0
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
        self._detections = sc.add_point_cloud("/detections", points=np.zeros((1, 3), np.float32),
                                              colors=COLORS["detection"], point_size=0.12, point_shape="circle", visible=False)

    def reset(self) -> None:
        """Forget all tracks and ground truth (a new session is shown)."""
        with self.server.atomic():
            for nodes in self._tracks.values():
                for h in (nodes.body, nodes.label, nodes.trail, nodes.velocity, nodes.skeleton):
                    h.remove()
            for marker, err in self._gt.values():
                marker.remove()
                err.remove()
            self._detections.visible = False
        self._tracks.clear()
        self._gt.clear()

    def _camera_for(self, result: FrameResult) -> EquirectCamera:
        w, h = result.image_size
        cam = self._camera
        if cam is None or (cam.width, cam.height) != (w, h):
            c = self.camera_config
            cam = self._camera = EquirectCamera(int(w), int(h), c.fov_h_deg, c.fov_v_deg, c.height_m, c.ankle_height_m)
        return cam

    def update(self, result: FrameResult, annotations: AnnotationSet | None = None) -> None:
        cam = self._camera_for(result)
        sc = self.server.scene
        with self.server.atomic():
            seen = set()
            for t in result.tracks:
                seen.add(t.id)
                kind = "target" if t.is_target else ("track" if t.confirmed else "tentative")
                color = COLORS[kind]
                top = max(float(t.height), 0.3) + HEAD_M
                nodes = self._tracks.get(t.id)
                if nodes is None:
                    base = f"/tracks/{t.id}"
                    nodes = _TrackNodes(
                        body=sc.add_box(f"{base}/body", dimensions=(BODY_W, BODY_W, top), color=color, opacity=0.55),
                        label=sc.add_label(f"{base}/label", f"#{t.id}", anchor="bottom-center"),
                        trail=sc.add_line_segments(f"{base}/trail", points=np.zeros((1, 2, 3), np.float32), colors=color, thickness=0.03),
                        velocity=sc.add_arrows(f"{base}/velocity", points=np.zeros((1, 2, 3), np.float32), colors=color,
                                               shaft_radius=0.025, head_radius=0.06, head_length=0.12),
                        skeleton=sc.add_line_segments(f"{base}/skeleton", points=np.zeros((1, 2, 3), np.float32), colors=color, thickness=0.03),
                        positions=deque(maxlen=self.trail_length),
                    )
                    self._tracks[t.id] = nodes
                x, y = float(t.x), float(t.y)
                nodes.positions.append((x, y))
                nodes.body.position = (x, y, top / 2)
                nodes.body.dimensions = (BODY_W, BODY_W, top)
                nodes.body.color = color
                nodes.label.position = (x, y, top + 0.05)
                nodes.label.text = f"#{t.id} target" if t.is_target else f"#{t.id}"
                p = np.array([(px, py, 0.02) for px, py in nodes.positions], np.float32)
                trail = np.stack([p[:-1], p[1:]], axis=1) if len(p) > 1 else np.zeros((0, 2, 3), np.float32)
                nodes.trail.points, nodes.trail.visible = _segments_or_dummy(trail)
                nodes.trail.colors = np.tile(np.array(color, np.uint8), (max(len(trail), 1), 2, 1))
                v = np.array([[[x, y, 0.05], [x + float(t.vx), y + float(t.vy), 0.05]]], np.float32)
                nodes.velocity.points = v
                nodes.velocity.visible = bool(np.hypot(t.vx, t.vy) > 0.05)
                nodes.velocity.colors = np.tile(np.array(color, np.uint8), (1, 1))
                segs = np.zeros((0, 2, 3), np.float32)
                if t.keypoints is not None:
                    segs = skeleton_segments(lift_keypoints(t.keypoints, cam, x, y), COCO_SKELETON)
                nodes.skeleton.points, nodes.skeleton.visible = _segments_or_dummy(segs)
                nodes.skeleton.colors = np.tile(np.array(color, np.uint8), (max(len(segs), 1), 2, 1))
            for gone in [i for i in self._tracks if i not in seen]:
                n = self._tracks.pop(gone)
                for h in (n.body, n.label, n.trail, n.velocity, n.skeleton):
                    h.remove()
            pts = [(d.x, d.y) for d in result.detections if d.x is not None and d.y is not None]
            if pts:
                self._detections.points = np.array([(x, y, 0.03) for x, y in pts], np.float32)
                self._detections.colors = np.tile(np.array(COLORS["detection"], np.uint8), (len(pts), 1))
                self._detections.visible = True
            else:
                self._detections.visible = False
            self._update_gt(result, annotations)
        self.frames_drawn += 1

    def _update_gt(self, result: FrameResult, annotations: AnnotationSet | None) -> None:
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
        for gone in [i for i in self._gt if i not in seen]:
            marker, err = self._gt.pop(gone)
            marker.remove()
            err.remove()


def _new_server(port: int = 0):
    import viser

    # viser prints its own URL box even when verbose=False; the one URL to open is ours
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    server.gui.configure_theme(show_share_button=False, show_logo=False)
    return server


def _stop_server(server) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


class SceneView:
    """The live 3D view: one viser server on 127.0.0.1, shown through the /viser/ proxy."""

    def __init__(self, settings):
        self.server = _new_server(settings.viser_port)
        self.port = self.server.get_port()  # viser moves on silently when a port is taken
        self._lock = threading.Lock()
        self.scene = TrackScene(self.server, trail_length=settings.trail_length)
        self._status = self.server.gui.add_markdown("waiting for a session")
        self.session_id: str | None = None

    def reset(self, session) -> None:
        with self._lock:
            self.session_id = session.id
            self.scene.reset()
            self._status.content = f"**{session.label}**"

    def update(self, session, shown) -> None:
        with self._lock:
            self.scene.update(shown.result, getattr(session, "annotations", None))

    @property
    def frames_drawn(self) -> int:
        return self.scene.frames_drawn

    def stop(self) -> None:
        try:
            _stop_server(self.server)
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
        _stop_server(server)
