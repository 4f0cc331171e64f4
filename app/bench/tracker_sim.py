"""The tracker on the observation simulator (pipeline.scenes.observation_sim): ID switches at the seam,
target proxies of the paper's metrics, timing. Used by `panotrack bench-track` and the tests.

Matching a person to a track uses the scorer's gate (pipeline.scoring.matching.Gate: bearing
within 10 deg, range within max(0.5 m, 25 %)), one-to-one by the Hungarian method on ground
distance, confirmed tracks only. Per run:

- id_switches: a person matched to a track other than the last one it was matched to;
- seam crossings: frames where a person's neck column jumps across the seam; a crossing is
  switched when the person's matched track id in the +-SEAM_WINDOW frames around it is not
  one id (only crossings where the person is matched both before and after count). Crossings
  where the person is hidden behind someone within +-SEAM_CLEAR frames are counted apart
  (seam_*_occluded): a switch there is an occlusion's, not the seam's;
- velocity error: |track velocity - the person's ground velocity|, both in the robot's axes
  (without ego-motion a turning robot makes standing people seem to move);
- target (proxies of M1/M2/M3): the fraction of frames in which the reported target is on the
  target (gate, and no other person closer), the number of times the reported target id
  changes, the mean ground error while on it.
"""
from __future__ import annotations

import math
import os
import platform
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from panotrack.pipeline.config import TargetConfig, TrackerConfig
from panotrack.pipeline.scenes.observation_sim import SimFrame, simulate
from panotrack.pipeline.scenes.suite import SUITE, get_scene
from panotrack.pipeline.scoring.matching import Gate
from panotrack.pipeline.tracking.ground_frame import IDENTITY, Pose2D
from panotrack.pipeline.tracking.target import TargetManager
from panotrack.pipeline.tracking.tracker import Tracker
from panotrack.pipeline.types import DetectionResult

SEAM_WINDOW = 30  # frames either side of a seam crossing
SEAM_CLEAR = 10  # a crossing is the seam's alone when the person is visible this many frames either side


class SimStrategy:
    """Replays simulated detections through the Strategy interface (for TrackingPipeline)."""

    name = "sim"

    def __init__(self, frames: list[SimFrame]):
        self.frames = frames
        self.k = 0
        self.targets: list = []

    def detect(self, frame, camera) -> DetectionResult:
        f = self.frames[min(self.k, len(self.frames) - 1)]
        self.k += 1
        return DetectionResult(list(f.detections), (camera.width, camera.height), self.name, {"total": 0.0})

    def set_target(self, pixel) -> None:
        self.targets.append(pixel)


@dataclass
class SimRun:
    scene: str
    seed: int
    frames: int = 0
    id_switches: int = 0
    seam_crossings: int = 0
    seam_switches: int = 0
    seam_crossings_occluded: int = 0  # crossings with the person hidden by someone within +-SEAM_CLEAR frames
    seam_switches_occluded: int = 0
    target_tracked: float = 0.0
    target_id_changes: int = 0
    target_error_m: float | None = None
    velocity_error_ms: float | None = None  # mean |v_track - v_person| (m/s, ground velocity in robot axes)
    step_ms: list[float] = field(default_factory=list, repr=False)
    reid_ms: list[float] = field(default_factory=list, repr=False)


# Clothes (torso BGR, legs BGR) of the simulator's appearance variants, for painted frames.
PALETTE = (((40, 40, 200), (140, 60, 20)), ((60, 180, 60), (40, 200, 230)), ((200, 200, 200), (30, 30, 30)),
           ((160, 50, 150), (90, 90, 90)), ((0, 140, 255), (120, 40, 40)))


def paint_people(background: np.ndarray, truth, camera) -> np.ndarray:
    """A frame with each visible person drawn as a two-colour billboard (far first), for re-id."""
    img = background.copy()
    W = camera.width
    for p in sorted(truth, key=lambda p: -p.distance):
        if not p.visible:
            continue
        (nu, nv), (au, av) = p.neck_px, p.ankle_px
        L = av - nv
        if L <= 2:
            continue
        half = max(2, int(0.14 * L))
        hip = int(nv + 0.38 * L)
        cols = np.arange(int(nu) - half, int(nu) + half) % W
        torso, legs = PALETTE[p.appearance % len(PALETTE)]
        img[max(0, int(nv - 0.15 * L)):hip, cols] = torso
        img[hip:int(av), cols] = legs
    return img


