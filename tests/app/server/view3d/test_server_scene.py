"""The 3D scene (scene_view.TrackScene) on a private viser server: what nodes a frame makes, that
they are updated in place, removed when a track ends, and the ground truth with its error line."""
from __future__ import annotations

import numpy as np
import pytest

from panotrack.app.server.view3d.scene_view import TrackScene, _new_server
from panotrack.app.server.view3d.viser_adapter import stop_server
from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.io.annotations import AnnotationSet, ImageInfo, PersonAnnotation
from panotrack.pipeline.types import FrameResult, TrackOutput

from server_support import person_keypoints

CAM = EquirectCamera(1920, 960)


@pytest.fixture()
def scene():
    server = _new_server(0)
    try:
        yield TrackScene(server, trail_length=5)
    finally:
        stop_server(server)


def result(frame, tracks):
    return FrameResult(frame=frame, t=frame / 10, image_size=(1920, 960), strategy="tiles", target_id=1, tracks=tracks)


def track(tid, x, y, target=False, keypoints=True):
    return TrackOutput(id=tid, confirmed=True, is_target=target, x=x, y=y, height=1.45, vx=0.5, vy=0.0,
                       keypoints=person_keypoints(CAM, x, y) if keypoints else None)


def test_tracks_are_created_once_moved_in_place_and_removed(scene):
    scene.update(result(0, [track(1, 3.0, 0.0, target=True), track(2, -2.0, 1.0)]))
    n1 = scene._tracks[1]
    assert n1.text == "#1 target" and n1.kind == "target" and scene._tracks[2].kind == "track"
    assert n1.skel_visible and n1.vel_visible
    np.testing.assert_allclose(n1.root.position, (3.0, 0.0, 0.0))
    # the lifted skeleton sits in the person's plane: local x ~ 0, ankles near the ground
    seg = np.asarray(n1.skeleton.points)
    assert seg.shape == (19, 2, 3) and np.abs(seg[..., 0]).max() < 0.05 and seg[..., 2].min() < 0.2
    scene.update(result(1, [track(1, 3.2, 0.0, target=True, keypoints=False)]))
    assert scene._tracks[1] is n1  # the same handles, updated in place
    np.testing.assert_allclose(n1.root.position, (3.2, 0.0, 0.0))
    assert not n1.skel_visible  # no detection this frame: skeleton hidden, not stale
    assert 2 not in scene._tracks and scene.last_frame == 1
    trail = np.asarray(n1.trail.points)  # local frame: the last step runs from -0.2 m to 0
    np.testing.assert_allclose(trail[-1], [[-0.2, 0, 0.02], [0, 0, 0.02]], atol=1e-5)
    scene.update(result(0, [track(1, 3.0, 0.0, target=True)]))  # seek back: the trail restarts
    assert len(n1.positions) == 1


def test_ground_truth_marker_and_error_line_to_the_target(scene):
    kp = person_keypoints(CAM, 2.0, 1.0)
    ann = PersonAnnotation(image_id=0, track_id=7, is_target=True,
                           keypoints=np.array([[kp[5, 0], kp[5, 1], 2], [kp[15, 0], kp[15, 1], 2], [kp[16, 0], kp[16, 1], 2]]))
    anns = AnnotationSet(video="v.mp4", images={0: ImageInfo(id=0, width=1920, height=960)}, annotations=[ann])
    scene.update(result(0, [track(1, 2.3, 1.0, target=True)]), anns)
    marker, err = scene._gt[7]
    gx, gy, _ = marker.position
    assert abs(gx - 2.0) < 0.05 and abs(gy - 1.0) < 0.1  # the GT person through the camera model
    line = np.asarray(err.points)[0]
    np.testing.assert_allclose(line[1][:2], [2.3, 1.0], atol=1e-5)  # ends on the target track
    scene.update(result(1, []), anns)  # no annotation for frame 1: the marker goes
    assert scene._gt == {}


def test_the_live_view_draws_no_shadow_maps():
    # shadow maps cost a viewer without a GPU most of its frame rate (docs/server.md, Speed);
    # what viser will send every client, read from its message buffer
    server = _new_server(0)
    try:
        msgs = server._websock_server._broadcast_buffer.message_from_id.values()
        lights = [m for m in msgs if type(m).__name__ == "EnableLightsMessage"]
        assert lights and lights[-1].enabled and not lights[-1].cast_shadow
    finally:
        stop_server(server)


def test_the_2_sigma_ground_ellipse_of_a_covariance():
    from panotrack.app.server.view3d.scene_view import ELLIPSE_STEPS, ellipse_segments

    seg = ellipse_segments([[4.0, 0.0], [0.0, 1.0]])  # σx 2 m, σy 1 m
    assert seg.shape == (ELLIPSE_STEPS, 2, 3)
    pts = seg[:, 0, :2]
    assert np.abs(pts[:, 0]).max() == pytest.approx(4.0, abs=1e-5) and np.abs(pts[:, 1]).max() == pytest.approx(2.0, rel=1e-2)
    tilted = ellipse_segments([[2.5, 1.5], [1.5, 2.5]])[:, 0, :2]  # eigenvalues 4 and 1 along ±45°
    r = np.hypot(tilted[:, 0], tilted[:, 1])
    assert r.max() == pytest.approx(4.0, abs=1e-3) and r.min() == pytest.approx(2.0, abs=1e-2)
    far = tilted[np.argmax(r)]
    assert abs(abs(far[0]) - abs(far[1])) < 1e-2  # the long axis on the diagonal


def test_each_track_has_its_ellipse_and_a_click_on_its_box_selects_it():
    server = _new_server(0)
    picked: list[int] = []
    try:
        scene = TrackScene(server, trail_length=5, on_select=picked.append)
        t = track(3, 2.0, 1.0)
        t.extra["cov"] = [[0.09, 0.0], [0.0, 0.04]]
        scene.update(result(0, [t]))
        nodes = scene._tracks[3]
        assert np.abs(nodes.ellipse.points[:, 0, 0]).max() == pytest.approx(0.6, abs=1e-4)  # 2σ of σx = 0.3 m
        [entry] = nodes.body._impl.click_cb  # viser runs this when the box is clicked in a browser
        entry.callback(None)
        assert picked == [3]
    finally:
        stop_server(server)
