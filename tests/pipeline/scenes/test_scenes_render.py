"""Rendering: billboards land exactly on the ground truth, the background shifts with the robot's
turn and carries texture, rendering is deterministic, the mp4 is written atomically."""
import json
import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.annotations import load_annotations
from panotrack.pipeline.scenes.background import BackgroundRenderer, build_environment
from panotrack.pipeline.scenes.people import CutOut
from panotrack.pipeline.scenes.render import PeopleRenderer, PreparedCutOut, SceneRenderer
from panotrack.pipeline.scenes.script import PersonScript, RobotPath, Scene, Stand
from panotrack.pipeline.scenes.suite import get_scene
from panotrack.pipeline.scenes.video import render_scene

from scene_fixtures import marker_cutout

W, H = 960, 480


def blob_centre(frame, colour):
    """Centroid weighted by how much one channel beats the other two (a blurred marker keeps its
    centroid), circular in u (the blob may straddle the seam). Pixel (i, j) is centred at i + 0.5."""
    f = frame.astype(float)
    ch = int(np.argmax(colour))
    w = np.clip(f[..., ch] - np.delete(f, ch, axis=2).max(axis=2), 0, None)
    v, u = np.nonzero(w > 0)
    assert w.sum() > 200, "marker not found"
    wt = w[v, u]
    ang = (u + 0.5) / frame.shape[1] * 2 * np.pi
    uc = (np.arctan2((wt * np.sin(ang)).sum(), (wt * np.cos(ang)).sum()) / (2 * np.pi) * frame.shape[1]) % frame.shape[1]
    return uc, ((v + 0.5) * wt).sum() / wt.sum()


def _du(a, b, w=W):
    return abs((a - b + w / 2) % w - w / 2)


def one_person_scene(x, y, height=1.8, robot=RobotPath()):
    return Scene("one", "", 1.0, (PersonScript(1, True, height, 0, Stand(x, y)),), robot, width=W, height=H, fps=5)


@pytest.mark.parametrize("x,y,lean", [(2.0, 0.0, 0.0), (1.2, 0.9, 0.1), (-3.0, 0.01, 0.0), (0.5, -4.0, -0.1)])
def test_cutout_neck_and_ankle_land_on_the_ground_truth_pixels(x, y, lean):
    scene = one_person_scene(x, y)
    (p,) = scene.truth_at(0)
    frame = np.zeros((H, W, 3), np.uint8)
    PeopleRenderer(scene.camera()).draw(frame, None, PreparedCutOut.of(marker_cutout(lean=lean)), p)
    nu, nv = blob_centre(frame, (0, 0, 255))
    au, av = blob_centre(frame, (255, 0, 0))
    # the marker squares are a few panorama pixels wide: their centroids sit within ~0.5 px
    assert _du(nu, p.neck_px[0]) < 0.6 and abs(nv - p.neck_px[1]) < 0.6
    assert _du(au, p.ankle_px[0]) < 0.6 and abs(av - p.ankle_px[1]) < 0.6


def test_person_at_the_seam_is_drawn_on_both_edges():
    scene = one_person_scene(-2.0, 0.0)  # straight behind: bearing 180 deg, column 0 == W
    frame = np.zeros((H, W, 3), np.uint8)
    PeopleRenderer(scene.camera()).draw(frame, None, PreparedCutOut.of(marker_cutout()), scene.truth_at(0)[0])
    cols = np.flatnonzero(frame.any(axis=(0, 2)))
    assert 0 in cols and W - 1 in cols and len(cols) < W / 4


def test_farther_person_is_hidden_by_nearer_one_and_by_nearer_background():
    near = PersonScript(1, False, 1.8, 0, Stand(1.5, 0.0))
    far = PersonScript(2, True, 1.8, 1, Stand(4.0, 0.0))
    scene = Scene("two", "", 1.0, (far, near), RobotPath(), width=W, height=H, fps=5)
    c = PreparedCutOut.of(marker_cutout())
    grey = PreparedCutOut.of(CutOut("grey", np.full((200, 41, 4), 200, np.uint8), (20.5, 40.5), (17.5, 180.5), (23.5, 180.5)))
    truth = scene.truth_at(0)
    frame = np.zeros((H, W, 3), np.uint8)
    PeopleRenderer(scene.camera()).draw_all(frame, None, [(c if p.id == 2 else grey, p) for p in truth])
    d = np.abs(frame.astype(int) - (0, 0, 255)).sum(axis=2)
    assert not np.any(d < 90)  # the far person's red neck marker is covered
    # a wall 3 m ahead hides a person at 4 m
    frame = np.zeros((H, W, 3), np.uint8)
    depth = np.full((H, W), 3.0, np.float32)
    PeopleRenderer(scene.camera()).draw(frame, depth, c, truth[0])
    assert not frame.any()