def run_sim(scene_name: str, seed: int, tracker_config: TrackerConfig = TrackerConfig(),
            target_config: TargetConfig = TargetConfig(), use_pose: bool = True, appearance: bool = True,
            sim_kwargs: dict | None = None) -> SimRun:
    """Track one simulated scene. use_pose=False: no ego-motion (the paper: tracks in the robot frame).
    appearance=True paints every frame (paint_people) so re-identification has crops to work on."""
    scene = get_scene(scene_name, seed)
    frames = simulate(scene, seed=seed, **(sim_kwargs or {}))
    cam = scene.camera()
    background = textured_background(cam.width, cam.height, seed) if appearance else None
    tracker = Tracker(cam, tracker_config)
    target = TargetManager(cam, target_config)
    gate = Gate()
    run = SimRun(scene_name, seed, len(frames))
    matched: dict[int, list[tuple[int, int]]] = {}  # person -> [(frame, track id)]
    last: dict[int, int] = {}
    crossings: list[tuple[int, int]] = []
    prev_u: dict[int, float] = {}
    visible: dict[int, dict[int, bool]] = {}
    prev_world: dict[int, tuple[float, float, float]] = {}
    vel_err: list[float] = []
    on_target, errors, target_ids = 0, [], []
    for f in frames:
        pose = Pose2D(*f.robot_pose) if use_pose else IDENTITY
        t0 = time.perf_counter()
        tracks = tracker.step(f.detections, f.t, pose)
        t1 = time.perf_counter()
        image = paint_people(background, f.truth, cam) if background is not None else None
        t2 = time.perf_counter()
        status = target.update(tracks, image, pose)
        run.reid_ms.append((time.perf_counter() - t2) * 1e3)
        run.step_ms.append((t1 - t0) * 1e3)
        gt = np.array([[p.x, p.y] for p in f.truth]).reshape(-1, 2)
        conf = [tr for tr in tracks if tr.confirmed]
        est = np.array([tr.robot_position(pose) for tr in conf]).reshape(-1, 2)
        for p in f.truth:
            if p.id in prev_u and abs(p.neck_px[0] - prev_u[p.id]) > cam.width / 2:
                crossings.append((p.id, f.frame))
            prev_u[p.id] = p.neck_px[0]
            visible.setdefault(p.id, {})[f.frame] = p.visible
        if len(conf) and len(gt):
            ok = gate.mask(est, gt)
            d = np.linalg.norm(gt[:, None, :] - est[None, :, :], axis=2)
            rows, cols = linear_sum_assignment(np.where(ok, d, 1e6))
            c, sn = math.cos(f.robot_pose[2]), math.sin(f.robot_pose[2])
            for i, j in zip(rows, cols):
                if not ok[i, j]:
                    continue
                pid, tid = f.truth[i].id, conf[j].id
                p = f.truth[i]
                if pid in prev_world and f.t > prev_world[pid][0]:
                    # the person's ground velocity in the robot's axes vs the track's
                    t_prev, wx, wy = prev_world[pid]
                    vx, vy = (p.world_x - wx) / (f.t - t_prev), (p.world_y - wy) / (f.t - t_prev)
                    ev = np.array(conf[j].robot_velocity(pose))
                    vel_err.append(float(np.hypot(ev[0] - (c * vx + sn * vy), ev[1] - (-sn * vx + c * vy))))
                if pid in last and last[pid] != tid:
                    run.id_switches += 1
                last[pid] = tid
                matched.setdefault(pid, []).append((f.frame, tid))
        for p in f.truth:
            prev_world[p.id] = (f.t, p.world_x, p.world_y)
        # the target
        tgt = next((k for k, p in enumerate(f.truth) if p.is_target), None)
        rep = next((tr for tr in tracks if tr.id == status.target_id), None) if status.target_id is not None else None
        if rep is not None:
            if not target_ids or target_ids[-1] != rep.id:
                target_ids.append(rep.id)
            if tgt is not None:
                xy = np.array(rep.robot_position(pose))
                dist = np.linalg.norm(gt - xy[None], axis=1)
                if gate.contains(xy, gt[tgt]) and int(np.argmin(dist)) == tgt:
                    on_target += 1
                    errors.append(float(dist[tgt]))
    for pid, fr in crossings:
        ids_before = {tid for k, tid in matched.get(pid, []) if fr - SEAM_WINDOW <= k < fr}
        ids_after = {tid for k, tid in matched.get(pid, []) if fr <= k <= fr + SEAM_WINDOW}
        if not ids_before or not ids_after:
            continue
        switched = len(ids_before | ids_after) > 1
        vis = visible.get(pid, {})
        if all(vis.get(k, True) for k in range(fr - SEAM_CLEAR, fr + SEAM_CLEAR + 1)):
            run.seam_crossings += 1
            run.seam_switches += switched
        else:
            run.seam_crossings_occluded += 1
            run.seam_switches_occluded += switched
    run.target_tracked = on_target / max(1, len(frames))
    run.target_id_changes = max(0, len(target_ids) - 1)
    run.target_error_m = float(np.mean(errors)) if errors else None
    run.velocity_error_ms = float(np.mean(vel_err)) if vel_err else None
    return run


