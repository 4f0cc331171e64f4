"""Scene scripts and the suite: exact, self-consistent ground truth; walking speeds; robot poses."""
import math

import numpy as np
import pytest

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.annotations import PersonAnnotation, ground_truth_person
from panotrack.pipeline.scenes.script import NECK_FRACTION, Circle, PersonScript, RobotPath, Scene, Stand, Walk, speeds
from panotrack.pipeline.scenes.suite import DEFAULT_SCENE, SUITE, get_scene


def _scene(people, robot=RobotPath(), **kw):
    return Scene("t", "test", kw.pop("duration_s", 10.0), tuple(people), robot, **kw)


def test_walk_keeps_constant_speed_and_stops_at_the_end():
    w = Walk(((0.0, 0.0), (4.0, 0.0), (4.0, 3.0)), speed=1.2, start_s=1.0)
    assert w.position(0.0) == (0.0, 0.0) and w.position(1.0) == (0.0, 0.0)  # waits for start_s
    v = speeds(w, np.arange(1.0, 1.0 + w.length_m / 1.2 - 0.05, 0.05))
    assert np.allclose(v, 1.2, atol=0.02)  # the rounded corner does not slow the walker down
    assert w.position(100.0) == pytest.approx((4.0, 3.0))
    # the rounded corner stays near the waypoint (corner 0.6 m -> about 0.3 m off)
    pts = np.array([w.position(t) for t in np.arange(0, 10, 0.01)])
    assert np.min(np.hypot(pts[:, 0] - 4.0, pts[:, 1])) < 0.35


def test_loop_walk_is_closed_and_continuous():
    w = Walk(((1.0, 0.0), (2.0, 1.0), (3.0, 0.0)), speed=1.0, loop=True)
    v = speeds(w, np.arange(0.0, 3 * w.length_m, 0.05))
    assert np.all(np.abs(v - 1.0) < 0.03)  # no jump when the loop wraps


def test_circle_speed_and_position():
    c = Circle(0.0, 0.0, 2.0, speed=1.0, start_deg=90.0)
    assert c.position(0.0) == pytest.approx((0.0, 2.0))
    assert c.position(math.pi) == pytest.approx((-2.0, 0.0))  # a quarter turn: pi m at 1 m/s
    assert np.allclose(speeds(c, np.arange(0, 10, 0.1)), 1.0, atol=1e-3)


def test_robot_frame_transform_and_smoothstep():
    r = RobotPath(((0.0, 0.0, 0.0, 0.0), (2.0, 2.0, 0.0, 90.0)))
    assert r.pose(1.0) == pytest.approx((1.0, 0.0, math.radians(45.0)))  # midway: half of both
    assert r.pose(0.5)[0] == pytest.approx(2.0 * (3 * 0.25**2 - 2 * 0.25**3))
    assert r.pose(5.0) == pytest.approx((2.0, 0.0, math.pi / 2))
    # robot at (2, 0) facing +y: a person at world (2, 3) is 3 m straight ahead
    s = _scene([PersonScript(1, True, 1.8, 0, Stand(2.0, 3.0))], r, fps=1.0)
    p = s.truth_at(3)[0]
    assert (p.x, p.y) == (pytest.approx(3.0), pytest.approx(0.0, abs=1e-12))
    assert (p.world_x, p.world_y) == (2.0, 3.0)
    with pytest.raises(InputError, match="increasing"):
        RobotPath(((1.0, 0, 0, 0), (1.0, 1, 0, 0)))


@pytest.mark.parametrize("name", sorted(SUITE))
def test_ground_truth_pixels_are_projections_of_the_3d_points(name):
    """Projecting a person's 3D neck and ankles gives the stored pixels within 0.5 px."""
    scene = SUITE[name]
    cam = scene.camera()
    for f in np.linspace(0, scene.n_frames - 1, 7).astype(int):
        for p in scene.truth_at(int(f)):
            expected = NECK_FRACTION * p.height_m if p.posture == "standing" else 0.53 + 0.29 * p.height_m
            assert p.neck_height == pytest.approx(expected)
            nu, nv, au, av = cam.observe(p.x, p.y, p.neck_height)
            assert _du(nu, p.neck_px[0]) < 0.5 and abs(nv - p.neck_px[1]) < 0.5
            assert _du(au, p.ankle_px[0]) < 0.5 and abs(av - p.ankle_px[1]) < 0.5
            # the ankles are 0.2 m apart, the left one on the camera's right (larger u)
            rho = p.distance
            d = 2 * rho * math.sin(math.radians(abs(_signed_du(p.left_ankle_px[0], p.right_ankle_px[0])) * 360 / cam.width) / 2)
            assert d == pytest.approx(0.2, rel=1e-6)
            assert _signed_du(p.left_ankle_px[0], p.right_ankle_px[0]) > 0
            # the annotation's own camera-model ground truth gives back the exact 3D person
            kp = np.array([[*p.neck_px, 2], [*p.left_ankle_px, 2], [*p.right_ankle_px, 2]])
            gx, gy, gh = ground_truth_person(PersonAnnotation(int(f), p.id, kp), cam)
            assert (gx, gy, gh) == (pytest.approx(p.x, abs=1e-6), pytest.approx(p.y, abs=1e-6), pytest.approx(p.neck_height, abs=1e-6))


