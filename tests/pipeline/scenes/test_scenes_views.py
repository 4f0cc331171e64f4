"""Side-, back-view and seated people: view labels, masks, postures, the drawn view, vtest.avi provisioning."""
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from panotrack.pipeline.errors import InputError, PanotrackError
from panotrack.pipeline.scenes import sample_video, video_people
from panotrack.pipeline.scenes.people import CutOut, Looks, looks_of, seated
from panotrack.pipeline.scenes.script import PersonScript, Scene, Stand, Walk, resolve_view
from panotrack.pipeline.scenes.video_people import fill_holes, foreground_mask, view_label, walking_agrees
from panotrack.pipeline.types import KP

from scene_fixtures import marker_cutout


def skeleton(ls_u, rs_u, face=0.9, nose_u=None, neck_v=100.0, ankle_v=200.0):
    """(17, 3) keypoints: shoulders at neck_v, ankles at ankle_v (length 100 px), face scores `face`."""
    kp = np.zeros((17, 3))
    kp[:, 2] = 0.9
    neck_u = (ls_u + rs_u) / 2
    kp[KP["left_shoulder"]] = (ls_u, neck_v, 0.9)
    kp[KP["right_shoulder"]] = (rs_u, neck_v, 0.9)
    kp[KP["left_ankle"]] = (neck_u + 5, ankle_v, 0.9)
    kp[KP["right_ankle"]] = (neck_u - 5, ankle_v, 0.9)
    for j in ("nose", "left_eye", "right_eye"):
        kp[KP[j]] = (nose_u if nose_u is not None else neck_u, neck_v - 20, face)
    return kp


# -- view labels (video_people.view_label) -------------------------------------------------------


def test_front_view_left_shoulder_on_the_images_right_and_face_seen():
    # r = (60 - 40) / 100 = 0.20 >= 0.15, face 0.9
    assert view_label(skeleton(60.0, 40.0)) == ("front", 0)


def test_back_view_shoulders_reversed_and_no_face():
    # r = (40 - 60) / 100 = -0.20, nose and eyes 0.1 < 0.5
    assert view_label(skeleton(40.0, 60.0, face=0.1)) == ("back", 0)


def test_reversed_shoulders_with_a_face_seen_is_no_clear_view():
    assert view_label(skeleton(40.0, 60.0, face=0.9)) == (None, 0)


def test_side_view_narrow_shoulders_and_the_nose_gives_the_facing():
    # r = 4 / 100 = 0.04 < 0.10; nose 8 px (0.08 > 0.05 of the length) left of the neck: faces left
    assert view_label(skeleton(52.0, 48.0, nose_u=42.0)) == ("side", -1)
    assert view_label(skeleton(52.0, 48.0, nose_u=58.0)) == ("side", 1)
    # the nose over the neck (0.02 of the length): which way it faces is not clear
    assert view_label(skeleton(52.0, 48.0, nose_u=52.0)) == (None, 0)


def test_three_quarter_views_and_degenerate_skeletons_are_not_labelled():
    assert view_label(skeleton(62.0, 50.0)) == (None, 0)  # r = 0.12: between SIDE_RATIO and FRONTAL_RATIO
    assert view_label(skeleton(60.0, 40.0, ankle_v=90.0)) == (None, 0)  # ankles above the neck


def test_walking_direction_must_agree_with_the_view():
    a = np.array([100.0, 100.0])
    assert walking_agrees("side", 1, a, a + (10, 2))  # across, to the right
    assert not walking_agrees("side", -1, a, a + (10, 2))  # facing left, walking right
    assert not walking_agrees("side", 1, a, a + (10, 6))  # |du| < 2 |dv|: too much depth motion
    assert walking_agrees("back", 0, a, a + (2, -8))  # up the image: away from the camera
    assert not walking_agrees("back", 0, a, a + (2, 8))
    assert walking_agrees("front", 0, a, a + (-1, 6))
    assert not walking_agrees("side", 1, a, a + (2, 0))  # 2 px: standing, not walking
    assert not walking_agrees("side", 1, None, a)