def summarise(runs: list[SimRun]) -> dict:
    errs = [r.target_error_m for r in runs if r.target_error_m is not None]
    return {
        "runs": len(runs),
        "frames": sum(r.frames for r in runs),
        "id_switches": sum(r.id_switches for r in runs),
        "seam_crossings": sum(r.seam_crossings for r in runs),
        "seam_switches": sum(r.seam_switches for r in runs),
        "runs_with_seam_switch": sum(1 for r in runs if r.seam_switches),
        "seam_crossings_occluded": sum(r.seam_crossings_occluded for r in runs),
        "seam_switches_occluded": sum(r.seam_switches_occluded for r in runs),
        "target_tracked_mean": round(float(np.mean([r.target_tracked for r in runs])), 4) if runs else None,
        "target_one_id_fraction": round(sum(1 for r in runs if r.target_id_changes == 0) / max(1, len(runs)), 4),
        "target_error_m_mean": round(float(np.mean(errs)), 4) if errs else None,
        "velocity_error_ms_mean": _mean([r.velocity_error_ms for r in runs]),
    }


def _mean(values):
    v = [x for x in values if x is not None]
    return round(float(np.mean(v)), 4) if v else None


def percentile_ms(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    return {"median": round(float(np.median(a)), 4), "p90": round(float(np.percentile(a, 90)), 4),
            "mean": round(float(a.mean()), 4)} if a.size else {}


def step_timing(n_people: int = 5, frames: int = 300, backend: str = "batched", seed: int = 0,
                image: np.ndarray | None = None) -> dict:
    """Median ms per frame of tracker.step (predict, associate, update) and re-id, n_people in view."""
    from panotrack.pipeline.scenes.script import Circle, PersonScript, Scene

    people = tuple(
        PersonScript(id=k + 1, is_target=k == 0, height_m=1.6 + 0.05 * k, appearance=k % 5,
                     path=Circle(0.0, 0.0, 2.0 + 0.8 * k, 0.8, start_deg=72.0 * k, ccw=bool(k % 2)))
        for k in range(n_people)
    )
    scene = Scene(name="timing", description="n people circling", duration_s=frames / 30.0, people=people)
    sim = simulate(scene, seed=seed, p_miss=0.0, p_false=0.0, occlusion=False)
    cam = scene.camera()
    tracker = Tracker(cam, TrackerConfig(backend=backend))
    target = TargetManager(cam, TargetConfig())
    step, reid, tracks_seen = [], [], []
    for f in sim:
        t0 = time.perf_counter()
        tracks = tracker.step(f.detections, f.t)
        t1 = time.perf_counter()
        target.update(tracks, image)
        t2 = time.perf_counter()
        step.append((t1 - t0) * 1e3)
        reid.append((t2 - t1) * 1e3)
        tracks_seen.append(len(tracks))
    warm = slice(30, None)  # once every track exists
    total = [a + b for a, b in zip(step[warm], reid[warm])]
    return {"people": n_people, "backend": backend, "frames": len(step[warm]),
            "tracks_median": float(np.median(tracks_seen[warm])),
            "track_step_ms": percentile_ms(step[warm]), "reid_ms": percentile_ms(reid[warm]),
            "total_ms": percentile_ms(total)}


def textured_background(width: int = 1920, height: int = 960, seed: int = 0) -> np.ndarray:
    """A textured panorama to cut body crops from when timing re-id (no rendering needed)."""
    import cv2

    rng = np.random.default_rng(seed)
    return cv2.resize(rng.integers(0, 255, (height // 8, width // 8, 3), dtype=np.uint8), (width, height),
                      interpolation=cv2.INTER_CUBIC)


VARIANTS = {
    "gnn (default)": dict(association="gnn"),
    "greedy (ref code)": dict(association="greedy"),
    "gnn, ref birth rule": dict(association="gnn", birth_rule="ref"),
}
# A harder observation model for the association comparison: 8 px keypoint noise, 15 % misses,
# a false positive in 20 % of frames.
NOISY = dict(noise_px=8.0, p_miss=0.15, p_false=0.2)


def bench_track(seeds: int, compare_seeds: int, scenes: list[str], skip: set[str], log=lambda s: None) -> dict:
    """What `panotrack bench-track` reports: (a) the seam sweep over `seeds` seeds, (b) the step
    timing of both backends, (c) the association and ego-motion comparisons over `scenes`
    (`compare_seeds` seeds each); a part named in `skip` ("seam", "timing", "compare") is left out."""
    doc: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load": _load()}}
    t_all = time.time()
    if "seam" not in skip:
        t0 = time.time()
        runs = [run_sim("seam_crossings", s, appearance=False) for s in range(seeds)]
        doc["seam_sweep"] = summarise(runs) | {"wall_s": round(time.time() - t0, 1),
                                               "seeds_with_seam_switch": [r.seed for r in runs if r.seam_switches]}
        s = doc["seam_sweep"]
        log(f"(a) seam sweep, {seeds} seeds: {s['seam_crossings']} clear crossings, {s['seam_switches']} ID switches "
            f"at the seam (seeds {s['seeds_with_seam_switch'] or 'none'}); crossings while hidden by someone: "
            f"{s['seam_crossings_occluded']}, {s['seam_switches_occluded']} switched; {s['id_switches']} ID switches in all")
    if "timing" not in skip:
        img = textured_background()
        doc["timing"] = [step_timing(5, backend=b, image=img) for b in ("batched", "filterpy")]
        for t in doc["timing"]:
            log(f"(b) 5 people, {t['backend']}: track step median {t['track_step_ms']['median']:.3f} ms, "
                f"re-id {t['reid_ms']['median']:.3f} ms, together {t['total_ms']['median']:.3f} ms")
    if "compare" not in skip:
        table = {}
        for name, v in VARIANTS.items():
            cfg = replace(TrackerConfig(), association=v["association"], birth_rule=v.get("birth_rule", "gated"))
            runs = [run_sim(sc, seed, cfg) for sc in scenes for seed in range(compare_seeds)]
            table[name] = t = summarise(runs)
            log(f"(c) {name:22s}: ID switches {t['id_switches']:4d}, target tracked {t['target_tracked_mean']:.3f}, "
                f"target one ID {t['target_one_id_fraction']:.2f}, target error {t['target_error_m_mean']} m")
        doc["compare"] = {"scenes": scenes, "seeds": compare_seeds, "variants": table}
        crowded = [sc for sc in scenes if len(SUITE[sc].people) >= 3]
        noisy = {}
        for a in ("gnn", "greedy") if crowded else ():
            cfg = replace(TrackerConfig(), association=a)
            runs = [run_sim(sc, seed, cfg, appearance=False, sim_kwargs=NOISY)
                    for sc in crowded for seed in range(compare_seeds)]
            noisy[a] = t = summarise(runs)
            log(f"(c) noisy, 3-5 people, {a:6s}: ID switches {t['id_switches']:4d}, "
                f"target error {t['target_error_m_mean']} m")
        doc["compare_noisy"] = {"scenes": crowded, "sim": NOISY, "variants": noisy}
        moving = [sc for sc in scenes if SUITE[sc].robot.moves]
        ego = {}
        for name, use_pose in (("with ego-motion (odometry)", True), ("without (paper)", False)) if moving else ():
            runs = [run_sim(sc, seed, use_pose=use_pose) for sc in moving for seed in range(compare_seeds)]
            ego[name] = t = summarise(runs)
            log(f"(c) moving robot, {name:26s}: ID switches {t['id_switches']:3d}, velocity error "
                f"{t['velocity_error_ms_mean']} m/s, target tracked {t['target_tracked_mean']:.3f}")
        doc["egomotion_moving_scenes"] = {"scenes": moving, "variants": ego}
    doc["wall_s"] = round(time.time() - t_all, 1)
    return doc


def _load():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None