def _feet_cutout(shoe_px: int) -> PreparedCutOut:
    """Grey body, neck row 40.5, ankle row 180.5, then `shoe_px` rows of green shoe below it."""
    img = np.zeros((181 + shoe_px, 41, 4), np.uint8)
    img[10:180, 5:36] = (128, 128, 128, 255)
    img[180:, 5:36] = (0, 255, 0, 255)
    return PreparedCutOut.of(CutOut("feet", img, (20.5, 40.5), (17.5, 180.5), (23.5, 180.5)))


def _floor_depth(cam) -> np.ndarray:
    rows = np.arange(H)
    phi = np.radians(90.0 - (rows + 0.5) * 180.0 / H)
    floor = np.where(phi < 0, cam.height_m / np.tan(np.maximum(-phi, 1e-9)), np.inf)
    return np.repeat(floor[:, None], W, axis=1).astype(np.float32)


def _shoe_rows(frame) -> np.ndarray:
    return np.flatnonzero(((frame[..., 1] > 200) & (frame[..., 2] < 60)).any(axis=1))


def test_feet_below_the_ankle_go_down_to_the_floor_then_lie_on_it_and_are_not_hidden_by_it():
    """A photo's shoes reach t_max = 20 s below the ankle (s m per cut-out px, ~0.2 m): on the
    billboard they go down to z = 0, then lie on the floor toward the camera, ending t_max - k in
    front of the person; the floor does not hide them, a wall in front still does."""
    scene = one_person_scene(3.0, 0.0)
    cam = scene.camera()
    p = scene.truth_at(0)[0]
    s = (p.neck_height - cam.ankle_height_m) / 140.0
    toe = 20 * s - cam.ankle_height_m  # how far the soles reach toward the camera, m
    assert toe > 0.05
    frame = np.zeros((H, W, 3), np.uint8)
    PeopleRenderer(cam).draw(frame, _floor_depth(cam), _feet_cutout(20), p)
    rows = _shoe_rows(frame)
    _, v_ankle = cam.project(3.0, 0.0, cam.ankle_height_m)
    _, v_toe = cam.project(3.0 - toe, 0.0, 0.0)
    assert rows.min() <= v_ankle + 1
    assert abs(rows.max() + 0.5 - v_toe) <= 1.0  # the last shoe row is the floor point toe m ahead
    frame = np.zeros((H, W, 3), np.uint8)
    PeopleRenderer(cam).draw(frame, np.minimum(_floor_depth(cam), 2.5), _feet_cutout(20), p)  # a wall 2.5 m ahead
    assert not frame.any()


def test_a_far_persons_shoes_end_at_the_floor_not_under_it():
    """The range bias this geometry removed: 10 m away, camera 1.2 m up, 480 rows (0.375 deg per
    row, horizon at row 240), shoes 60 cut-out px (t_max ~ 0.59 m) below the ankle. The floor at
    10 m is at 6.84 deg down (row 258.25) and the soles' farthest reach toward the camera, 9.51 m,
    at 7.19 deg (row 259.2); a flat billboard would have hung them to z = -0.49 m, 9.59 deg
    (row 265.6), where a pose model reads the ankle too low and the range ~5 % short."""
    scene = one_person_scene(10.0, 0.0)
    cam = scene.camera()
    p = scene.truth_at(0)[0]
    s = (p.neck_height - cam.ankle_height_m) / 140.0
    assert 0.58 < 60 * s < 0.61
    frame = np.zeros((H, W, 3), np.uint8)
    PeopleRenderer(cam).draw(frame, _floor_depth(cam), _feet_cutout(60), p)
    rows = _shoe_rows(frame)
    v_floor = 240 + math.degrees(math.atan(1.2 / 10.0)) / 0.375
    assert abs(v_floor - 258.25) < 0.01
    assert 257 <= rows.max() <= 259  # last drawn row: 258 (floor) or 259 (a toe pixel's footprint)
    assert rows.max() < 262  # nowhere near 265.6, the flat billboard's soles


