"""Real person pixels for the scenes: cut-outs from the sample photos the model fetch provides.

Once per cache: the pose model (pipeline.pose.PoseEstimator) runs at high resolution on
assets/bus.jpg; every person it sees whole (confident, both shoulders and both ankles, box clear
of the photo's border) is cut out with cv2.grabCut seeded by the box and the skeleton, and stored
as an RGBA PNG with its neck (shoulders' midpoint) and ankle pixels in people/people.json under
the cache. Later runs only read the PNGs. Appearance variants (mirror, clothing colour shifts)
make N_VARIANTS distinct-looking people out of the photo's few.

Coordinates in a cut-out are (a, b) pixels, a to the right, b down, like the photo's.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from ..detection import model_store
from ..errors import PanotrackError
from ..io.atomic import atomic_write_bytes, atomic_write_json
from ..types import KP

PHOTO = "bus.jpg"
CACHE_VERSION = 4  # bump when the cutting changes: old caches are rebuilt
POSE_INPUT = (1280, 1280)  # high resolution for the one-off keypoint location
MIN_PERSON_SCORE = 0.7
MIN_JOINT_SCORE = 0.5
N_VARIANTS = 5
Pixel = tuple[float, float]


@dataclass(frozen=True)
class CutOut:
    """One person's pixels: BGRA, alpha 0 outside the person; joints in cut-out pixels."""

    name: str
    bgra: np.ndarray  # (h, w, 4) uint8
    neck: Pixel  # shoulders' midpoint
    left_ankle: Pixel
    right_ankle: Pixel
    view: str = "front"  # "front" | "side" | "back" (video_people.py) | "sitting" (seated())
    facing: int = 0  # side views: +1 faces image-right, -1 image-left

    @property
    def ankle(self) -> Pixel:
        return ((self.left_ankle[0] + self.right_ankle[0]) / 2.0, (self.left_ankle[1] + self.right_ankle[1]) / 2.0)

    def mirrored(self, name: str) -> "CutOut":
        """Left-right flip: the person's left ankle becomes the right one."""
        w = self.bgra.shape[1]
        flip = lambda p: (w - 1.0 - p[0], p[1])
        return CutOut(name, np.ascontiguousarray(self.bgra[:, ::-1]), flip(self.neck), flip(self.right_ankle), flip(self.left_ankle),
                      self.view, -self.facing)


# -- building the cache ------------------------------------------------------------------------


def photo_path(cache: Path | None = None) -> Path:
    path = model_store.assets_dir(cache) / PHOTO
    if not path.is_file():
        raise PanotrackError(
            f"scene people come from the sample photo {path}, which is missing; run `panotrack model fetch` to provision it"
        )
    return path


def people_dir(cache: Path | None = None) -> Path:
    return (cache or model_store.cache_dir()) / "people"


# the skeleton's segments that carry a body's pixels: arms, legs, shoulders, hips, flanks
LIMBS = ((5, 7), (7, 9), (6, 8), (8, 10), (11, 13), (13, 15), (12, 14), (14, 16), (5, 6), (11, 12), (5, 11), (6, 12))


def padded_crop(image: np.ndarray, box, pad_fraction: float) -> tuple[np.ndarray, int, int]:
    """The box padded by pad_fraction of its height, clamped to the image -> (crop, a0, b0)."""
    H, W = image.shape[:2]
    u0, v0, u1, v1 = box
    pad = pad_fraction * (v1 - v0)
    a0, b0 = int(max(0, u0 - pad)), int(max(0, v0 - pad))
    a1, b1 = int(min(W, u1 + pad)), int(min(H, v1 + pad))
    return np.ascontiguousarray(image[b0:b1, a0:a1]), a0, b0


