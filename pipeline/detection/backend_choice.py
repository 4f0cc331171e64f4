"""`--backend auto`: the fastest backend x precision that detects what onnxruntime fp32 detects.

The accuracy check (`agreement`): every candidate runs the real strategies (FULL, TILES, ROI with
its crop on the reference's first person) on the same check frames as onnxruntime fp32, the
reference. Detections are paired per frame by box IoU (u unwrapped across the seam), greedily,
best first; the candidate passes when
    - it finds the same people: at least MIN_MATCH (98 %) of the detections of either side are
      paired at IoU >= 0.5 (the issue allows recall to move by 2 points: reduced precision flips
      the odd detection whose score sits at the threshold, which "exactly the same" would
      punish), and
    - median |box corner difference| <= 1 px and median keypoint distance <= 1 px (joints seen
      above the keypoint threshold in both), over all pairs of all frames and strategies.
Speed: every candidate, the reference included, runs the frames in turn (interleaved passes, so
a load change hits all alike); its figure is its fastest pass in ms (the nearest to a quiet run).

The choice is measured once per machine and model and cached as JSON in
`<cache>/backends/choice-<key>.json`, key = sha256 of (CPU model, usable cores of the machine, the model's
sha256, the provisioned int8 model's tag or none, the onnxruntime and OpenVINO versions): another CPU,
core count, model, int8 model or runtime measures again. OpenVINO int8 is measured where
provisioning quantised the model (quantise.py) but is never auto: it runs on `--precision int8`
(scene-recall showed it losing far people that the check frames do not hold). It is measured by `panotrack model fetch` / `model check` or on first use by a
command (which renders the check frames: pipeline/detection never imports the scenes); without
a cached choice and without check frames, auto is onnxruntime (said in one line).
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import time
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_write_json
from ..types import Detection
from . import model_store
from .backends import BACKEND_NAMES, INT8_MISSING, BackendUnavailable, cpu_capabilities, import_openvino

log = logging.getLogger("panotrack.backend")
REFERENCE = ("onnxruntime", "fp32")
TOLERANCE_PX = 1.0
MIN_IOU = 0.5
MIN_MATCH = 0.98
CHOICE_VERSION = 3

CheckFrames = Callable[[], Sequence[np.ndarray]]  # BGR panoramas with people in them


@lru_cache(maxsize=64)
def say_once(message: str) -> None:
    """One warning line per distinct message per process (the fallbacks are said once)."""
    log.warning(message)


# -- the accuracy check (pure) ------------------------------------------------------------------


@dataclass(frozen=True)
class Agreement:
    reference_detections: int
    paired: int
    same_detections: bool  # exactly: every detection of both sides paired
    box_median_px: float
    keypoint_median_px: float
    candidate_detections: int = -1  # -1: as many as the reference

    @property
    def match_rate(self) -> float:
        """paired / the larger side's count (1.0 when neither side found anyone)."""
        n = max(self.reference_detections, self.candidate_detections)
        return self.paired / n if n > 0 else 1.0

    def passes(self, tolerance_px: float = TOLERANCE_PX, min_match: float = MIN_MATCH) -> bool:
        return (self.match_rate >= min_match and self.box_median_px <= tolerance_px
                and self.keypoint_median_px <= tolerance_px)

    def to_json(self) -> dict:
        return {"reference_detections": self.reference_detections, "candidate_detections": self.candidate_detections,
                "paired": self.paired, "match_rate": round(self.match_rate, 4),
                "same_detections": self.same_detections, "box_median_px": round(self.box_median_px, 3),
                "keypoint_median_px": round(self.keypoint_median_px, 3), "passes": self.passes()}


def _unwrap(box, ref_u0: float, width: float):
    u0, v0, u1, v1 = box
    shift = width * round((ref_u0 - u0) / width) if width > 0 else 0.0
    return (u0 + shift, v0, u1 + shift, v1)


