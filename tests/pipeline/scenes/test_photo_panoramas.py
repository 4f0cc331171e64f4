"""The photo -> panorama reprojection used for test and benchmark frames."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.scenes.photo_panoramas import PhotoPlacement, PlacedPhoto, background, place_photos

CAM = EquirectCamera(960, 480)


def photo():
    img = np.zeros((300, 200, 3), np.uint8)
    img[:] = (30, 120, 200)
    cv2.circle(img, (100, 150), 40, (255, 255, 255), -1)
    return img


@pytest.mark.parametrize("placement", [
    PhotoPlacement(0.0, 50.0), PhotoPlacement(180.0, 40.0, anchor_x=60.0),
    PhotoPlacement(-120.0, 30.0, elevation_deg=25.0), PhotoPlacement(90.0, 120.0, elevation_deg=-40.0),
])
def test_windowed_render_equals_the_whole_frame_render(placement):
    img = photo()
    fast = place_photos([("p", img, placement)], CAM.width, CAM.height).image
    placed = PlacedPhoto("p", (200, 300), placement, CAM)
    mx, my = placed.remap_tables()
    inside = (mx >= 0) & (my >= 0) & (mx <= 199) & (my <= 299)
    ref = background(CAM.width, CAM.height, 0)
    ref[inside] = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[inside]
    assert np.array_equal(fast, ref)


def test_forward_map_inverts_the_remap_tables():
    placed = PlacedPhoto("p", (200, 300), PhotoPlacement(170.0, 45.0, elevation_deg=10.0), CAM)
    xs, ys = np.array([20.0, 100.0, 180.0]), np.array([30.0, 150.0, 280.0])
    us, vs = placed.to_panorama(xs, ys)
    mx, my = placed.remap_tables()
    # the table at that (nearest) panorama pixel points back at the photo pixel, within a pixel's footprint
    back_x = mx[vs.astype(int), us.astype(int) % CAM.width]
    back_y = my[vs.astype(int), us.astype(int) % CAM.width]
    assert np.allclose(back_x, xs, atol=1.5) and np.allclose(back_y, ys, atol=1.5)


def test_anchor_column_sits_on_the_bearing():
    placed = PlacedPhoto("p", (200, 300), PhotoPlacement(180.0, 45.0, anchor_x=60.0), CAM)
    u, v = placed.to_panorama(60.0, 150.0)
    assert min(u, CAM.width - u) < 0.01  # theta = 180 deg is column 0 (the seam)
    assert v == pytest.approx(CAM.height / 2, abs=0.01)  # centre row on the horizon