def largest_component(fg: np.ndarray) -> np.ndarray:
    """A 0/1 mask -> its largest 8-connected component (the mask itself when it has at most one)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(fg)
    if n > 1:
        return (labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)
    return fg


def cut_person(photo: np.ndarray, keypoints: np.ndarray, box) -> tuple[np.ndarray, tuple[int, int]]:
    """grabCut one person -> (BGRA crop, (a0, b0) of the crop in the photo).

    Seeds: outside the box is background; the torso polygon and thin limb lines are sure
    foreground; thick limb lines and the head disc are probable foreground; below each ankle the
    shoe (down to the box's bottom) is probable foreground around a sure core; the rest of the
    box is probable background.
    """
    u0, v0, u1, v1 = box
    crop, a0, b0 = padded_crop(photo, box, 0.08)
    kp = keypoints[:, :2] - (a0, b0)
    seen = keypoints[:, 2] >= MIN_JOINT_SCORE
    shoulder_w = float(np.hypot(*(kp[KP["left_shoulder"]] - kp[KP["right_shoulder"]])))
    mask = np.full(crop.shape[:2], cv2.GC_BGD, np.uint8)
    bx0, by0, bx1, by1 = (int(round(c)) for c in (u0 - a0, v0 - b0, u1 - a0, v1 - b0))
    mask[max(0, by0) : by1, max(0, bx0) : bx1] = cv2.GC_PR_BGD
    pt = lambda i: (int(round(kp[i, 0])), int(round(kp[i, 1])))
    for i, j in LIMBS:
        if seen[i] and seen[j]:
            cv2.line(mask, pt(i), pt(j), cv2.GC_PR_FGD, max(3, int(0.45 * shoulder_w)))
    head = [i for i in range(5) if seen[i]]
    if head:
        c = kp[head].mean(axis=0)
        cv2.circle(mask, (int(c[0]), int(c[1])), max(3, int(0.4 * shoulder_w)), cv2.GC_PR_FGD, -1)
    torso = [KP[n] for n in ("left_shoulder", "right_shoulder", "right_hip", "left_hip")]
    if seen[torso].all():
        cv2.fillConvexPoly(mask, np.round(kp[torso]).astype(np.int32), cv2.GC_FGD)
    for i, j in LIMBS:
        if seen[i] and seen[j]:
            cv2.line(mask, pt(i), pt(j), cv2.GC_FGD, max(2, int(0.08 * shoulder_w)))
    # nothing far from the skeleton is the person (a bus wheel, a bollard, a shadow)
    allowed = np.zeros_like(mask)
    for i, j in LIMBS:
        if seen[i] and seen[j]:
            cv2.line(allowed, pt(i), pt(j), 1, max(5, int(0.95 * shoulder_w)))
    if head:
        cv2.circle(allowed, (int(c[0]), int(c[1] - 0.15 * shoulder_w)), max(5, int(0.7 * shoulder_w)), 1, -1)
    for i in (KP["left_ankle"], KP["right_ankle"]):
        if seen[i]:
            cv2.circle(allowed, pt(i), max(5, int(0.45 * shoulder_w)), 1, -1)
    # The feet: the ankle keypoint is the joint, the shoe reaches down to the sole at the
    # model's box bottom and forward or sideways. Without these seeds grabCut gave shoes the
    # pavement's colour, the people had no feet, and the pose model then put their ankles
    # ~4 % of their height too high on every rendered person (a range bias of 5-8 %).
    for i in (KP["left_ankle"], KP["right_ankle"]):
        if seen[i]:
            ax, ay = kp[i]
            sole = max(ay + 0.1 * shoulder_w, by1 - 1)
            foot_w = max(3, int(0.7 * shoulder_w))
            cv2.rectangle(allowed, (int(ax - foot_w), int(ay)), (int(ax + foot_w), int(sole + 2)), 1, -1)
            centre = (int(round(ax)), int(round((ay + sole) / 2)))
            half_h = max(2, int((sole - ay) / 2))
            cv2.ellipse(mask, centre, (max(2, int(0.3 * shoulder_w)), half_h), 0, 0, 360, cv2.GC_PR_FGD, -1)
            # a sure core: a light shoe on light pavement is otherwise handed to the background
            cv2.ellipse(mask, centre, (max(1, int(0.12 * shoulder_w)), max(1, int(0.75 * half_h))), 0, 0, 360, cv2.GC_FGD, -1)
    if seen[torso].all():
        cv2.fillConvexPoly(allowed, np.round(kp[torso]).astype(np.int32), 1)
        allowed = cv2.dilate(allowed, np.ones((3, 3), np.uint8), iterations=max(1, int(0.2 * shoulder_w)))
    mask[allowed == 0] = cv2.GC_BGD
    # the gap between legs standing apart shows the street: the middle 40% between the knees
    # and between the ankles is background
    lk, rk, la, ra = (kp[KP[n]] for n in ("left_knee", "right_knee", "left_ankle", "right_ankle"))
    if seen[[KP["left_knee"], KP["right_knee"], KP["left_ankle"], KP["right_ankle"]]].all() and min(
        abs(lk[0] - rk[0]), abs(la[0] - ra[0])
    ) > 0.6 * shoulder_w:
        gap = np.array([lk + 0.3 * (rk - lk), rk + 0.3 * (lk - rk), ra + 0.3 * (la - ra), la + 0.3 * (ra - la)])
        cv2.fillConvexPoly(mask, np.round(gap).astype(np.int32), cv2.GC_BGD)
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # grabCut's GMM initialisation draws random numbers: keep it reproducible
    cv2.grabCut(crop, mask, None, bgd, fgd, 6, cv2.GC_INIT_WITH_MASK)
    fg = np.isin(mask, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    fg = largest_component(fg)
    # a 1-2 px soft edge: the billboard's outline is not a jagged staircase
    alpha = cv2.GaussianBlur(fg.astype(np.float32), (5, 5), 1.0)
    alpha = np.clip(alpha * 255.0, 0, 255).astype(np.uint8)
    ys, xs = np.nonzero(alpha)
    ya, yb, xa, xb = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    bgra = np.dstack([crop, alpha])[ya:yb, xa:xb]
    return np.ascontiguousarray(bgra), (a0 + int(xa), b0 + int(ya))


def build_cutouts(cache: Path | None = None, model_path=None) -> list[CutOut]:
    """Locate the whole people in the photo with the pose model, cut them out, cache them."""
    from ..config import DetectorConfig
    from ..detection.pose import PoseEstimator

    path = photo_path(cache)
    photo = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if photo is None:
        raise PanotrackError(f"cannot decode the sample photo {path}; run `panotrack model fetch --force`")
    H, W = photo.shape[:2]
    # the reference backend: the cut-outs do not depend on which runtime this machine prefers
    skeletons = PoseEstimator(model_path, DetectorConfig(backend="onnxruntime")).infer([photo], input_size=POSE_INPUT)[0]
    joints = [KP[n] for n in ("left_shoulder", "right_shoulder", "left_ankle", "right_ankle", "left_hip", "right_hip")]
    whole = [
        s
        for s in skeletons
        if s.score >= MIN_PERSON_SCORE
        and (s.keypoints[joints, 2] >= MIN_JOINT_SCORE).all()
        and s.box[0] > 2 and s.box[2] < W - 2 and s.box[1] > 2 and s.box[3] < H - 2
    ]
    if not whole:
        raise PanotrackError(f"the pose model found no whole person in {path}; run `panotrack model fetch --force`")
    whole.sort(key=lambda s: s.box[0])
    out_dir = people_dir(cache)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries, cutouts = [], []
    for k, s in enumerate(whole):
        bgra, (a0, b0) = cut_person(photo, s.keypoints, s.box)
        kp = s.keypoints[:, :2] - (a0, b0)
        neck = tuple(float(c) for c in (kp[KP["left_shoulder"]] + kp[KP["right_shoulder"]]) / 2.0)
        la = tuple(float(c) for c in kp[KP["left_ankle"]])
        ra = tuple(float(c) for c in kp[KP["right_ankle"]])
        name = f"person{k}"
        ok, png = cv2.imencode(".png", bgra)
        atomic_write_bytes(out_dir / f"{name}.png", png.tobytes())
        entries.append({"name": name, "file": f"{name}.png", "neck": neck, "left_ankle": la, "right_ankle": ra,
                        "score": round(float(s.score), 3), "photo_box": [round(float(b), 1) for b in s.box]})
        cutouts.append(CutOut(name, bgra, neck, la, ra))
    atomic_write_json(
        out_dir / "people.json",
        {"version": CACHE_VERSION, "photo": PHOTO, "photo_sha256": model_store.sha256_file(path), "people": entries},
    )
    return cutouts


CACHE_DAMAGE = (OSError, ValueError, KeyError, TypeError)  # what read_cutout_cache raises: rebuild


def read_cutout_cache(meta_path: Path, is_current: Callable[[dict], bool]) -> list[CutOut]:
    """A people.json and its PNGs -> the cut-outs (view "front" and facing 0 where an entry has
    none). Raises one of CACHE_DAMAGE when the file is missing, stale (`is_current(meta)` false),
    damaged or empty: the caller then builds the cut-outs again."""
    meta = json.loads(meta_path.read_text())
    if not is_current(meta):
        raise ValueError("stale")
    out = []
    for e in meta["people"]:
        bgra = cv2.imread(str(meta_path.parent / e["file"]), cv2.IMREAD_UNCHANGED)
        if bgra is None or bgra.ndim != 3 or bgra.shape[2] != 4:
            raise ValueError("bad png")
        out.append(CutOut(e["name"], bgra, tuple(e["neck"]), tuple(e["left_ankle"]), tuple(e["right_ankle"]),
                          view=e.get("view", "front"), facing=int(e.get("facing", 0))))
    if not out:
        raise ValueError("empty")
    return out


def load_cutouts(cache: Path | None = None, model_path=None) -> list[CutOut]:
    """The cached base cut-outs, built on first use (needs the pose model once)."""
    photo = photo_path(cache)
    try:
        return read_cutout_cache(people_dir(cache) / "people.json", lambda meta: meta.get("version") == CACHE_VERSION
                                 and meta.get("photo_sha256") == model_store.sha256_file(photo))
    except CACHE_DAMAGE:
        return build_cutouts(cache, model_path)


# -- appearance variants -----------------------------------------------------------------------


def clothing_labels(c: CutOut, k: int = 3) -> np.ndarray:
    """(h, w) int label map of colour clusters of the body below the neck (-1 elsewhere).

    k-means in Lab on the opaque pixels, seeded deterministically; the labels are median
    filtered so a recoloured garment has no speckles.
    """
    alpha = c.bgra[..., 3]
    rows = np.arange(alpha.shape[0])[:, None]
    body = (alpha > 128) & (rows > c.neck[1] + 0.03 * (c.ankle[1] - c.neck[1]))
    lab = cv2.cvtColor(np.ascontiguousarray(c.bgra[..., :3]), cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32)
    # lightness weighs little: a garment's lit and shaded folds belong together
    pts = lab[body.ravel()] * np.float32([0.35, 1.0, 1.0])
    cv2.setRNGSeed(1)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.5)
    _, lab_idx, _ = cv2.kmeans(pts, k, None, crit, 3, cv2.KMEANS_PP_CENTERS)
    labels = np.full(alpha.shape, 255, np.uint8)
    labels[body] = lab_idx.ravel().astype(np.uint8)
    labels = cv2.medianBlur(labels, 5)
    out = labels.astype(int)
    out[(out == 255) | ~body] = -1
    return out


def garment(labels: np.ndarray, c: CutOut, where: str) -> np.ndarray:
    """Mask of the biggest colour cluster in the upper ("coat") or lower ("legs") body half."""
    rows = np.arange(labels.shape[0])[:, None]
    mid = c.neck[1] + 0.5 * (c.ankle[1] - c.neck[1])
    region = (rows < mid) if where == "coat" else (rows >= mid)
    sel = labels[np.broadcast_to(region, labels.shape) & (labels >= 0)]
    if sel.size == 0:
        return np.zeros(labels.shape, bool)
    return labels == int(np.bincount(sel).argmax())


def recolour(c: CutOut, name: str, coat_hue: int | None, legs_hue: int | None, value_gain: float = 1.0) -> CutOut:
    """Tint the clothing: the coat's and the trousers' colour clusters get a new hue.

    The tint sets the hue (OpenCV 0-179), raises the saturation (a beige or black coat becomes
    clearly coloured) and scales the brightness (dark cloth would stay dark whatever its hue);
    the cloth's own shading (its V channel) is kept, so the texture stays real.
    """
    labels = clothing_labels(c)
    hsv = cv2.cvtColor(np.ascontiguousarray(c.bgra[..., :3]), cv2.COLOR_BGR2HSV).astype(np.float32)
    coat = garment(labels, c, "coat")
    legs = garment(labels, c, "legs") & ~coat
    for hue, m in ((coat_hue, coat), (legs_hue, legs)):
        if hue is None or not m.any():
            continue
        hsv[..., 0][m] = hue
        hsv[..., 1][m] = np.clip(np.maximum(hsv[..., 1][m], 80.0) * 1.5, 0, 230)
        hsv[..., 2][m] = np.clip(hsv[..., 2][m] * value_gain + (30.0 if value_gain > 1 else 0.0), 0, 255)
    tinted = cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2BGR)
    changed = (coat if coat_hue is not None else False) | (legs if legs_hue is not None else False)
    out = np.where(np.asarray(changed)[..., None], tinted, c.bgra[..., :3])  # the rest keeps its exact pixels
    return replace(c, name=name, bgra=np.dstack([out, c.bgra[..., 3]]))


def appearance_variants(base: list[CutOut]) -> list[CutOut]:
    """N_VARIANTS distinct-looking people: the originals, then mirrored and recoloured copies."""
    a, b = base[0], base[1 % len(base)]
    variants = [
        a,
        b,
        recolour(a.mirrored("v2"), "v2", coat_hue=0, legs_hue=None),  # red coat (OpenCV hue 0-179)
        recolour(b.mirrored("v3"), "v3", coat_hue=60, legs_hue=20, value_gain=1.6),  # green coat, brown trousers
        recolour(a, "v4", coat_hue=105, legs_hue=0, value_gain=0.8),  # blue coat, dark red trousers
    ]
    variants[0] = replace(a, name="v0")
    variants[1] = replace(b, name="v1")
    return variants[:N_VARIANTS]


def scene_people(cache: Path | None = None, model_path=None) -> list[CutOut]:
    """What the renderer uses: appearance index i -> scene_people()[i % N_VARIANTS]."""
    return appearance_variants(load_cutouts(cache, model_path))


# -- seated people -----------------------------------------------------------------------------

# Where the hips and knees are along a standing front view's neck-to-ankle length: the stature
# fractions of script.py (neck 0.82, hips 0.53) and of the observation simulator (knees 0.285),
# the ankle at ~0.057 (0.10 m of 1.75 m): hips (0.82 - 0.53) / (0.82 - 0.057) = 0.38 of the
# way down, knees (0.82 - 0.285) / 0.763 = 0.70.
HIP_AT, KNEE_AT = 0.38, 0.70
THIGH_KEEP = 0.1  # a seated person's thighs point at the camera: foreshortened to a tenth
SEATED_VERSION = 2  # bump when seated people are drawn differently (2: a seat under them, background.py)


def seated(c: CutOut, name: str | None = None) -> CutOut:
    """A front view made to sit: the thighs' rows (hips to knees) squeezed to THIGH_KEEP of their
    height, so the knees come up under the hips and the shins hang below them to the ankles.

    Rows above the hips and below the knees keep their exact pixels; the neck stays where it
    was and the ankles move up by the rows removed. Rendered with the seated neck height
    (script.PersonScript.neck_height) the body keeps within ~3 % of its standing scale:
    neck-to-ankle 1 - (1 - THIGH_KEEP)(KNEE_AT - HIP_AT) = 0.71 of the standing length, against
    (1.0375 - 0.10) / (1.435 - 0.10) = 0.70 for a 1.75 m person.
    """
    bN, bA = c.neck[1], c.ankle[1]
    hip = int(round(bN + HIP_AT * (bA - bN)))
    knee = int(round(bN + KNEE_AT * (bA - bN)))
    if knee - hip < 2:  # a cut-out a few pixels tall: nothing to squeeze
        return replace(c, name=name or f"{c.name}_seated", view="sitting", facing=0)
    thigh = c.bgra[hip:knee]
    keep = max(1, int(round(THIGH_KEEP * (knee - hip))))
    squeezed = cv2.resize(thigh, (thigh.shape[1], keep), interpolation=cv2.INTER_AREA)
    bgra = np.ascontiguousarray(np.concatenate([c.bgra[:hip], squeezed, c.bgra[knee:]], axis=0))
    up = (knee - hip) - keep
    lift = lambda p: (p[0], p[1] - up)
    return CutOut(name or f"{c.name}_seated", bgra, c.neck, lift(c.left_ankle), lift(c.right_ankle), "sitting", 0)


# -- every look the renderer draws -------------------------------------------------------------


@dataclass(frozen=True)
class Looks:
    """The cut-outs by how a person is drawn (any item type: CutOut, render.PreparedCutOut).

    pick(appearance, view, facing, posture): sitting -> sitting[a % n]; side -> side[a % n],
    facing image-right (+1) or its mirror (-1, side_left); back -> back[a % n]; else
    front[a % N_VARIANTS] - the front views exactly as before views existed.
    """

    front: tuple
    side: tuple = ()  # facing image-right
    side_left: tuple = ()  # the same, mirrored
    back: tuple = ()
    sitting: tuple = ()

    def pick(self, appearance: int, view: str = "front", facing: int = 0, posture: str = "standing"):
        if posture == "sitting" and self.sitting:
            table = self.sitting
        elif view == "side" and self.side:
            table = self.side_left if facing < 0 else self.side
        elif view == "back" and self.back:
            table = self.back
        else:
            table = self.front
        return table[appearance % len(table)]

    def map(self, f) -> "Looks":
        return Looks(*(tuple(f(x) for x in getattr(self, k)) for k in ("front", "side", "side_left", "back", "sitting")))


def looks_of(front: list[CutOut], others: list[CutOut] = ()) -> Looks:
    """Looks from front cut-outs (sitting: their seated versions) and video_people's side/back ones."""
    side = tuple(c for c in others if c.view == "side")
    side = tuple(c if c.facing >= 0 else c.mirrored(c.name) for c in side)
    return Looks(
        front=tuple(front),
        side=side,
        side_left=tuple(c.mirrored(f"{c.name}_left") for c in side),
        back=tuple(c for c in others if c.view == "back"),
        sitting=tuple(seated(c) for c in front),
    )


def scene_looks(cache: Path | None = None, model_path=None, views: bool = True) -> Looks:
    """Every look: the photo's front variants, and with `views` the video's side/back people."""
    others: list[CutOut] = []
    if views:
        from .video_people import load_video_cutouts

        others = load_video_cutouts(cache, model_path)
    return looks_of(scene_people(cache, model_path), others)
