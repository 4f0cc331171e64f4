"""Side- and back-view people for the scenes, cut out of OpenCV's sample video vtest.avi.

Once per cache (like people.py for the front views): the pose model (reference backend
onnxruntime, the 768x576 frame letterboxed into POSE_INPUT, twice its size) runs on every
FRAME_STEP-th frame. A person becomes a candidate when it is

- whole and confident: score >= MIN_PERSON_SCORE, both shoulders, hips and ankles seen
  (>= MIN_JOINT_SCORE), neck-to-ankle length >= MIN_LENGTH_PX, box clear of the frame's border;
- isolated: no other detection's box (score >= 0.3) within ISOLATION_PAD of its own, so the
  cut-out holds one person;
- of a clear view (view_label, from the skeleton alone), and walking the way that view implies
  (walking_agrees: the same person's ankles FRAME_STEP frames before and after, matched by
  nearest neck, move across the image for a side view, up it for a back view). People face
  the way they walk, so the two must agree; where they do not the candidate is dropped.

Its mask (foreground_mask) is seeded by the static camera's median background: pixels that
differ from the background inside the person's box and near the skeleton are the person
(grabCut settles the uncertain rim). Per view the N_PER_VIEW best candidates (score x size) are
kept, one per person: a candidate within SAME_WALKER_FRAMES frames and one box height of a kept
one, or whose clothing colours (mean Lab of upper and lower body) are within SAME_PERSON_LAB of
a kept one's, is taken for the same person and skipped. The
cut-outs (RGBA PNG) and their joints, view and facing go to <cache>/people/video/people.json.

Side views are stored facing image-right (facing +1; a left-facing one is mirrored), so the
renderer mirrors by the walking direction alone.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import PanotrackError
from ..io.atomic import atomic_write_bytes, atomic_write_json
from ..types import KP
from . import sample_video
from .people import CACHE_DAMAGE, LIMBS, CutOut, largest_component, padded_crop, people_dir, read_cutout_cache

CACHE_VERSION = 2  # bump when the extraction changes: old caches are rebuilt
POSE_INPUT = (1536, 1152)  # twice the video's 768x576: the people are 60-130 px tall
FRAME_STEP = 5
BACKGROUND_STEP = 8  # frames in the median background: every 8th (100 of 795)
MIN_PERSON_SCORE = 0.75
MIN_JOINT_SCORE = 0.5
MIN_LENGTH_PX = 55.0  # neck-to-ankle, video pixels
ISOLATION_PAD = 0.25  # of the box height, around each box
SIDE_RATIO = 0.10  # |shoulder dx| / neck-ankle length below this: the shoulders are in depth
FRONTAL_RATIO = 0.15  # and above this: seen square-on (front or back); in between: 3/4, unused
FACE_SEEN = 0.5  # nose/eye score: the face is visible
NOSE_AHEAD = 0.05  # side view: the nose this far (x neck-ankle length) ahead of the neck gives the facing
N_PER_VIEW = 3
VIEWS = ("side", "back")
SAME_PERSON_LAB = 12.0
SAME_WALKER_FRAMES = 60  # 6 s: a candidate this close in time and place to a kept one is that person
DIFF_SURE, DIFF_MAYBE = 45.0, 20.0  # |frame - background| (max over B, G, R) of the person's pixels


@dataclass(frozen=True)
class Candidate:
    frame: int
    view: str
    facing: int
    score: float
    keypoints: np.ndarray  # (17, 3) video pixels
    box: tuple[float, float, float, float]


def neck_ankle(kp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    neck = (kp[KP["left_shoulder"], :2] + kp[KP["right_shoulder"], :2]) / 2.0
    ankle = (kp[KP["left_ankle"], :2] + kp[KP["right_ankle"], :2]) / 2.0
    return neck, ankle


def view_label(kp: np.ndarray) -> tuple[str | None, int]:
    """The view of a skeleton -> ("front" | "side" | "back" | None, facing).

    With r = (u_left_shoulder - u_right_shoulder) / (v_ankle - v_neck):
    - side  when |r| < SIDE_RATIO and the nose (score >= FACE_SEEN / 2) is more than NOSE_AHEAD
      of the neck's column; facing = the sign of that offset (+1 image-right);
    - front when r >= FRONTAL_RATIO (the person's left shoulder on the image's right) and the
      face is seen (nose or an eye >= FACE_SEEN);
    - back  when r <= -FRONTAL_RATIO (shoulders in reversed order) and no nose or eye is seen;
    - None otherwise (3/4 views, or the two cues disagree). Facing is 0 unless side.
    """
    neck, ankle = neck_ankle(kp)
    length = ankle[1] - neck[1]
    if not length > 0:
        return None, 0
    r = (kp[KP["left_shoulder"], 0] - kp[KP["right_shoulder"], 0]) / length
    face = float(kp[[KP["nose"], KP["left_eye"], KP["right_eye"]], 2].max())
    if abs(r) < SIDE_RATIO:
        nose = kp[KP["nose"]]
        ahead = (nose[0] - neck[0]) / length
        if nose[2] >= FACE_SEEN / 2 and abs(ahead) > NOSE_AHEAD:
            return "side", int(np.sign(ahead))
        return None, 0
    if r >= FRONTAL_RATIO and face >= FACE_SEEN:
        return "front", 0
    if r <= -FRONTAL_RATIO and face < FACE_SEEN:
        return "back", 0
    return None, 0


def walking_agrees(view: str, facing: int, before: np.ndarray | None, after: np.ndarray | None) -> bool:
    """Does the ankle motion from `before` to `after` (video pixels, (u, v)) fit the view?

    side: |du| > 2 |dv| (across the image; depth motion is foreshortened about 2x by the
    camera's tilt) in the facing's direction; back: dv < 0 and |dv| > |du| (away, up the
    image); front: dv > 0 and |dv| > |du|. At least 3 px of motion, or False."""
    if before is None or after is None:
        return False
    du, dv = (after - before).tolist()
    if np.hypot(du, dv) < 3.0:
        return False
    if view == "side":
        return abs(du) > 2.0 * abs(dv) and np.sign(du) == facing
    if view == "back":
        return dv < 0 and abs(dv) > abs(du)
    if view == "front":
        return dv > 0 and abs(dv) > abs(du)
    return False


def median_background(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of the frames: the static camera's empty square (people keep moving)."""
    return np.median(np.stack(frames), axis=0).astype(np.uint8)


def foreground_mask(frame: np.ndarray, background: np.ndarray, box, keypoints: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
    """One person's BGRA crop from the frame and the median background -> (crop, (a0, b0)).

    Seeds for grabCut, in a crop of the box padded by 10 % of its height: outside the box and
    far from the skeleton is background; pixels differing from the background by more than
    DIFF_SURE within the skeleton's band are the person, by more than DIFF_MAYBE probably the
    person; the rest of the box probably background. The largest component is kept, its holes
    filled, its edge softened by 1 px.
    """
    u0, v0, u1, v1 = box
    crop, a0, b0 = padded_crop(frame, box, 0.1)
    bg = background[b0 : b0 + crop.shape[0], a0 : a0 + crop.shape[1]]
    diff = np.abs(cv2.GaussianBlur(crop, (3, 3), 0).astype(np.int16) - cv2.GaussianBlur(bg, (3, 3), 0).astype(np.int16)).max(axis=2)
    kp = keypoints[:, :2] - (a0, b0)
    seen = keypoints[:, 2] >= MIN_JOINT_SCORE
    neck, ankle = neck_ankle(keypoints)
    length = float(ankle[1] - neck[1])
    band = np.zeros(crop.shape[:2], np.uint8)
    pt = lambda i: (int(round(kp[i, 0])), int(round(kp[i, 1])))
    for i, j in LIMBS:
        if seen[i] and seen[j]:
            cv2.line(band, pt(i), pt(j), 1, max(3, int(0.22 * length)))
    head = [i for i in range(5) if keypoints[i, 2] >= 0.3] or [KP["left_shoulder"], KP["right_shoulder"]]
    c = kp[head].mean(axis=0)
    cv2.circle(band, (int(c[0]), int(c[1] - 0.08 * length)), max(3, int(0.2 * length)), 1, -1)
    for i in (KP["left_ankle"], KP["right_ankle"]):  # the shoes reach down to the box's bottom
        cv2.ellipse(band, pt(i), (max(3, int(0.15 * length)), max(3, int(v1 - b0 - kp[i, 1] + 2))), 0, 0, 360, 1, -1)
    mask = np.full(crop.shape[:2], cv2.GC_BGD, np.uint8)
    bx0, by0, bx1, by1 = (int(round(v)) for v in (u0 - a0, v0 - b0, u1 - a0, v1 - b0))
    mask[max(0, by0 - 2) : by1 + 2, max(0, bx0 - 2) : bx1 + 2] = cv2.GC_PR_BGD
    mask[(diff > DIFF_MAYBE) & (band > 0)] = cv2.GC_PR_FGD
    mask[(diff > DIFF_SURE) & (band > 0)] = cv2.GC_FGD
    mask[band == 0] = cv2.GC_BGD
    if not (mask == cv2.GC_FGD).any():
        raise PanotrackError("no pixel of the person differs from the background")
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # grabCut's GMM initialisation draws random numbers: keep it reproducible
    try:
        cv2.grabCut(crop, mask, None, bgd, fgd, 4, cv2.GC_INIT_WITH_MASK)
    except cv2.error:
        pass  # a uniform crop leaves grabCut nothing to model: the seeds alone decide
    fg = np.isin(mask, (cv2.GC_FGD, cv2.GC_PR_FGD)).astype(np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))  # symmetric: no shift
    fg = largest_component(fg)
    fg = fill_holes(fg, diff)
    alpha = np.clip(cv2.GaussianBlur(fg.astype(np.float32), (3, 3), 0.7) * 255.0, 0, 255).astype(np.uint8)
    ys, xs = np.nonzero(alpha)
    if ys.size == 0:
        raise PanotrackError("the person's mask came out empty")
    ya, yb, xa, xb = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    return np.ascontiguousarray(np.dstack([crop, alpha])[ya:yb, xa:xb]), (a0 + int(xa), b0 + int(ya))


def fill_holes(fg: np.ndarray, diff: np.ndarray) -> np.ndarray:
    """Fill the mask's holes (background regions not connected to the crop's border) that differ
    from the background (median diff >= DIFF_MAYBE): a dark coat's folds are the person, the
    pavement seen between the legs stays out."""
    h, w = fg.shape
    flood = np.zeros((h + 2, w + 2), np.uint8)
    flood[1:-1, 1:-1] = fg
    cv2.floodFill(flood, None, (0, 0), 2)
    holes = (flood[1:-1, 1:-1] == 0).astype(np.uint8)
    n, labels = cv2.connectedComponents(holes)
    out = fg.copy()
    for k in range(1, n):
        region = labels == k
        if float(np.median(diff[region])) >= DIFF_MAYBE:
            out[region] = 1
    return out


def clothing_lab(bgra: np.ndarray, neck_b: float, ankle_b: float) -> np.ndarray:
    """(6,) mean Lab of the opaque upper body (neck to halfway) and lower body (halfway to ankle)."""
    lab = cv2.cvtColor(np.ascontiguousarray(bgra[..., :3]), cv2.COLOR_BGR2LAB).astype(np.float32)
    rows = np.arange(bgra.shape[0])[:, None]
    mid = (neck_b + ankle_b) / 2
    out = []
    for sel in ((rows >= neck_b) & (rows < mid), (rows >= mid) & (rows < ankle_b)):
        m = (bgra[..., 3] > 128) & sel
        out.append(lab[m].mean(axis=0) if m.any() else np.zeros(3, np.float32))
    return np.concatenate(out)


# -- building the cache ------------------------------------------------------------------------


def video_people_dir(cache: Path | None = None) -> Path:
    return people_dir(cache) / "video"


def read_frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    try:
        while True:
            ok, f = cap.read()
            if not ok:
                break
            frames.append(f)
    finally:
        cap.release()
    if not frames:
        raise PanotrackError(f"OpenCV cannot decode {path}; run `panotrack model fetch` to provision it again")
    return frames


def _isolated(s, others, pad_frac: float) -> bool:
    u0, v0, u1, v1 = s.box
    pad = pad_frac * (v1 - v0)
    for o in others:
        if o is s or o.score < 0.3:
            continue
        p0, q0, p1, q1 = o.box
        if p0 < u1 + pad and p1 > u0 - pad and q0 < v1 + pad and q1 > v0 - pad:
            return False
    return True


def _nearest_ankle(neck: np.ndarray, skeletons, max_px: float) -> np.ndarray | None:
    best, dist = None, max_px
    for s in skeletons:
        if s.keypoints[[5, 6, 15, 16], 2].min() < MIN_JOINT_SCORE:
            continue
        n, a = neck_ankle(s.keypoints)
        d = float(np.hypot(*(n - neck)))
        if d < dist:
            best, dist = a, d
    return best


def find_candidates(frames: list[np.ndarray], estimator, at: list[int] | None = None) -> list[Candidate]:
    """Whole, isolated, confident people of a clear view walking that way (module docstring),
    in the frames `at` (default every FRAME_STEP-th); their neighbours +-FRAME_STEP are looked at
    for the walking direction."""
    H, W = frames[0].shape[:2]
    idx = list(range(0, len(frames), FRAME_STEP)) if at is None else sorted(at)
    looked = sorted({j for i in idx for j in (i - FRAME_STEP, i, i + FRAME_STEP) if 0 <= j < len(frames)})
    found = {i: estimator.infer([frames[i]], input_size=POSE_INPUT)[0] for i in looked}
    joints = [KP[n] for n in ("left_shoulder", "right_shoulder", "left_hip", "right_hip", "left_ankle", "right_ankle")]
    out = []
    for i in idx:
        for s in found[i]:
            kp = s.keypoints
            neck, ankle = neck_ankle(kp)
            length = float(ankle[1] - neck[1])
            u0, v0, u1, v1 = s.box
            if (s.score < MIN_PERSON_SCORE or (kp[joints, 2] < MIN_JOINT_SCORE).any() or length < MIN_LENGTH_PX
                    or u0 < 3 or v0 < 3 or u1 > W - 3 or v1 > H - 3 or not _isolated(s, found[i], ISOLATION_PAD)):
                continue
            view, facing = view_label(kp)
            if view not in VIEWS:
                continue
            step = 0.5 * length  # a walker moves ~0.1-0.2 body lengths in FRAME_STEP frames
            before = _nearest_ankle(neck, found.get(i - FRAME_STEP, []), step)
            after = _nearest_ankle(neck, found.get(i + FRAME_STEP, []), step)
            if not walking_agrees(view, facing, before, after):
                continue
            out.append(Candidate(i, view, facing, float(s.score), kp.copy(), tuple(float(b) for b in s.box)))
    return out


def build_video_cutouts(cache: Path | None = None, model_path=None) -> list[CutOut]:
    """Extract, choose and cache the side- and back-view cut-outs (module docstring)."""
    from ..config import DetectorConfig
    from ..detection.pose import PoseEstimator

    path = sample_video.video_path(cache)
    frames = read_frames(path)
    background = median_background(frames[::BACKGROUND_STEP])
    estimator = PoseEstimator(model_path, DetectorConfig(backend="onnxruntime"))
    cands = find_candidates(frames, estimator)
    out_dir = video_people_dir(cache)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries, cutouts = [], []
    for view in VIEWS:
        mine = sorted((c for c in cands if c.view == view), key=lambda c: (-c.score * _length(c), c.frame))
        kept_lab: list[np.ndarray] = []
        kept: list[Candidate] = []
        for c in mine:
            if len(kept_lab) >= N_PER_VIEW:
                break
            if any(_same_walker(c, k) for k in kept):
                continue
            try:
                bgra, (a0, b0) = foreground_mask(frames[c.frame], background, c.box, c.keypoints)
            except PanotrackError:
                continue
            kp = c.keypoints[:, :2] - (a0, b0)
            neck, _ = neck_ankle(np.column_stack([kp, c.keypoints[:, 2]]))
            la, ra = kp[KP["left_ankle"]], kp[KP["right_ankle"]]
            lab = clothing_lab(bgra, float(neck[1]), float((la[1] + ra[1]) / 2))
            if any(np.linalg.norm(lab - k) < SAME_PERSON_LAB for k in kept_lab):
                continue
            kept_lab.append(lab)
            kept.append(c)
            cut = CutOut(f"{view}{len(kept_lab) - 1}", bgra, tuple(map(float, neck)), tuple(map(float, la)), tuple(map(float, ra)),
                         view=view, facing=c.facing)
            if view == "side" and cut.facing < 0:
                cut = cut.mirrored(cut.name)
            ok, png = cv2.imencode(".png", cut.bgra)
            atomic_write_bytes(out_dir / f"{cut.name}.png", png.tobytes())
            entries.append({"name": cut.name, "file": f"{cut.name}.png", "view": view, "facing": cut.facing,
                            "neck": list(cut.neck), "left_ankle": list(cut.left_ankle), "right_ankle": list(cut.right_ankle),
                            "frame": c.frame, "score": round(c.score, 3), "video_box": [round(b, 1) for b in c.box],
                            "mirrored": bool(view == "side" and c.facing < 0)})
            cutouts.append(cut)
    if not cutouts:  # every kept one is of a VIEWS view
        raise PanotrackError(f"no side- or back-view person found in {path}; run `panotrack model fetch --force`")
    atomic_write_json(out_dir / "people.json", {"version": CACHE_VERSION, "video": sample_video.VIDEO,
                                                "video_sha256": sample_video.VIDEO_SHA256, "license": sample_video.LICENSE,
                                                "people": entries})
    return cutouts


def _same_walker(a: Candidate, b: Candidate) -> bool:
    """Within SAME_WALKER_FRAMES frames and one box height of each other: one person walking."""
    ha = a.box[3] - a.box[1]
    ca = np.array([(a.box[0] + a.box[2]) / 2, (a.box[1] + a.box[3]) / 2])
    cb = np.array([(b.box[0] + b.box[2]) / 2, (b.box[1] + b.box[3]) / 2])
    return abs(a.frame - b.frame) <= SAME_WALKER_FRAMES and float(np.hypot(*(ca - cb))) < ha


def _length(c: Candidate) -> float:
    n, a = neck_ankle(c.keypoints)
    return float(a[1] - n[1])


def load_video_cutouts(cache: Path | None = None, model_path=None) -> list[CutOut]:
    """The cached side/back cut-outs, built on first use (needs the video and the pose model once)."""
    sample_video.video_path(cache)  # a clear error if the video was never provisioned
    try:
        return read_cutout_cache(video_people_dir(cache) / "people.json", lambda meta: meta.get("version") == CACHE_VERSION
                                 and meta.get("video_sha256") == sample_video.VIDEO_SHA256)
    except CACHE_DAMAGE:
        return build_video_cutouts(cache, model_path)
