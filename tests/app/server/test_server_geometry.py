"""Pure parts of the server: skeleton lifting (lift.py), overlay regions and seam-crossing boxes,
the run-time parameter parser, the token check."""
from __future__ import annotations

import math

import numpy as np
import pytest

from panotrack.app.server.security.auth import _token_of
from panotrack.app.server.view3d.lift import lift_keypoints, limb_segments
from panotrack.app.server.sessions.panorama_jpeg import _box_parts, downscale, render_overlay
from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import PanotrackConfig, apply_params, tunable_params
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.types import FrameResult

CAM = EquirectCamera(1920, 960)  # h = 1.2 m


def kp_at(theta_deg, phi_deg, score=0.9):
    u, v = CAM.bearing_to_pixel(theta_deg, phi_deg)
    return [float(u), float(v), score]


def test_lift_on_hand_computed_rays():
    # person at (2, 0): the plane x = 2. Horizon straight ahead -> (2, 0, h);
    # 45 deg down -> s = 2 / cos 45, point (2, 0, 1.2 - 2) ; 45 deg left at the horizon -> (2, 2, 1.2)
    kp = np.zeros((17, 3))
    kp[0] = kp_at(0, 0)
    kp[1] = kp_at(0, -45)
    kp[2] = kp_at(45, 0)
    kp[3] = kp_at(0, 10, score=0.1)  # below the score threshold
    kp[4] = kp_at(120, 0)  # behind the plane: the ray never reaches it
    p = lift_keypoints(kp, CAM, 2.0, 0.0)
    np.testing.assert_allclose(p[0], [2, 0, 1.2], atol=1e-6)
    np.testing.assert_allclose(p[1], [2, 0, -0.8], atol=1e-6)
    np.testing.assert_allclose(p[2], [2, 2, 1.2], atol=1e-6)
    assert np.isnan(p[3]).all() and np.isnan(p[4]).all()


def test_lift_round_trips_the_camera_projection_of_a_point_in_the_plane():
    # a person at bearing 150 deg (across the seam side); a point of its plane, 0.3 m to the side
    x, y = 3 * math.cos(math.radians(150)), 3 * math.sin(math.radians(150))
    e = np.array([math.sin(math.radians(150)), -math.cos(math.radians(150))])  # lateral axis
    q = np.array([x, y]) + 0.3 * e
    u, v = CAM.project(q[0], q[1], 1.45)
    kp = np.zeros((17, 3))
    kp[5] = (float(u), float(v), 1.0)
    np.testing.assert_allclose(lift_keypoints(kp, CAM, x, y)[5], [q[0], q[1], 1.45], atol=1e-6)


def test_limb_segments_have_a_fixed_count_and_collapse_unknown_limbs():
    pts = np.full((17, 3), np.nan)
    pts[5] = (1, 0, 1.4)
    pts[6] = (1, 0.3, 1.4)
    seg = limb_segments(pts, [(5, 6), (5, 7), (9, 10)])
    assert seg.shape == (3, 2, 3) and np.isfinite(seg).all()
    np.testing.assert_allclose(seg[0], [[1, 0, 1.4], [1, 0.3, 1.4]], atol=1e-6)
    assert np.allclose(seg[1][0], seg[1][1]) and np.allclose(seg[2][0], seg[2][1])  # zero length


def test_a_box_past_the_seam_is_drawn_in_two_parts():
    assert _box_parts((100, 10, 200, 50), 1000) == [(100, 10, 200, 50)]
    assert _box_parts((950, 10, 1050, 50), 1000) == [(950, 10, 1000, 50), (0.0, 10, 50, 50)]
    assert _box_parts((-50, 10, 50, 50), 1000) == [(950, 10, 1000, 50), (0.0, 10, 50, 50)]


def test_overlay_draws_regions_from_the_result():
    img = np.zeros((200, 400, 3), np.uint8)
    r = FrameResult(frame=0, t=0, image_size=(400, 200), strategy="roi", target_id=None, tracks=[],
                    extra={"regions": [[380, 50, 440, 150]]})
    import cv2

    out = cv2.imdecode(np.frombuffer(render_overlay(img, r, width=400, quality=95), np.uint8), cv2.IMREAD_COLOR)
    assert out[50, 390].max() > 100 and out[50, 20].max() > 100  # top edge on both sides of the seam
    assert out[50, 200].max() < 30 and out[100, 390].max() < 30


def test_the_display_downscale_looks_like_an_area_filter_at_any_width():
    import cv2

    yy, xx = np.mgrid[0:960, 0:1920]
    img = np.dstack([(xx * 7 + yy * 3) % 256, (xx // 8) % 256, (yy // 4) % 256]).astype(np.uint8)
    img = cv2.GaussianBlur(img, (9, 9), 3)
    for w, h in ((700, 350), (640, 320), (960, 480), (1280, 640), (321, 160)):
        out = downscale(img, w, h)
        ref = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        assert out.shape == (h, w, 3) and out.dtype == np.uint8
        assert np.abs(out.astype(int) - ref).mean() < 2.0, (w, h)  # same picture, fewer milliseconds
    assert downscale(img, 1920, 960) is img


def test_params_are_typed_and_unknown_ones_named():
    cfg = apply_params(PanotrackConfig(), {"score_threshold": "0.4", "tile_overlap_px": 200})
    assert cfg.detector.score_threshold == 0.4 and cfg.detector.tile_overlap_px == 200
    with pytest.raises(InputError, match="nope"):
        apply_params(PanotrackConfig(), {"nope": 1})
    with pytest.raises(InputError, match="tile_overlap_px must be an integer"):
        apply_params(PanotrackConfig(), {"tile_overlap_px": "wide"})
    assert "height_m" not in tunable_params()  # the camera cannot change under a running tracker


def test_token_is_read_from_query_header_bearer_or_cookie():
    def scope(qs=b"", headers=()):
        return {"query_string": qs, "headers": list(headers)}

    assert _token_of(scope(b"token=abc")) == ("abc", True)
    assert _token_of(scope(headers=[(b"x-panotrack-token", b"abc")])) == ("abc", False)
    assert _token_of(scope(headers=[(b"authorization", b"Bearer abc")])) == ("abc", False)
    assert _token_of(scope(headers=[(b"cookie", b"a=1; panotrack_token=abc")])) == ("abc", False)
    assert _token_of(scope()) == (None, False)