def box_iou(a, b) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def agreement(reference: Sequence[Sequence[Detection]], candidate: Sequence[Sequence[Detection]],
              width: float, keypoint_threshold: float = 0.3) -> Agreement:
    """Pair each frame's detections (greedy by IoU, u unwrapped) and measure the differences."""
    if len(reference) != len(candidate):
        raise ValueError("reference and candidate must cover the same frames")
    same = True
    box_d: list[float] = []
    kp_d: list[float] = []
    n_ref = n_cand = paired = 0
    for ref, cand in zip(reference, candidate):
        n_ref += len(ref)
        n_cand += len(cand)
        same &= len(ref) == len(cand)
        pairs = sorted(((box_iou(r.box, _unwrap(c.box, r.box[0], width)), i, j)
                        for i, r in enumerate(ref) for j, c in enumerate(cand)), reverse=True)
        used_r, used_c = set(), set()
        for iou, i, j in pairs:
            if iou < MIN_IOU or i in used_r or j in used_c:
                continue
            used_r.add(i), used_c.add(j)
            r, c = ref[i], cand[j]
            box_d += [abs(x - y) for x, y in zip(r.box, _unwrap(c.box, r.box[0], width))]
            rk, ck = np.asarray(r.keypoints, float), np.asarray(c.keypoints, float)
            seen = (rk[:, 2] >= keypoint_threshold) & (ck[:, 2] >= keypoint_threshold)
            du = (ck[seen, 0] - rk[seen, 0] + width / 2) % width - width / 2 if width > 0 else ck[seen, 0] - rk[seen, 0]
            kp_d += list(np.hypot(du, ck[seen, 1] - rk[seen, 1]))
        paired += len(used_r)
        same &= len(used_r) == len(ref)
    med = lambda xs: float(np.median(xs)) if xs else 0.0  # noqa: E731
    return Agreement(n_ref, paired, bool(same), med(box_d), med(kp_d), n_cand)


# -- the cache ----------------------------------------------------------------------------------


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def runtime_versions() -> dict[str, str]:
    out = {}
    for mod in ("onnxruntime", "openvino"):
        try:
            out[mod] = (import_openvino() if mod == "openvino" else __import__(mod)).__version__
        except ImportError:
            out[mod] = "missing"
    return out


def machine_identity(model_sha256: str, cores: int, cpu: str | None = None, versions: dict | None = None,
                     int8: str | None = None) -> dict:
    return {"cpu": cpu if cpu is not None else cpu_model(), "cores": int(cores), "model_sha256": model_sha256,
            "int8": int8, "runtimes": versions if versions is not None else runtime_versions()}


def cache_key(identity: dict) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:20]


def choice_path(identity: dict, cache: Path | None = None) -> Path:
    return (cache or model_store.cache_dir()) / "backends" / f"choice-{cache_key(identity)}.json"


@dataclass
class Measured:
    backend: str
    precision: str  # as computed (OpenVINO's "auto" is reported as what it really ran)
    ms: float  # fastest pass over the check frames (FULL + TILES + ROI)
    agreement: dict = field(default_factory=dict)
    passes: bool = False
    error: str = ""


@dataclass
class Choice:
    identity: dict
    measured: list[Measured]
    frames: int
    measured_at: float = 0.0

    def best(self, precision: str = "auto") -> tuple[str, str]:
        """The fastest passing candidate (at `precision` unless "auto"); the reference otherwise.
        "auto" never takes int8: on `scene-recall` it lost 6-8 points in some distance bands (far
        people), which the few check frames cannot see; int8 is there for who asks for it."""
        ok = [m for m in self.measured if m.passes and not m.error
              and (m.precision == precision if precision != "auto" else m.precision in AUTO_PRECISIONS)]
        if not ok:
            return REFERENCE
        m = min(ok, key=lambda m: m.ms)
        return (m.backend, m.precision)

    def to_json(self) -> dict:
        return {"version": CHOICE_VERSION, "identity": self.identity, "frames": self.frames,
                "measured_at": self.measured_at, "measured": [asdict(m) for m in self.measured],
                "choice": list(self.best())}

    @classmethod
    def from_json(cls, doc: dict) -> "Choice":
        if doc.get("version") != CHOICE_VERSION:
            raise ValueError("stale")
        return cls(doc["identity"], [Measured(**m) for m in doc["measured"]], int(doc["frames"]), float(doc.get("measured_at", 0)))