# -- the mask from the median background ------------------------------------------------------------


def test_median_background_drops_a_moving_person():
    frames = [np.full((20, 30, 3), 100, np.uint8) for _ in range(5)]
    frames[1][5:10, 5:10] = 0  # a person passing, in one frame of five
    assert (video_people.median_background(frames) == 100).all()


def test_foreground_mask_cuts_the_person_that_differs_from_the_background():
    rng = np.random.default_rng(0)
    bg = np.clip(120 + rng.normal(0, 3, (200, 200, 3)), 0, 255).astype(np.uint8)
    frame = bg.copy()
    frame[60:160, 90:110] = (30, 30, 160)  # a red 20 x 100 px "person", column 90-109, rows 60-159
    frame[140:150, 77:83] = (0, 0, 0)  # something else that changed: in the box's margin, far from the skeleton
    kp = np.zeros((17, 3))
    kp[:, 2] = 0.9
    for j, (u, v) in {"nose": (100, 62), "left_eye": (101, 61), "right_eye": (99, 61), "left_ear": (102, 62), "right_ear": (98, 62),
                      "left_shoulder": (104, 75), "right_shoulder": (96, 75), "left_elbow": (105, 95), "right_elbow": (95, 95),
                      "left_wrist": (105, 112), "right_wrist": (95, 112), "left_hip": (103, 115), "right_hip": (97, 115),
                      "left_knee": (103, 138), "right_knee": (97, 138), "left_ankle": (103, 156), "right_ankle": (97, 156)}.items():
        kp[KP[j], :2] = (u, v)
    bgra, (a0, b0) = foreground_mask(frame, bg, (88.0, 58.0, 112.0, 161.0), kp)
    alpha = bgra[..., 3]
    # cropped to the person: within 2 px of its 20 x 100 rectangle (the blurred difference and
    # the soft edge reach a pixel or two out), the distractor left out
    assert 88 <= a0 <= 90 and 58 <= b0 <= 60
    assert 20 <= bgra.shape[1] <= 24 and 100 <= bgra.shape[0] <= 104
    person = np.zeros(frame.shape[:2], bool)
    person[60:160, 90:110] = True
    drawn = np.zeros(frame.shape[:2], bool)
    drawn[b0:b0 + alpha.shape[0], a0:a0 + alpha.shape[1]] = alpha > 128
    assert (drawn == person).mean() > 0.995 and drawn[person].mean() > 0.98
    assert (alpha > 0).sum() < 1.2 * person.sum()


def test_fill_holes_fills_a_coats_fold_but_not_the_gap_between_the_legs():
    fg = np.zeros((40, 30), np.uint8)
    fg[2:38, 5:25] = 1
    fg[8:12, 12:16] = 0  # a fold inside the coat: differs from the background
    fg[25:38, 13:17] = 0  # between the legs, open at the bottom: stays out anyway
    fg[20:24, 12:16] = 0  # an enclosed hole showing the pavement: diff 0
    diff = np.full(fg.shape, 60.0)
    diff[20:24, 12:16] = 0.0
    out = fill_holes(fg, diff)
    assert out[8:12, 12:16].all() and not out[20:24, 12:16].any() and not out[30, 14]


# -- postures and the drawn view -------------------------------------------------------------------


def test_seated_neck_height_is_seat_plus_hip_offset_plus_torso():
    stand = PersonScript(1, False, 1.75, 0, Stand(2.0, 0.0))
    sit = PersonScript(1, False, 1.75, 0, Stand(2.0, 0.0), posture="sitting")
    assert stand.neck_height == pytest.approx(0.82 * 1.75)  # 1.435 m
    assert sit.neck_height == pytest.approx(0.45 + 0.08 + (0.82 - 0.53) * 1.75)  # 1.0375 m
    with pytest.raises(InputError, match="posture"):
        PersonScript(1, False, 1.75, 0, Stand(2.0, 0.0), posture="lying")
    with pytest.raises(InputError, match="view"):
        PersonScript(1, False, 1.75, 0, Stand(2.0, 0.0), view="top")