def test_turning_robot_shifts_the_panorama_and_the_texture_shows_it():
    scene = replace(get_scene("robot_turning"), width=W, height=H)
    bg = BackgroundRenderer(build_environment(scene), scene.camera())
    base, _ = bg.render((0.0, 0.0, 0.0))
    turned, _ = bg.render((0.0, 0.0, math.radians(10.0)))  # the shift path
    full, _ = bg._render(0.0, 0.0, math.radians(10.0))  # the full ray cast
    assert np.mean(np.abs(turned.astype(int) - full.astype(int))) < 4.0
    # the horizon band has enough texture for a visual yaw estimate: phase correlation of the
    # band finds the 10 deg turn (W/36 columns to the right)
    band = slice(int(0.30 * H), int(0.50 * H))
    g = lambda im: cv2.cvtColor(im[band], cv2.COLOR_BGR2GRAY).astype(np.float32)
    (shift, _), response = cv2.phaseCorrelate(g(base), g(full))
    assert shift == pytest.approx(W / 36, abs=1.0) and response > 0.2


def test_driving_robot_renders_a_new_view_and_depth():
    scene = replace(get_scene("robot_driving"), width=W, height=H)
    bg = BackgroundRenderer(build_environment(scene), scene.camera())
    a, da = bg.render((0.0, 0.0, 0.0))
    b, db = bg.render((2.0, 0.0, 0.0))
    assert np.mean(np.abs(a.astype(int) - b.astype(int))) > 5
    # straight down: the floor 1.2 m below; the horizon band ahead is nearer after driving 2 m
    assert da[-1, W // 2] == pytest.approx(scene.camera_height_m / math.tan(math.radians(90 - 90 / H)), rel=1e-3)
    assert db[int(0.45 * H), W // 2] < da[int(0.45 * H), W // 2]


def test_rendering_is_deterministic_from_the_seed():
    cut = [marker_cutout()]
    s1 = replace(get_scene("indoor_demo", seed=3), width=W, height=H)
    s2 = replace(get_scene("indoor_demo", seed=4), width=W, height=H)
    a = SceneRenderer(s1, cutouts=cut).render(40)[0]
    b = SceneRenderer(s1, cutouts=cut).render(40)[0]
    c = SceneRenderer(s2, cutouts=cut).render(40)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_render_scene_writes_video_annotations_and_odometry(tmp_path):
    scene = replace(get_scene("robot_turning"), width=W, height=H, duration_s=0.5)
    result = render_scene(scene, tmp_path, cutouts=[marker_cutout()])
    cap = cv2.VideoCapture(str(result.video))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == scene.n_frames == 15
    ok, frame = cap.read()
    assert ok and frame.shape == (H, W, 3)
    ann = load_annotations(result.annotations)
    assert len(ann.images) == 15 and len(ann.annotations) == 15 * len(scene.people)
    assert ann.target_track_id == scene.target_id and ann.video == "robot_turning.mp4"
    a = ann.for_frame(7)[0]
    p = next(t for t in scene.truth_at(7) if t.id == a.track_id)
    assert a.joint("neck") == (pytest.approx(p.neck_px[0], abs=0.01), pytest.approx(p.neck_px[1], abs=0.01))
    assert a.position == (pytest.approx(p.x, abs=1e-4), pytest.approx(p.y, abs=1e-4))
    assert a.neck_height == pytest.approx(p.neck_height, abs=1e-4)
    raw = json.loads(result.annotations.read_text())
    assert raw["camera"]["height_m"] == 1.2 and raw["scene"]["name"] == "robot_turning"
    lines = result.odometry.read_text().splitlines()
    assert lines[0] == "t,x,y,yaw" and len(lines) == 16
    assert sorted(x.name for x in tmp_path.iterdir()) == ["robot_turning.json", "robot_turning.mp4", "robot_turning.odometry.csv"]


def test_a_failed_render_leaves_no_video_under_the_final_name(tmp_path, monkeypatch):
    scene = replace(get_scene("target_ahead"), width=W, height=H, duration_s=0.5)
    calls = {"n": 0}
    real = PeopleRenderer.draw_all

    def boom(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 5:
            raise RuntimeError("disk on fire")
        return real(self, *a, **k)

    monkeypatch.setattr(PeopleRenderer, "draw_all", boom)
    with pytest.raises(RuntimeError):
        render_scene(scene, tmp_path, cutouts=[marker_cutout()])
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_folder_is_a_clear_error(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    scene = replace(get_scene("target_ahead"), width=W, height=H, duration_s=0.2)
    with pytest.raises(InputError, match="output folder .* (not writable|is a file)"):
        render_scene(scene, f / "sub", cutouts=[marker_cutout()])
    with pytest.raises(InputError, match="is a file"):
        render_scene(scene, f, cutouts=[marker_cutout()])