def load_choice(identity: dict, cache: Path | None = None) -> Choice | None:
    path = choice_path(identity, cache)
    try:
        ch = Choice.from_json(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return ch if ch.identity == identity else None


# -- measuring ----------------------------------------------------------------------------------


AUTO_PRECISIONS = ("fp32", "bf16")  # what "auto" may pick (Choice.best)


def candidates(model_path=None) -> list[tuple[str, str]]:
    """Every backend x precision worth trying here, the reference first; OpenVINO int8 where the
    model (`model_path`, None = the default one) has a provisioned int8 version."""
    out = [REFERENCE]
    try:
        ov = import_openvino()
    except ImportError:
        return out
    caps = cpu_capabilities(ov.Core())
    out.append(("openvino", "fp32"))
    if "BF16" in caps:
        out.append(("openvino", "bf16"))
    if int8_tag(model_path) is not None:
        out.append(("openvino", "int8"))
    return out


def int8_tag(model_path) -> str | None:
    """The tag of the model's provisioned int8 version, None without one (or without the model)."""
    from .quantise import find_int8

    path, _ = model_store.resolve_model_path(model_path)
    if not path.is_file():
        return None
    found = find_int8(model_store.file_sha256(path))
    return found.tag if found is not None else None


def measure(model_path, frames: Sequence[np.ndarray], threads: int, passes: int = 3,
            candidate_list: list[tuple[str, str]] | None = None, say=print) -> list[Measured]:
    """Run every candidate's strategies on the frames (interleaved passes) against the reference."""
    from ..camera import EquirectCamera
    from ..config import DetectorConfig
    from .pose import PoseEstimator
    from .strategies import body_centre, make_strategy

    if not frames:
        raise InputError("the accuracy check needs at least one frame")
    cands = candidate_list or candidates(model_path)
    if cands[0] != REFERENCE:
        cands = [REFERENCE] + [c for c in cands if c != REFERENCE]
    H, W = frames[0].shape[:2]
    camera = EquirectCamera(W, H)
    runners, results = [], []
    for be, prec in cands:
        cfg = DetectorConfig(threads=threads, backend=be, precision=prec)
        try:
            est = PoseEstimator(model_path, cfg)
        except BackendUnavailable as exc:
            results.append(Measured(be, prec, float("inf"), error=str(exc)))
            runners.append(None)
            continue
        results.append(Measured(be, est.backend.precision, float("inf")))
        runners.append({s: make_strategy(s, est, cfg) for s in ("full", "tiles", "roi")})
    ref_full = [runners[0]["full"].detect(f, camera).detections for f in frames]
    roi_centres = [body_centre(d[0], W) if d else (W / 2, H / 2) for d in ref_full]

    def run_all(strats) -> tuple[list, float]:
        t0 = time.perf_counter()
        out = []
        for f, c in zip(frames, roi_centres):
            out.append(strats["full"].detect(f, camera).detections)
            out.append(strats["tiles"].detect(f, camera).detections)
            strats["roi"].reset()
            strats["roi"].set_target(c)
            out.append(strats["roi"].detect(f, camera).detections)
        return out, (time.perf_counter() - t0) * 1000.0

    outputs: list = [None] * len(cands)
    for p in range(passes + 1):  # pass 0 warms up (compiles, caches) and gives the outputs
        for k, strats in enumerate(runners):
            if strats is None:
                continue
            dets, ms = run_all(strats)
            if p == 0:
                outputs[k] = dets
            else:
                results[k].ms = min(results[k].ms, ms)
    for k, m in enumerate(results):
        if outputs[k] is None:
            continue
        ag = agreement(outputs[0], outputs[k], W)
        m.agreement, m.passes = ag.to_json(), ag.passes()
        say(f"{m.backend} {m.precision}: {m.ms:.0f} ms per pass, boxes {ag.box_median_px:.2f} px, keypoints "
            f"{ag.keypoint_median_px:.2f} px, {ag.paired} of {ag.reference_detections} reference / "
            f"{ag.candidate_detections} own detections paired -> {'ok' if m.passes else 'rejected'}")
    return results


def identity_for(model_path) -> dict:
    """The machine (CPU model, usable cores: not the threads one estimator is given, so a batch
    worker with one thread finds the machine's choice) and the model file."""
    from .pose import available_cores

    path, _ = model_store.resolve_model_path(model_path)
    if not path.is_file():
        model_store.check_model(model_path)  # the missing-model error with its fixing command
    return machine_identity(model_store.file_sha256(path), available_cores(), int8=int8_tag(path))


def measure_and_cache(model_path, frames_fn: CheckFrames, threads: int = 0, cache: Path | None = None, say=print) -> Choice:
    from .pose import available_cores

    identity = identity_for(model_path)
    frames = list(frames_fn())
    say(f"measuring the backends on {len(frames)} check frames (once per machine and model)")
    measured = measure(model_path, frames, threads or available_cores(), say=say)
    choice = Choice(identity, measured, len(frames), time.time())
    path = choice_path(identity, cache)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, choice.to_json())
    be, prec = choice.best()
    say(f"auto = {be} {prec} (cached in {path})")
    return choice


