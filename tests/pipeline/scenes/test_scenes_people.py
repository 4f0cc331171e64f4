"""Person cut-outs and their appearance variants; the recall matcher."""
import numpy as np
import pytest

from panotrack.app.bench.scene_recall import band_scene, match, tolerance_px
from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.errors import PanotrackError
from panotrack.pipeline.scenes import people as people_mod
from panotrack.pipeline.scenes.people import CutOut, appearance_variants, recolour
from panotrack.pipeline.scenes.script import PersonTruth
from panotrack.pipeline.types import Detection, Skeleton
from panotrack.pipeline.wrap import circular_mean_u


def striped_person() -> CutOut:
    """Head (skin), coat (beige) and trousers (blue) blocks, with texture."""
    rng = np.random.default_rng(0)
    img = np.zeros((300, 80, 4), np.uint8)
    img[..., 3] = 255
    img[0:50, :, :3] = (120, 160, 210)  # head
    img[50:170, :, :3] = (150, 190, 210)  # coat
    img[170:300, :, :3] = (120, 60, 30)  # trousers
    img[..., :3] = np.clip(img[..., :3].astype(int) + rng.integers(-10, 10, size=(300, 80, 1)), 0, 255)
    return CutOut("s", img, (40.0, 50.0), (30.0, 290.0), (50.0, 290.0))


def test_mirror_flips_columns_and_swaps_the_ankles():
    c = striped_person()
    m = c.mirrored("m")
    assert m.neck == (80 - 1 - 40.0, 50.0)
    assert m.left_ankle == (79 - 50.0, 290.0) and m.right_ankle == (79 - 30.0, 290.0)
    assert np.array_equal(m.bgra[:, 0], c.bgra[:, -1])


def test_recolour_changes_the_clothes_not_the_head():
    c = striped_person()
    r = recolour(c, "red", coat_hue=0, legs_hue=60)
    assert np.array_equal(r.bgra[:45], c.bgra[:45])  # above the neck: untouched
    coat_before, coat_after = c.bgra[80:160, :, :3].mean((0, 1)), r.bgra[80:160, :, :3].mean((0, 1))
    assert coat_after[2] > coat_after[1] + 30 and np.abs(coat_after - coat_before).max() > 30  # now red
    assert np.array_equal(r.bgra[..., 3], c.bgra[..., 3])  # same silhouette


def test_five_variants_look_different():
    a, b = striped_person(), recolour(striped_person(), "b", coat_hue=100, legs_hue=None)
    vs = appearance_variants([a, b])
    assert len(vs) == 5
    means = [v.bgra[60:290, :, :3].reshape(-1, 3).mean(0) for v in vs]
    for i in range(5):
        for j in range(i + 1, 5):
            assert np.abs(means[i] - means[j]).max() > 8 or vs[i].neck != vs[j].neck, (i, j)


def test_missing_photo_is_a_clear_error(tmp_path):
    with pytest.raises(PanotrackError, match="panotrack model fetch"):
        people_mod.photo_path(tmp_path)


def _truth(pid, neck, ankle):
    return PersonTruth(pid, pid == 1, 2.0, 0.0, 2.0, 0.0, 1.45, neck, ankle, ankle, ankle, True)


def _det(neck):
    kp = np.zeros((17, 3))
    return Detection(Skeleton(kp, (0, 0, 1, 1), 0.9), neck, None, 0.0)


def test_recall_match_is_one_to_one_within_the_tolerance_and_wraps():
    a = _truth(1, (1918.0, 400.0), (1918.0, 600.0))  # tolerance 0.3 * 200 = 60 px
    b = _truth(2, (1000.0, 450.0), (1000.0, 470.0))  # small far person: tolerance 6 px
    assert tolerance_px(a) == pytest.approx(60.0) and tolerance_px(b) == 6.0
    found = match([_det((5.0, 405.0)), _det((1000.0, 458.0)), _det((10.0, 400.0))], [a, b], 1920)
    assert set(found) == {1}  # across the seam: 7 px away; b's detection is 8 px off (> 6)
    assert found[1].neck == (5.0, 405.0)  # the nearest of the two candidates, used once


def test_recall_frames_spread_people_within_the_band():
    s = band_scene((6.0, 8.0), 3, seed=1)
    t = s.truth_at(0)
    assert len(t) == 4 and sum(p.is_target for p in t) == 1
    assert all(6.0 <= p.distance <= 8.0 for p in t)
    bearings = sorted(p.bearing_deg for p in t)
    gaps = np.diff(bearings + [bearings[0] + 360])
    assert gaps.min() >= 45.0 - 1e-9
    assert all(p.visible for p in t)


def test_seam_columns_never_round_up_to_w():
    # np.mod(-1e-14, W) == W in floating point: the shared helpers keep u in [0, W)
    assert circular_mean_u([1919.9999999999, 1e-10], 1920) < 1920
    u, _ = EquirectCamera(1920, 960).bearing_to_pixel(180.0 + 1e-13, 0.0)
    assert 0 <= u < 1920