def test_the_seated_truth_projects_its_lower_neck():
    scene = Scene("s", "", 1.0, (PersonScript(1, True, 1.75, 0, Stand(3.0, 0.0), posture="sitting"),), fps=1.0)
    p = scene.truth_at(0)[0]
    cam = scene.camera()
    assert p.posture == "sitting" and p.view == "front"
    assert p.neck_height == pytest.approx(1.0375)
    assert cam.observe(3.0, 0.0, 1.0375)[1] == pytest.approx(p.neck_px[1])


def test_resolve_view_from_radial_and_tangential_motion():
    # walking straight away (vr = +1) -> back; toward the camera -> front
    assert resolve_view("auto", "standing", 1.0, 0.1, 0) == ("back", 0)
    assert resolve_view("auto", "standing", -1.0, 0.1, 0) == ("front", 0)
    # across: the bearing grows (vt > 0) -> moving image-left -> faces left (-1)
    assert resolve_view("auto", "standing", 0.2, 1.0, 0) == ("side", -1)
    assert resolve_view("auto", "standing", 0.2, -1.0, 0) == ("side", 1)
    # still (0.1 m/s < 0.2): faces the camera; a still side person faces by appearance parity
    assert resolve_view("auto", "standing", 0.1, 0.0, 0) == ("front", 0)
    assert resolve_view("side", "standing", 0.0, 0.0, 2) == ("side", 1)
    assert resolve_view("side", "standing", 0.0, 0.0, 3) == ("side", -1)
    # scripted front / back stay; sitting is always a front view
    assert resolve_view("back", "standing", -1.0, 0.0, 0) == ("back", 0)
    assert resolve_view("auto", "sitting", 1.0, 0.0, 0) == ("front", 0)


def test_a_walker_crossing_in_front_is_seen_approaching_then_side_on_then_from_behind():
    # robot at the origin facing +x; the walker goes from (1.5, 5) to (1.5, -5) at 1 m/s: the
    # bearing shrinks (it moves to the image's right), so the side view faces +1
    walk = Walk(((1.5, 5.0), (1.5, -5.0)), 1.0)
    scene = Scene("c", "", 10.0, (PersonScript(1, False, 1.75, 0, walk, view="auto"),), fps=10.0)
    views = [scene.truth_at(f)[0] for f in (5, 50, 95)]  # y = 4.5, 0, -4.5
    assert [(p.view, p.facing) for p in views] == [("front", 0), ("side", 1), ("back", 0)]


def test_a_front_person_keeps_the_defaults():
    scene = Scene("f", "", 1.0, (PersonScript(1, True, 1.75, 0, Walk(((2.0, 0.0), (5.0, 0.0)), 1.0)),), fps=1.0)
    p = scene.truth_at(0)[0]
    assert (p.view, p.facing, p.posture) == ("front", 0, "standing")


def test_seated_cutout_squeezes_the_thighs_and_keeps_the_rest():
    c = marker_cutout(neck=(20.5, 40.5), ankle=(20.5, 180.5))  # length 140 px
    s = seated(c)
    # hips at 40.5 + 0.38 * 140 = 93.7 -> row 94, knees at 40.5 + 0.70 * 140 = 138.5 -> row 138 (round half even)
    hip, knee = 94, 138
    keep = round(0.1 * (knee - hip))  # 4 rows
    assert s.bgra.shape[0] == c.bgra.shape[0] - (knee - hip) + keep
    assert np.array_equal(s.bgra[:hip], c.bgra[:hip]) and np.array_equal(s.bgra[hip + keep:], c.bgra[knee:])
    assert s.neck == c.neck and s.ankle[1] == pytest.approx(c.ankle[1] - (knee - hip - keep))
    assert s.view == "sitting"