def resolve(backend: str, precision: str, model_path, threads: int = 0, frames_fn: CheckFrames | None = None,
            cache: Path | None = None) -> tuple[str, str]:
    """The concrete (backend, precision) for a request; "auto" parts come from the cached choice,
    measured now when frames_fn is given and nothing is cached. "auto" defers to
    $PANOTRACK_BACKEND when that is set (as the model path defers to $PANOTRACK_MODEL)."""
    if backend == "auto":
        backend = env_backend()
        if backend not in BACKEND_NAMES:
            raise InputError(f"$PANOTRACK_BACKEND must be one of {', '.join(BACKEND_NAMES)}, not {backend!r}")
    if precision == "int8":  # only OpenVINO runs int8, and only a provisioned model (quantise.py)
        if backend == "onnxruntime":
            raise BackendUnavailable("backend onnxruntime runs fp32 only, not int8; use --backend openvino for int8")
        if int8_tag(model_path) is None:
            raise BackendUnavailable(INT8_MISSING)
        return ("openvino", "int8")
    if backend != "auto":
        return backend, precision
    if precision not in ("auto", "fp32", "bf16"):
        raise InputError(f"precision must be one of 'auto', 'fp32', 'bf16', 'int8', not {precision!r}")
    identity = identity_for(model_path)
    choice = load_choice(identity, cache)
    if choice is None and frames_fn is not None:
        say_once("backend auto: measuring the backends once for this machine and model (about 20 s; cached afterwards)")
        choice = measure_and_cache(model_path, frames_fn, threads, cache, say=log.info)
    if choice is None:
        say_once("backend auto: no measured choice for this machine and model yet (`panotrack model check` measures it); "
                 "using onnxruntime")
        return REFERENCE if precision in ("auto", "fp32") else ("openvino", precision)
    return choice.best(precision) if precision == "auto" else _with_precision(choice, precision)


def _with_precision(choice: Choice, precision: str) -> tuple[str, str]:
    be, prec = choice.best(precision)
    if prec != precision:  # nothing at that precision passed: the user asked for it anyway
        return ("onnxruntime", "fp32") if precision == "fp32" else ("openvino", precision)
    return be, prec


def env_backend(default: str = "auto") -> str:
    """$PANOTRACK_BACKEND, else `default`."""
    return os.environ.get("PANOTRACK_BACKEND") or default


__all__ = ["BackendUnavailable", "Agreement", "Choice", "Measured", "agreement", "candidates", "measure", "measure_and_cache", "resolve",
           "load_choice", "machine_identity", "cache_key", "choice_path", "env_backend", "say_once"]
