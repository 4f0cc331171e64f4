"""The MPLT baseline's geometry: pinhole views of the panorama, box-centre localisation, its KF."""
import math

import numpy as np
import pytest

from panotrack.pipeline.baselines.kalman_tracker import GroundDetection, KalmanTracker
from panotrack.pipeline.baselines.perspective import PanoramaSplitter, PerspectiveView, person_from_box
from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import MPLTConfig

CAM = EquirectCamera(1920, 960)


def test_four_views_of_the_paper():
    sp = PanoramaSplitter(CAM, 4)
    assert [(v.width, v.height) for v in sp.views] == [(480, 960)] * 4  # 480x960 from 1920x960
    assert [v.yaw_deg for v in sp.views] == [0, 90, 180, 270]
    assert sp.views[0].focal_px == pytest.approx(240.0)  # (w/2) / tan(45 deg)


@pytest.mark.parametrize("x, y, z", [(3.0, 1.0, 0.8), (-2.0, 0.5, 1.6), (0.4, -5.0, 0.0), (-4.0, -0.1, 1.2)])
def test_point_to_view_pixel_and_back_to_the_same_bearing(x, y, z):
    sp = PanoramaSplitter(CAM, 4)
    bearing = math.degrees(math.atan2(y, x))
    k = int(np.mod(round(bearing / 90.0), 4))  # the view facing the point
    view = sp.views[k]
    u, v, depth = view.project(x, y, z)
    assert depth > 0 and 0 <= u < view.width and 0 <= v < view.height
    theta, phi = view.pixel_to_bearing(u, v)
    assert float(theta) == pytest.approx(bearing, abs=1e-9)
    assert float(phi) == pytest.approx(math.degrees(math.atan2(z - 1.2, math.hypot(x, y))), abs=1e-9)
    # the view pixel lands on the panorama pixel the equirectangular camera model gives
    ue, ve = sp.to_panorama(k, u, v)
    pu, pv = CAM.project(x, y, z)
    assert float(np.mod(ue - pu + 960, 1920) - 960) == pytest.approx(0.0, abs=1e-6)
    assert float(ve) == pytest.approx(float(pv), abs=1e-6)
    # and back to the same range at that depth
    p = view.point_at_depth(u, v, depth)
    assert p == pytest.approx([x, y, z], abs=1e-9)


def test_box_centre_with_constant_height_recovers_the_position():
    view = PerspectiveView(90.0, 480, 960, 90.0, 1.2)  # the left view
    x, y, H = -0.8, 3.0, 1.70
    u_top, v_top, _ = view.project(x, y, H)
    u_bot, v_bot, _ = view.project(x, y, 0.0)
    assert u_top == pytest.approx(u_bot)  # a standing person is vertical in a level view
    assert person_from_box(view, (u_top - 20, v_top, u_top + 20, v_bot), H) == pytest.approx((x, y), abs=1e-9)
    # a 1.90 m person read with 1.70 m is placed too close, along the same bearing
    u_top, v_top, _ = view.project(x, y, 1.90)
    px, py = person_from_box(view, (u_top - 20, v_top, u_top + 20, v_bot), 1.70)
    assert math.atan2(py, px) == pytest.approx(math.atan2(y, x), abs=1e-9)
    assert math.hypot(px, py) < math.hypot(x, y) - 0.2


def test_remap_puts_a_panorama_dot_where_the_geometry_says():
    cam = EquirectCamera(384, 192)
    sp = PanoramaSplitter(cam, 4)
    img = np.zeros((192, 384, 3), np.uint8)
    # a dot straight behind the robot, on the seam (columns 0 and 383), below the horizon
    pu, pv = cam.project(-3.0, 0.0, 0.5)
    img[int(pv) - 1 : int(pv) + 2, [382, 383, 0, 1]] = 255
    views = sp.split(img)
    back = views[2]
    assert views[0].max() == 0 and views[1].max() == 0 and views[3].max() == 0
    ys, xs = np.nonzero(back[..., 0] > 100)
    u, v, _ = sp.views[2].project(-3.0, 0.0, 0.5)
    assert abs(xs.mean() - (u - 0.5)) < 1.5 and abs(ys.mean() - (v - 0.5)) < 1.5  # whole across the seam


def test_kalman_tracker_keeps_id_and_follows_constant_velocity():
    tr = KalmanTracker(MPLTConfig(confirm_hits=2))
    hist = np.full((16, 8), 1 / 128, np.float32)
    for k in range(20):
        tracks = tr.update([GroundDetection(1.0 + 0.05 * k, 2.0, hist)], dt=0.1)
    assert len(tracks) == 1 and tracks[0].id == 1 and tracks[0].confirmed
    assert tracks[0].velocity[0] == pytest.approx(0.5, abs=0.05)  # 0.05 m per 0.1 s
    # a detection far outside the gate starts a new track instead of dragging this one
    tracks = tr.update([GroundDetection(-3.0, -3.0, hist)], dt=0.1)
    assert sorted(t.id for t in tracks) == [1, 2]