def test_looks_pick_by_view_facing_and_posture():
    f = [CutOut(f"f{i}", np.zeros((4, 4, 4), np.uint8), (1, 1), (1, 3), (2, 3)) for i in range(5)]
    side = CutOut("s", np.zeros((4, 4, 4), np.uint8), (1, 1), (1, 3), (2, 3), view="side", facing=-1)
    back = CutOut("b", np.zeros((4, 4, 4), np.uint8), (1, 1), (1, 3), (2, 3), view="back")
    looks = looks_of(f, [side, back])
    assert looks.pick(7).name == "f2"  # front: appearance % 5, as before views existed
    assert looks.side[0].facing == 1  # stored facing right (the left-facing one mirrored)
    assert looks.pick(7, "side", 1).facing == 1 and looks.pick(7, "side", -1).facing == -1
    assert looks.pick(3, "back").name == "b"
    assert looks.pick(3, "front", 0, "sitting").name == "f3_seated"
    # without side/back cut-outs every view falls back to the front ones
    assert Looks(front=tuple(f)).pick(1, "back").name == "f1"


# -- provisioning vtest.avi (sample_video) -----------------------------------------------------


@pytest.fixture
def fake_video(tmp_path, monkeypatch):
    """A file standing in for vtest.avi: the expected sha256 is patched to its own."""
    src = tmp_path / "src" / "vtest.avi"
    src.parent.mkdir()
    src.write_bytes(b"not really a video, but the bytes whose hash is expected")
    from panotrack.pipeline.detection import model_store

    monkeypatch.setattr(sample_video, "VIDEO_SHA256", model_store.sha256_file(src))
    monkeypatch.delenv(sample_video.VIDEO_ENV, raising=False)
    return src


def test_provision_copies_a_verified_debian_copy_then_reuses_it(tmp_path, fake_video):
    cache = tmp_path / "cache"
    said = []
    got = sample_video.provision(cache, log=said.append, debian_path=fake_video, download=None)
    assert got == cache / "assets" / "vtest.avi" and got.read_bytes() == fake_video.read_bytes()
    assert sample_video.provision(cache, log=said.append, debian_path=tmp_path / "gone", download=None) == got
    assert "already provisioned" in said[-1]
    assert not list((cache / "assets").glob(".*tmp"))  # no temp file left


def test_provision_downloads_when_nothing_is_installed(tmp_path, fake_video):
    cache = tmp_path / "cache"

    def download(work: Path) -> Path:
        out = work / "vtest.avi"
        out.write_bytes(fake_video.read_bytes())
        return out

    got = sample_video.provision(cache, log=lambda s: None, debian_path=tmp_path / "gone", download=download)
    assert got.read_bytes() == fake_video.read_bytes()


def test_a_download_with_the_wrong_bytes_is_refused_and_nothing_stored(tmp_path, fake_video):
    cache = tmp_path / "cache"

    def download(work: Path) -> Path:
        out = work / "vtest.avi"
        out.write_bytes(b"something else")
        return out

    with pytest.raises(PanotrackError, match="unexpected sha256.*apt-get install opencv-doc"):
        sample_video.provision(cache, log=lambda s: None, debian_path=tmp_path / "gone", download=download)
    assert not (cache / "assets" / "vtest.avi").exists()


def test_no_source_at_all_is_one_line_naming_both_fixes(tmp_path, fake_video):
    with pytest.raises(PanotrackError) as e:
        sample_video.provision(tmp_path / "cache", log=lambda s: None, debian_path=tmp_path / "gone", download=None)
    msg = str(e.value)
    assert "\n" not in msg and "apt-get install opencv-doc" in msg and "--vtest PATH" in msg and "PANOTRACK_VTEST" in msg