FAR_SCENES = ("hall_far", "plaza_far")


def test_suite_covers_the_papers_conditions():
    scenes = list(SUITE.values())
    assert len(scenes) >= 10
    assert all(10 <= s.duration_s <= 60 for s in scenes)
    assert {s.environment for s in scenes} == {"indoor", "outdoor"}
    assert any(s.robot.moves for s in scenes) and any(not s.robot.moves for s in scenes)
    assert any(s.robot.translates for s in scenes)
    assert {len(s.people) for s in scenes} >= {1, 2, 3, 5}
    assert all(sum(p.is_target for p in s.people) == 1 for s in scenes)
    for s in scenes:
        assert all(1.55 <= p.height_m <= 1.95 for p in s.people)
        dist = [p.distance for f in range(0, s.n_frames, 10) for p in s.truth_at(f) if p.is_target]
        if s.name == "recede_approach":
            assert 8.0 <= max(dist) <= 10.0 and min(dist) <= 1.1
        elif s.name in FAR_SCENES:
            assert 10.5 <= max(dist) <= 12.5  # the target beyond 10 m ...
            others = [p.distance for f in range(0, s.n_frames, 10) for p in s.truth_at(f) if not p.is_target]
            assert np.mean(np.array(others) > 10.0) > 0.6  # ... and bystanders too, most of the time
        else:
            assert max(dist) <= 8.0
    default = SUITE[DEFAULT_SCENE]
    assert len(default.people) == 3 and 15 <= default.duration_s <= 25


def test_walking_speeds_within_half_to_one_and_a_half_metres_per_second():
    for s in SUITE.values():
        ts = np.arange(0.0, s.duration_s, 0.1)
        for p in s.people:
            v = speeds(p.path, ts)
            moving = v[v > 0.05]
            # exclude the one step where a walker stops at the end of a route
            assert np.all(moving[:-1] >= 0.45) if len(moving) > 1 else True, (s.name, p.id)
            assert np.all(v <= 1.55), (s.name, p.id, v.max())


def test_seam_and_occlusion_events_happen_where_the_suite_says():
    s = SUITE["seam_crossings"]
    us = np.array([[p.neck_px[0] for p in s.truth_at(f)] for f in range(s.n_frames)])
    jumps = np.abs(np.diff(us, axis=0)) > s.width / 2  # u wraps 0 <-> W
    assert jumps.any(axis=0).all()  # every person crosses the seam at least once
    occ = SUITE["occlusion_pass"]
    target_hidden = [not p.visible for f in range(occ.n_frames) for p in occ.truth_at(f) if p.is_target]
    assert any(target_hidden) and not all(target_hidden)


def test_seeds_are_deterministic_and_change_the_draw():
    a, b, c = get_scene("crowd_five", seed=7), get_scene("crowd_five", seed=7), get_scene("crowd_five", seed=8)
    assert a == b
    assert [p.height_m for p in a.people] != [p.height_m for p in c.people]
    assert get_scene(DEFAULT_SCENE) == SUITE[DEFAULT_SCENE]


def test_bad_scene_name_and_seed():
    with pytest.raises(InputError, match="unknown scene 'nope'.*indoor_demo"):
        get_scene("nope")
    with pytest.raises(InputError, match="seed"):
        get_scene(DEFAULT_SCENE, seed="3")
    with pytest.raises(InputError, match="seed"):
        get_scene(DEFAULT_SCENE, seed=-1)
    with pytest.raises(InputError, match="environment"):
        _scene([], environment="space")


def _signed_du(a, b, width=1920):
    return (a - b + width / 2) % width - width / 2


def _du(a, b, width=1920):
    return abs(_signed_du(a, b, width))


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_nobody_walks_through_anybody_or_the_robot(seed):
    import itertools

    for name in SUITE:
        s = get_scene(name, seed)
        ts = np.arange(0.0, s.duration_s, 0.05)
        pos = np.array([[p.path.position(t) for t in ts] for p in s.people])  # (people, T, 2)
        robot = np.array([s.robot.pose(t)[:2] for t in ts])
        assert np.hypot(*(pos - robot[None]).transpose(2, 0, 1)).min() >= 0.9, name
        for i, j in itertools.combinations(range(len(pos)), 2):
            assert np.hypot(*(pos[i] - pos[j]).T).min() >= 0.7, (name, i + 1, j + 1)
