"""The named scene suite: the paper's evaluation conditions as scripted scenes.

Conditions covered (paper, section 4): indoor / outdoor, static / moving camera, one to five
people, target up to 8 m away (one scene recedes to 9.5 m on purpose); two more scenes (a hall,
a plaza) put the target out to 11-12 m and bystanders 10-15 m away (issue 18); three more show
bystanders from the side and from behind (side_crossings, walking_away: drawn by their motion,
PersonScript view "auto") and seated (seated_bystanders). Motions: the target walks
ahead and around the robot, people cross the 0/360 deg seam (directly behind the robot),
recede to 8-10 m and approach to 1 m, a second person passes between the robot and the target,
two walk side by side and swap sides, the robot turns and drives.

Each scene is built from a seed: the seed draws the people's statures (1.55-1.95 m), their
appearance variants, small offsets of the waypoints and of the walking speeds (kept within
0.5-1.5 m/s). Same name + same seed -> the identical Scene.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from ..errors import InputError
from .script import Circle, PersonScript, RobotPath, Scene, Stand, Walk

DEFAULT_SCENE = "indoor_demo"
N_APPEARANCES = 5  # distinct-looking people the renderer provides (people.py)
MIN_SPEED, MAX_SPEED = 0.5, 1.5


@dataclass(frozen=True)
class _Draw:
    """The seeded random choices of one scene."""

    rng: np.random.Generator
    appearances: list[int]

    def height(self) -> float:
        return float(self.rng.uniform(1.55, 1.95))

    def speed(self, nominal: float) -> float:
        return float(np.clip(nominal * self.rng.uniform(0.92, 1.08), MIN_SPEED, MAX_SPEED))

    def pts(self, *points, jitter: float = 0.15) -> tuple[tuple[float, float], ...]:
        off = self.rng.uniform(-jitter, jitter, size=(len(points), 2))
        return tuple((float(x + dx), float(y + dy)) for (x, y), (dx, dy) in zip(points, off))


def _person(d: _Draw, pid: int, path, target: bool = False, view: str = "front", posture: str = "standing") -> PersonScript:
    return PersonScript(id=pid, is_target=target, height_m=d.height(), appearance=d.appearances[pid - 1], path=path,
                        view=view, posture=posture)


def _indoor_demo(d: _Draw) -> dict:
    return dict(
        description="default demo: target walks a loop 2.5-4.5 m ahead, a second person passes between, a third crosses the seam behind",
        duration_s=20.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(d.pts((2.5, 0.0), (3.5, 1.6), (4.5, 0.0), (3.5, -1.6), (2.5, 0.0)), d.speed(0.9), loop=True), True),
            _person(d, 2, Walk(d.pts((1.6, 4.5), (1.4, -4.5)), d.speed(1.1), start_s=5.0)),
            _person(d, 3, Walk(d.pts((-3.5, 3.0), (-4.0, -3.0), (-3.2, -3.6), (-3.0, 3.0)), d.speed(0.8))),
        ),
    )


def _target_ahead(d: _Draw) -> dict:
    return dict(
        description="one person, the target, zig-zags 1.5-4 m ahead of a static robot",
        duration_s=15.0,
        environment="indoor",
        people=(_person(d, 1, Walk(d.pts((1.5, 0.0), (3.0, 1.5), (4.0, 0.0), (3.0, -1.5), (1.5, 0.0), (2.5, 1.0)), d.speed(1.0)), True),),
    )


def _target_circles(d: _Draw) -> dict:
    return dict(
        description="the target walks a full circle of 2.5 m around the robot, crossing the seam behind it",
        duration_s=20.0,
        environment="indoor",
        people=(_person(d, 1, Circle(0.0, 0.0, 2.5 + d.rng.uniform(-0.2, 0.2), d.speed(1.0), start_deg=0.0), True),),
    )


def _seam_crossings(d: _Draw) -> dict:
    return dict(
        description="three people: the target circles at 3 m, two others cross the 0/360 seam 4-7 m behind the robot",
        duration_s=20.0,
        environment="outdoor",
        people=(
            _person(d, 1, Circle(0.0, 0.0, 3.0, d.speed(1.1), start_deg=90.0, ccw=True), True),
            _person(d, 2, Walk(d.pts((-4.5, 4.0), (-4.5, -4.0), (-3.8, -4.5), (-3.8, 4.0)), d.speed(0.9))),
            _person(d, 3, Walk(d.pts((-6.0, -5.0), (-6.2, 5.0), (-6.9, 5.4), (-6.8, -5.0)), d.speed(1.2))),
        ),
    )


def _recede_approach(d: _Draw) -> dict:
    route = d.pts((1.0, 0.0), (9.5, 0.3), (9.5, 0.9), (1.3, 0.4), (0.8, 0.8), (8.0, 5.0), (8.3, 5.5), (1.0, 0.9), jitter=0.1)
    return dict(
        description="the target recedes to 9.5 m and approaches to 1 m, twice; a bystander stands aside",
        duration_s=30.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(route, d.speed(1.25), corner_m=0.3), True),
            _person(d, 2, Stand(*d.pts((-2.5, 3.0))[0])),
        ),
    )


def _occlusion_pass(d: _Draw) -> dict:
    return dict(
        description="the target walks slowly 3.5 m ahead while two people pass between it and the robot",
        duration_s=15.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(d.pts((3.5, -1.5), (3.5, 1.5), (4.0, 1.9), (4.0, -1.5)), 0.5), True),
            _person(d, 2, Walk(d.pts((1.5, 4.0), (1.5, -4.0), (-2.0, -5.0)), d.speed(1.0), start_s=1.0)),
            _person(d, 3, Walk(d.pts((2.2, 5.0), (2.2, -5.0)), d.speed(1.2), start_s=7.0)),
        ),
    )


def _side_by_side_swap(d: _Draw) -> dict:
    v = d.speed(0.9)
    # the companion walks a step (1.1 s) behind, so the two cross without colliding; at the far
    # end each turns to its own side and they come back 2 m apart, closing in near the robot
    return dict(
        description="the target and a companion (a step behind) walk away from the robot side by side, swap sides, turn and come back",
        duration_s=20.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(((2.0, 0.5), (4.0, 0.5), (6.0, -0.5), (7.0, -0.5), (7.6, -1.0), (7.0, -1.5), (4.0, -1.0), (2.5, -0.5)), v), True),
            _person(d, 2, Walk(((2.0, -0.5), (4.0, -0.5), (6.0, 0.5), (7.0, 0.5), (7.6, 1.0), (7.0, 1.5), (4.0, 1.0), (2.5, 0.5)), v, start_s=1.1)),
        ),
    )


def _robot_turning(d: _Draw) -> dict:
    return dict(
        description="the robot turns in place (90 deg left, 135 deg right, back): the whole panorama shifts",
        duration_s=15.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(d.pts((3.0, 0.0), (3.0, 2.0), (2.0, 2.5)), 0.5), True),
            _person(d, 2, Walk(d.pts((-2.0, -3.0), (2.0, -3.0), (2.5, -3.6), (-2.0, -3.6)), d.speed(0.9))),
        ),
        robot=RobotPath(((0.0, 0, 0, 0.0), (2.0, 0, 0, 0.0), (5.0, 0, 0, 90.0), (9.0, 0, 0, -45.0), (12.0, 0, 0, 0.0))),
    )


def _robot_driving(d: _Draw) -> dict:
    v = d.speed(0.8)
    # the robot keeps about 3 m behind the target; smoothstep legs of 5 s vary that by +-0.4 m
    keys = tuple((t, v * t, 0.0, 0.0) for t in (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0))
    return dict(
        description="the robot drives forward behind the target walking 2.5-3.5 m ahead; another person walks past",
        duration_s=30.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(((3.0, 0.0), (3.0 + v * 40, 0.0)), v), True),
            _person(d, 2, Walk(d.pts((22.0, 1.5), (-5.0, 1.5)), d.speed(1.2))),
        ),
        robot=RobotPath(keys),
    )


def _turn_and_drive(d: _Draw) -> dict:
    return dict(
        description="indoor: the robot follows the target around a corner, driving and turning; two bystanders",
        duration_s=40.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(((2.5, 0.0), (8.0, 0.0), (9.0, 1.0), (9.0, 8.0), (8.0, 9.0), (3.0, 9.0)), 0.7), True),
            _person(d, 2, Stand(*d.pts((6.0, -1.5))[0])),
            _person(d, 3, Walk(d.pts((11.0, 3.0), (11.0, 7.0), (11.6, 7.4), (11.6, 3.0)), d.speed(0.8))),
        ),
        robot=RobotPath(((0.0, 0, 0, 0), (8.0, 5.2, 0, 0), (14.0, 7.5, 1.5, 90), (22.0, 7.5, 6.5, 90), (28.0, 6.0, 7.5, 180), (36.0, 4.8, 7.8, 180))),
    )


def _crowd_five(d: _Draw) -> dict:
    # each walker keeps to its own lane, so nobody walks through anybody
    return dict(
        description="five people, the target among them, walking within 9 m of a static robot",
        duration_s=30.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(d.pts((2.0, 0.0), (5.0, 3.0), (7.5, 0.0), (5.0, -3.0), (2.0, 0.0)), d.speed(0.9), loop=True), True),
            _person(d, 2, Walk(d.pts((-6.0, 5.0), (6.0, 5.0), (6.6, 5.6), (-6.0, 5.6)), d.speed(1.1))),
            _person(d, 3, Circle(-3.5, 0.0, 2.2, d.speed(1.0), start_deg=200.0, ccw=False)),
            _person(d, 4, Stand(*d.pts((0.5, -4.2))[0])),
            _person(d, 5, Walk(d.pts((4.0, -6.0), (-6.0, -6.5), (-6.4, -5.8), (4.0, -5.4)), d.speed(0.7))),
        ),
    )


def _far_target(d: _Draw) -> dict:
    return dict(
        description="the target walks back and forth 6-8 m ahead; a nearer person stands at the side",
        duration_s=20.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(d.pts((6.0, -2.0), (7.5, 0.0), (6.5, 2.0), (8.0, 0.5), (6.0, -2.0)), d.speed(0.8)), True),
            _person(d, 2, Walk(d.pts((1.5, -2.0), (2.0, -1.0)), 0.5)),
        ),
    )


def _stand_and_go(d: _Draw) -> dict:
    return dict(
        description="the target stands 2 m ahead for 4 s, then walks around the robot's left side",
        duration_s=12.0,
        environment="indoor",
        people=(_person(d, 1, Walk(d.pts((2.0, 0.0), (1.5, 2.0), (-1.0, 2.5), (-2.5, 0.5)), d.speed(1.0), start_s=4.0), True),),
    )


def _hall_far(d: _Draw) -> dict:
    # a large hall: the target walks 11 m away and comes back; three bystanders 10-14 m away
    return dict(
        description="a large hall: the target walks away to 11 m and back; three bystanders walk and stand 10-14 m away",
        duration_s=20.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(d.pts((2.5, 0.3), (11.0, 1.0), (11.3, 1.6), (3.0, 1.2)), d.speed(1.2), corner_m=0.4), True),
            _person(d, 2, Walk(d.pts((12.5, -6.0), (12.5, 6.0)), d.speed(0.9))),
            _person(d, 3, Stand(*d.pts((-9.0, 7.0))[0])),
            _person(d, 4, Walk(d.pts((6.0, -10.0), (-7.0, -10.5)), d.speed(1.0))),
        ),
    )


def _plaza_far(d: _Draw) -> dict:
    # outdoors: the target goes to 12 m; people cross and stand 10-15 m away, one behind the robot
    return dict(
        description="outdoors: the target walks out to 12 m and back; bystanders cross and stand 10-15 m away",
        duration_s=20.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(d.pts((3.0, -0.5), (12.0, -1.5), (12.2, -2.1), (4.0, -1.0)), d.speed(1.3), corner_m=0.4), True),
            _person(d, 2, Walk(d.pts((10.0, 8.0), (13.0, -6.0)), d.speed(1.1))),
            _person(d, 3, Stand(*d.pts((-12.5, -4.0))[0])),
            _person(d, 4, Walk(d.pts((-8.0, 10.0), (6.0, 11.5)), d.speed(1.2))),
            _person(d, 5, Walk(d.pts((-14.0, 3.0), (-11.0, -3.5)), d.speed(0.7))),
        ),
    )


def _side_crossings(d: _Draw) -> dict:
    # bystanders drawn by their motion ("auto"): seen from the front while they approach, from
    # the side while they cross, from behind once they walk off (video_people.py's cut-outs)
    return dict(
        description="bystanders cross in front of and behind the robot, seen from the front, the side and behind; the target loops 2.5-4.5 m ahead",
        duration_s=15.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(d.pts((2.6, 0.0), (3.5, 1.3), (4.5, 0.0), (3.5, -1.3)), d.speed(0.8), loop=True), True),
            _person(d, 2, Walk(d.pts((1.5, 5.0), (1.5, -5.0)), d.speed(1.1), start_s=1.0), view="auto"),
            _person(d, 3, Walk(d.pts((6.2, -6.0), (6.2, 6.0)), d.speed(1.2)), view="auto"),
            _person(d, 4, Walk(d.pts((-3.0, 5.0), (-3.0, -5.0)), d.speed(0.9), start_s=2.0), view="auto"),
        ),
    )


def _walking_away(d: _Draw) -> dict:
    # people start near the robot and walk off in three directions (back views), then turn
    # along the room's edge (side views); the target stays 3-5 m ahead
    return dict(
        description="three bystanders start beside the robot and walk away from it (seen from behind), then turn aside; the target walks 3-5 m ahead",
        duration_s=15.0,
        environment="outdoor",
        people=(
            _person(d, 1, Walk(d.pts((3.0, 0.5), (5.0, -0.3), (3.8, -1.6)), d.speed(0.7), loop=True), True),
            _person(d, 2, Walk(d.pts((0.3, 1.6), (-3.5, 7.5), (-7.5, 7.0), (-10.0, 4.0)), d.speed(1.1)), view="auto"),
            _person(d, 3, Walk(d.pts((-1.5, -0.6), (-8.0, -3.0), (-8.5, -6.5), (-5.0, -9.0)), d.speed(1.2), start_s=0.5), view="auto"),
            _person(d, 4, Walk(d.pts((1.2, -1.6), (5.5, -7.0), (9.5, -7.0)), d.speed(1.0), start_s=1.0), view="auto"),
        ),
    )


def _seated_bystanders(d: _Draw) -> dict:
    return dict(
        description="two bystanders sit 3-4 m from the robot and one 7 m away (seated cut-outs on seats, neck at seat height + torso); the target walks past; one more crosses behind",
        duration_s=12.0,
        environment="indoor",
        people=(
            _person(d, 1, Walk(d.pts((2.5, -0.8), (4.2, 0.5), (3.2, 2.0), (1.6, 1.0)), d.speed(0.8), loop=True), True),
            _person(d, 2, Stand(*d.pts((2.2, 3.2))[0]), posture="sitting"),
            _person(d, 3, Stand(*d.pts((-2.8, -2.2))[0]), posture="sitting"),
            _person(d, 4, Walk(d.pts((-4.5, 4.0), (-4.5, -5.0)), d.speed(1.0)), view="auto"),
            # seated 7 m away: where the recall study finds TILES weak on seated people
            _person(d, 5, Stand(*d.pts((-3.5, -6.1))[0]), posture="sitting"),
        ),
    )


_BUILDERS: dict[str, Callable[[_Draw], dict]] = {
    "indoor_demo": _indoor_demo,
    "target_ahead": _target_ahead,
    "target_circles": _target_circles,
    "seam_crossings": _seam_crossings,
    "recede_approach": _recede_approach,
    "occlusion_pass": _occlusion_pass,
    "side_by_side_swap": _side_by_side_swap,
    "robot_turning": _robot_turning,
    "robot_driving": _robot_driving,
    "turn_and_drive": _turn_and_drive,
    "crowd_five": _crowd_five,
    "far_target": _far_target,
    "stand_and_go": _stand_and_go,
    "hall_far": _hall_far,
    "plaza_far": _plaza_far,
    "side_crossings": _side_crossings,
    "walking_away": _walking_away,
    "seated_bystanders": _seated_bystanders,
}
# Default seed of each scene: its position in the suite (stable as long as scenes are appended).
_DEFAULT_SEEDS = {name: i for i, name in enumerate(_BUILDERS)}


def build_scene(name: str, seed: int) -> Scene:
    rng = np.random.default_rng([seed, sum(map(ord, name))])
    draw = _Draw(rng, [int(a) for a in rng.permutation(N_APPEARANCES)])
    spec = _BUILDERS[name](draw)
    return Scene(name=name, seed=int(seed), **spec)


def get_scene(name: str, seed: int | None = None) -> Scene:
    """The named scene, built from `seed` (default: the scene's own seed); InputError if unknown."""
    if name not in _BUILDERS:
        raise InputError(f"unknown scene {name!r}; valid scenes: {', '.join(_BUILDERS)}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise InputError(f"scene seed must be a non-negative integer, got {seed!r}")
    return build_scene(name, _DEFAULT_SEEDS[name] if seed is None else int(seed))


SUITE: Mapping[str, Scene] = MappingProxyType({name: build_scene(name, s) for name, s in _DEFAULT_SEEDS.items()})