def test_an_explicit_copy_must_exist_and_be_the_video(tmp_path, fake_video, monkeypatch):
    with pytest.raises(PanotrackError, match="not found"):
        sample_video.check_explicit(tmp_path / "missing.avi")
    other = tmp_path / "other.avi"
    other.write_bytes(b"x")
    with pytest.raises(PanotrackError, match="not OpenCV's vtest.avi"):
        sample_video.check_explicit(other)
    monkeypatch.setenv(sample_video.VIDEO_ENV, str(fake_video))
    got = sample_video.provision(tmp_path / "cache", log=lambda s: None, debian_path=tmp_path / "gone", download=None)
    assert got.read_bytes() == fake_video.read_bytes()


def test_model_fetch_with_a_missing_video_is_one_line_and_exit_2(tmp_path, capsys):
    from panotrack.app.cli import main

    code = main(["model", "fetch", "--cache", str(tmp_path / "cache"), "--vtest", str(tmp_path / "nowhere.avi")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith("panotrack: error:") and "nowhere.avi" in err[0] and "apt-get install opencv-doc" in err[0]
    assert not (tmp_path / "cache").exists()  # failed before anything was provisioned


def test_model_fetch_goes_on_without_the_video_when_none_was_named(tmp_path, monkeypatch):
    """Not Debian, no network: the model and tracking need no vtest.avi, so fetch says why in one
    line and goes on; a copy the user named must exist (above)."""
    from panotrack.app.commands import model as model_cmd

    def unavailable(cache, source, log):
        raise PanotrackError("cannot download opencv-doc: `apt-get` is not installed (not Debian?)")

    monkeypatch.setattr(sample_video, "provision", unavailable)
    said = []
    video, walkers, error = model_cmd._video_people(tmp_path, None, None, said.append)
    assert (video, walkers) == (None, []) and "apt-get" in error
    assert len(said) == 1 and said[0].startswith("side/back-view scene people: not provisioned (")
    with pytest.raises(PanotrackError, match="apt-get"):
        model_cmd._video_people(tmp_path, tmp_path / "named.avi", None, said.append)


def test_a_missing_video_for_the_cutouts_names_model_fetch(tmp_path):
    with pytest.raises(PanotrackError, match="panotrack model fetch"):
        sample_video.video_path(tmp_path)


# -- the cut-outs' cache round trip ------------------------------------------------------------------


def test_cached_video_cutouts_are_read_back_exactly(tmp_path, monkeypatch, fake_video):
    cache = tmp_path / "cache"
    sample_video.provision(cache, log=lambda s: None, debian_path=fake_video, download=None)
    out = video_people.video_people_dir(cache)
    out.mkdir(parents=True)
    img = np.zeros((30, 12, 4), np.uint8)
    img[2:28, 3:9] = (10, 20, 30, 255)
    cv2.imwrite(str(out / "side0.png"), img)
    entry = {"name": "side0", "file": "side0.png", "view": "side", "facing": 1, "neck": [6.0, 5.0],
             "left_ankle": [7.0, 26.0], "right_ankle": [5.0, 26.0]}
    (out / "people.json").write_text(json.dumps({"version": video_people.CACHE_VERSION, "video_sha256": sample_video.VIDEO_SHA256,
                                                "people": [entry]}))
    (c,) = video_people.load_video_cutouts(cache)
    assert (c.name, c.view, c.facing, c.neck, c.left_ankle) == ("side0", "side", 1, (6.0, 5.0), (7.0, 26.0))
    assert np.array_equal(c.bgra, img)
    # a stale cache is rebuilt: here it cannot be (the fake video does not decode): a clear error
    (out / "people.json").write_text(json.dumps({"version": -1, "people": []}))
    with pytest.raises(PanotrackError, match="cannot decode"):
        video_people.load_video_cutouts(cache)


@pytest.mark.model
def test_the_real_extraction_found_side_and_back_people():
    """The cut-outs of vtest.avi by the real pose model (`model fetch` builds them, ~40 s; here on
    first use if it did not): 2-3 side views facing right once normalised, 2-3 back views, each a
    person of the video's scale (neck-to-ankle >= 55 px) with an opaque torso."""
    cuts = video_people.load_video_cutouts()
    side = [c for c in cuts if c.view == "side"]
    back = [c for c in cuts if c.view == "back"]
    assert 2 <= len(side) <= 3 and 2 <= len(back) <= 3
    assert all(c.facing == 1 for c in side)
    for c in cuts:
        assert c.ankle[1] - c.neck[1] >= 55
        alpha = c.bgra[..., 3]
        assert alpha[int(c.neck[1]) + 5, int(round(c.neck[0]))] == 255
        assert alpha[0, 0] < 255 or alpha[-1, -1] < 255  # a person, not the crop's rectangle


@pytest.mark.model
def test_the_real_model_labels_a_kept_walker_again_in_its_frame():
    """Pose model on a kept walker's frame and its neighbours +-5 (3 inferences): the candidate
    search finds that person again, with the same view and box."""
    from panotrack.pipeline.config import DetectorConfig
    from panotrack.pipeline.detection.pose import PoseEstimator

    video_people.load_video_cutouts()
    meta = json.loads((video_people.video_people_dir() / "people.json").read_text())
    frames = video_people.read_frames(sample_video.video_path())
    est = PoseEstimator(None, DetectorConfig(backend="onnxruntime"))
    for e in (next(e for e in meta["people"] if e["view"] == v) for v in ("side", "back")):
        cands = video_people.find_candidates(frames, est, at=[e["frame"]])
        same = [c for c in cands if np.allclose(c.box, e["video_box"], atol=0.5)]
        assert len(same) == 1 and same[0].view == e["view"], e["name"]


# -- the renderer draws the look of the drawn view ------------------------------------------------


def _block(colour_left, colour_right, view="front", facing=0) -> CutOut:
    """A 41 x 200 block 'person', its left and right halves coloured, neck (20.5, 40.5), ankles at row 180.5."""
    img = np.zeros((200, 41, 4), np.uint8)
    img[10:195, 5:20] = (*colour_left, 255)
    img[10:195, 21:36] = (*colour_right, 255)
    img[10:195, 20] = (*colour_left, 255)
    return CutOut(view, img, (20.5, 40.5), (17.5, 180.5), (23.5, 180.5), view=view, facing=facing)


def _colours_beside_the_axis(img, p):
    """The pixels 3 columns left and right of the person's neck column, halfway down the body."""
    v = int(round((p.neck_px[1] + p.ankle_px[1]) / 2))
    u = int(round(p.neck_px[0]))
    return img[v, (u - 3) % img.shape[1]].tolist(), img[v, (u + 3) % img.shape[1]].tolist()


def test_a_crossing_walker_is_drawn_with_the_side_look_mirrored_by_direction():
    from panotrack.pipeline.scenes.render import SceneRenderer

    front = _block((128, 128, 128), (128, 128, 128))
    side = _block((255, 0, 0), (0, 0, 255), "side", facing=1)  # blue back half on the left, red front on the right
    back = _block((0, 255, 0), (0, 255, 0), "back")
    for start, end, facing in (((2.0, 3.0), (2.0, -3.0), 1), ((2.0, -3.0), (2.0, 3.0), -1)):
        scene = Scene("x", "", 4.0, (PersonScript(1, False, 1.75, 0, Walk((start, end), 1.0), view="auto"),), fps=10.0)
        img, (p,) = SceneRenderer(scene, cutouts=[front, side, back]).render(30)  # at (2, 0): straight across
        assert (p.view, p.facing) == ("side", facing)
        left, right = _colours_beside_the_axis(img, p)
        # facing image-right: the cut-out as stored; facing left: mirrored
        assert (left, right) == (([255, 0, 0], [0, 0, 255]) if facing == 1 else ([0, 0, 255], [255, 0, 0]))


def test_a_walker_going_away_is_drawn_from_behind_and_a_seated_one_lower():
    from panotrack.pipeline.scenes.render import SceneRenderer

    front = _block((128, 128, 128), (128, 128, 128))
    back = _block((0, 255, 0), (0, 255, 0), "back")
    away = PersonScript(1, False, 1.75, 0, Walk(((2.0, 0.0), (6.0, 0.0)), 1.0), view="auto")
    sit = PersonScript(2, False, 1.75, 0, Stand(0.0, 3.0), posture="sitting")
    scene = Scene("y", "", 2.0, (away, sit), fps=10.0)
    img, truth = SceneRenderer(scene, cutouts=[front, back]).render(5)
    p_away, p_sit = truth
    assert p_away.view == "back" and _colours_beside_the_axis(img, p_away) == ([0, 255, 0], [0, 255, 0])
    assert p_sit.posture == "sitting" and _colours_beside_the_axis(img, p_sit) == ([128, 128, 128], [128, 128, 128])
    # the seated person's neck pixel is that of 1.0375 m, and the body is drawn down to the ankle
    cam = scene.camera()
    assert p_sit.neck_px[1] == pytest.approx(cam.observe(p_sit.x, p_sit.y, 1.0375)[1])
    u = int(round(p_sit.neck_px[0]))
    assert img[int(p_sit.ankle_px[1]) - 3, u].tolist() == [128, 128, 128]


def test_the_render_cache_digest_changes_with_view_and_posture_only_where_used():
    from panotrack.pipeline.scenes.cache import scene_digest
    from panotrack.pipeline.scenes.suite import SUITE

    def one(**kw):
        return Scene("d", "", 1.0, (PersonScript(1, True, 1.75, 0, Stand(3.0, 0.0), **kw),), fps=1.0)

    plain, sitting, side = one(), one(posture="sitting"), one(view="side")
    assert len({scene_digest(plain), scene_digest(sitting), scene_digest(side)}) == 3
    # a front, standing person leaves the repr (and the digest) as before views existed
    assert "view" not in repr(plain) and scene_digest(plain) == scene_digest(one(view="front", posture="standing"))
    # the old scenes' digest is their repr's, as before views existed: their cached renders stay valid
    import hashlib

    assert scene_digest(SUITE["indoor_demo"]) == hashlib.sha256(repr(SUITE["indoor_demo"]).encode()).hexdigest()[:16]
    assert scene_digest(SUITE["side_crossings"]) != hashlib.sha256(repr(SUITE["side_crossings"]).encode()).hexdigest()[:16]


def test_a_seated_person_gets_a_seat_behind_them_and_nobody_else_does():
    from panotrack.pipeline.scenes.background import SEAT_BEHIND_M, SEAT_SIZE_M, build_environment

    standing = PersonScript(1, True, 1.75, 0, Stand(3.0, 0.0))
    walker = PersonScript(3, False, 1.75, 1, Walk(((0.0, 3.0), (0.0, -3.0)), 1.0))
    # the same people at the same places, person 2 standing or seated
    base = Scene("seat", "", 1.0, (standing, walker, PersonScript(2, False, 1.75, 2, Stand(0.0, 4.0))), fps=1.0, seed=4)
    with_seat = Scene("seat", "", 1.0, (standing, walker, PersonScript(2, False, 1.75, 2, Stand(0.0, 4.0), posture="sitting")),
                      fps=1.0, seed=4)
    env0, env1 = build_environment(base), build_environment(with_seat)
    extra = env1.blocks[len(env0.blocks):]
    assert len(extra) == 1 and env1.blocks[: len(env0.blocks)] == env0.blocks
    b = extra[0]
    # robot at the origin, person at (0, 4): the seat's centre 0.35 m farther along +y, 0.45 m square, 0.45 m high
    assert ((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2) == (pytest.approx(0.0), pytest.approx(4.0 + SEAT_BEHIND_M))
    assert (b.x1 - b.x0, b.y1 - b.y0, b.z0, b.z1) == (pytest.approx(SEAT_SIZE_M), pytest.approx(SEAT_SIZE_M), 0.0, 0.45)
    # its texture appended under the atlas; the rest of the world as without it
    assert np.array_equal(env1.atlas[: env0.atlas.shape[0], : env0.atlas.shape[1]], env0.atlas)
