"""Multi-person 2D pose estimation with a YOLO pose model in ONNX (onnxruntime or OpenVINO).

Contract of `PoseEstimator.infer(images, input_size)`:
  every image (H_i x W_i x 3 BGR uint8) is letterboxed into input_size = (w, h), both multiples
  of 32: scaled by r_i = min(w / W_i, h / H_i), centred, padded with grey 114. All images go to the
  model in ONE inference (a batch [N, 3, h, w], RGB, /255; backends.py turns the uint8 BGR batch
  into that). The output [N, 56, A] holds per
  anchor (cx, cy, bw, bh, score, 17 x (x, y, s)) in input pixels; anchors with score >= the
  threshold survive non-maximum suppression and are mapped back into each image's own pixels:
      u = (x - pad_x) / r_i,   v = (y - pad_y) / r_i.
  Returns one list of Skeleton per image, best score first.

An estimator keeps its input buffers between calls (same batch shape -> no new allocation), so
one instance serves one thread at a time. The runtime is `config.backend` x `config.precision`
(backends.py; "auto" is resolved by backend_choice.py): a backend that cannot run here is an error
when asked for by name, and under "auto" a fallback to onnxruntime said in one line.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..config import DetectorConfig
from ..errors import InputError, ModelError
from ..types import Skeleton
from . import backend_choice, model_store
from .backends import BackendUnavailable, InferenceBackend, open_backend

LETTERBOX_FILL = 114  # the grey the YOLO models were trained with
NUM_KEYPOINTS = 17
STRIDE = 32  # the model's coarsest stride: input sides must be multiples of it


def available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Letterbox:
    """How one image sits in the model input: input = image * scale + (pad_x, pad_y)."""

    scale: float
    pad_x: int
    pad_y: int
    width: int  # the image's own size
    height: int


def letterbox_geometry(width: int, height: int, input_size: tuple[int, int]) -> tuple[Letterbox, int, int]:
    """-> (geometry, resized width, resized height) for an image of width x height."""
    in_w, in_h = input_size
    r = min(in_w / width, in_h / height)
    nw = max(1, min(in_w, int(round(width * r))))
    nh = max(1, min(in_h, int(round(height * r))))
    return Letterbox(r, (in_w - nw) // 2, (in_h - nh) // 2, width, height), nw, nh


def check_input_size(input_size) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in input_size)
    except (TypeError, ValueError):
        raise InputError(f"model input size {input_size!r} must be two integers (w, h)") from None
    if w <= 0 or h <= 0 or w % STRIDE or h % STRIDE:
        raise InputError(f"model input size {w}x{h} must be positive multiples of {STRIDE}")
    return w, h


def check_image(image, what: str = "image") -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        shape = getattr(image, "shape", None)
        raise InputError(f"{what} must be an H x W x 3 uint8 BGR array, got shape {shape}")
    if image.shape[0] < 2 or image.shape[1] < 2:
        raise InputError(f"{what} is {image.shape[1]}x{image.shape[0]} px; too small to detect anyone")


class PoseEstimator:
    """YOLO pose model on one inference backend (backends.py)."""

    def __init__(self, model_path: str | os.PathLike | None = None, config: DetectorConfig = DetectorConfig(),
                 check_frames: "backend_choice.CheckFrames | None" = None):
        info = model_store.check_model(model_path)
        self.model_path: Path = info.path
        self.config = config
        self.threads = config.threads or available_cores()
        name, precision = backend_choice.resolve(config.backend, config.precision, info.path, config.threads, check_frames)
        try:
            self.backend: InferenceBackend = open_backend(name, precision, info.path, self.threads, config.thread_spinning)
        except BackendUnavailable as exc:
            if config.backend != "auto" or name == "onnxruntime" or config.precision == "int8":
                raise
            backend_choice.say_once(f"backend auto: {exc}; using onnxruntime")
            self.backend = open_backend("onnxruntime", "fp32", info.path, self.threads, config.thread_spinning)
        self.input_name = info.input_name
        # Per batch shape (N, w, h): uint8 letterbox canvases [N, h, w, 3] (the backend's input) and
        # where each slot's image last sat. ROI alternates two shapes per frame.
        self._buffers_by_shape: dict[tuple[int, int, int], tuple[np.ndarray, list]] = {}

    def describe(self) -> dict:
        """What runs the model: {"backend", "precision", "device", "threads"}."""
        b = self.backend
        return {"backend": b.name, "precision": b.precision, "device": b.device, "threads": self.threads}

    # -- pre-processing ------------------------------------------------------------------------
    MAX_BUFFER_SHAPES = 8

    def _buffers(self, n: int, in_w: int, in_h: int) -> tuple[np.ndarray, list]:
        key = (n, in_w, in_h)
        bufs = self._buffers_by_shape.get(key)
        if bufs is None:
            if len(self._buffers_by_shape) >= self.MAX_BUFFER_SHAPES:
                self._buffers_by_shape.pop(next(iter(self._buffers_by_shape)))
            bufs = (np.full((n, in_h, in_w, 3), LETTERBOX_FILL, dtype=np.uint8), [None] * n)
            self._buffers_by_shape[key] = bufs
        return bufs

    def preprocess(self, images: list[np.ndarray], input_size: tuple[int, int]) -> tuple[np.ndarray, list[Letterbox]]:
        """Letterbox every image into one uint8 [N, h, w, 3] BGR batch (a reused buffer: the next
        call with the same batch shape overwrites it)."""
        canvas, pads = self._buffers(len(images), *input_size)
        return canvas, letterbox_into(canvas, pads, images, input_size)

    def letterbox(self, images: list[np.ndarray], input_size: tuple[int, int]) -> "LetterboxedBatch":
        """The same batch as `preprocess`, in a new array of its own: safe to build on another
        thread ahead of `infer_letterboxed` (the pipelined frame loop's reader thread does)."""
        input_size = check_input_size(input_size)
        for k, img in enumerate(images):
            check_image(img, f"image {k}")
        in_w, in_h = input_size
        canvas = np.empty((len(images), in_h, in_w, 3), dtype=np.uint8)
        return LetterboxedBatch(canvas, letterbox_into(canvas, [None] * len(images), images, input_size), input_size)

    # -- inference -----------------------------------------------------------------------------
    def prepare(self, inputs) -> None:
        """Get the backend ready for these model inputs, [(N, (w, h)), ...], before the first
        frame: OpenVINO compiles each input shape once (0.3-1 s each), which would otherwise stall
        the frame that first uses it. A shape that fails to compile is left to `run` (its error or
        auto's fallback)."""
        prepare = getattr(self.backend, "prepare", None)
        if prepare is None:
            return
        for n, size in inputs:
            w, h = check_input_size(size)
            try:
                prepare((int(n), h, w))
            except BackendUnavailable:
                return

    def run(self, batch: np.ndarray) -> np.ndarray:
        """One inference on a uint8 [N, h, w, 3] BGR batch -> raw output [N, 56, A]."""
        try:
            out = self.backend.run(batch)
        except BackendUnavailable as exc:  # OpenVINO compiles each new input shape on first use
            if self.config.backend != "auto" or self.backend.name == "onnxruntime":
                raise
            backend_choice.say_once(f"backend auto: {exc}; using onnxruntime")
            self.backend = open_backend("onnxruntime", "fp32", self.model_path, self.threads, self.config.thread_spinning)
            out = self.backend.run(batch)
        if out.ndim != 3 or out.shape[0] != batch.shape[0] or out.shape[1] != model_store.POSE_CHANNELS:
            raise ModelError(
                f"pose model {self.model_path} returned shape {list(out.shape)}; expected "
                f"[{batch.shape[0]}, {model_store.POSE_CHANNELS}, anchors]"
            )
        return out

    # -- post-processing -----------------------------------------------------------------------
    def decode(self, output: np.ndarray, letterboxes: list[Letterbox], source: str | list[str] = "full") -> list[list[Skeleton]]:
        """Raw [N, 56, A] output -> skeletons in each image's own pixels (`decode_output`)."""
        return decode_output(output, letterboxes, self.config.score_threshold, self.config.nms_iou, source)

    # -- all three -----------------------------------------------------------------------------
    def infer(
        self,
        images: list[np.ndarray],
        input_size: tuple[int, int] = (640, 320),
        timing: dict[str, float] | None = None,
        source: str | list[str] = "full",
    ) -> list[list[Skeleton]]:
        """Letterbox, one batched inference, decode. `timing` (if given) accumulates ms per stage."""
        if not images:
            return []
        input_size = check_input_size(input_size)
        for k, img in enumerate(images):
            check_image(img, f"image {k}")
        t0 = time.perf_counter()
        batch, letterboxes = self.preprocess(images, input_size)
        return self._infer_batch(batch, letterboxes, timing, source, t0)

    def infer_letterboxed(self, prepared: "LetterboxedBatch", timing: dict[str, float] | None = None,
                          source: str | list[str] = "full") -> list[list[Skeleton]]:
        """`infer` on a batch `letterbox` built earlier: the same skeletons as `infer` on its images."""
        return self._infer_batch(prepared.batch, prepared.letterboxes, timing, source, time.perf_counter())

    def _infer_batch(self, batch: np.ndarray, letterboxes: list[Letterbox], timing, source, t0: float) -> list[list[Skeleton]]:
        t1 = time.perf_counter()
        out = self.run(batch)
        t2 = time.perf_counter()
        skeletons = self.decode(out, letterboxes, source)
        t3 = time.perf_counter()
        if timing is not None:
            for key, dt in (("preprocess", t1 - t0), ("inference", t2 - t1), ("postprocess", t3 - t2)):
                timing[key] = timing.get(key, 0.0) + dt * 1000.0
        return skeletons


@dataclass
class LetterboxedBatch:
    """A model input letterboxed ahead of inference (`PoseEstimator.letterbox`): the uint8
    [N, h, w, 3] BGR batch, each image's geometry, and the input size (w, h)."""

    batch: np.ndarray
    letterboxes: list[Letterbox]
    input_size: tuple[int, int]


def letterbox_into(canvas: np.ndarray, pads: list, images: list[np.ndarray], input_size: tuple[int, int]) -> list[Letterbox]:
    """Letterbox image i into canvas[i] (module docstring); pads[i] is where image i last sat in
    that canvas (None: unknown), so the grey border is repainted only when the placement moves."""
    boxes: list[Letterbox] = []
    for i, img in enumerate(images):
        lb, nw, nh = letterbox_geometry(img.shape[1], img.shape[0], input_size)
        placement = (lb.pad_x, lb.pad_y, nw, nh)
        if pads[i] != placement:
            canvas[i].fill(LETTERBOX_FILL)
            pads[i] = placement
        dst = canvas[i, lb.pad_y : lb.pad_y + nh, lb.pad_x : lb.pad_x + nw]
        if (nw, nh) == (img.shape[1], img.shape[0]):
            dst[...] = img
        elif dst.flags["C_CONTIGUOUS"]:
            cv2.resize(img, (nw, nh), dst=dst, interpolation=cv2.INTER_LINEAR)  # straight into the canvas
        else:
            dst[...] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
        boxes.append(lb)
    return boxes


def decode_output(output: np.ndarray, letterboxes: list[Letterbox], score_threshold: float, nms_iou: float,
                  source: str | list[str] = "full") -> list[list[Skeleton]]:
    """Raw [N, 56, A] output -> per image its skeletons, best score first, in the image's own
    pixels: anchors with score >= score_threshold, non-maximum suppression at nms_iou
    (cv2.dnn.NMSBoxes on the (x, y, w, h) boxes, float32 as the model gave them), then
    u = (x - pad_x) / r, v = (y - pad_y) / r for the joints (not clipped: one just past a crop's
    border is where the model puts it; the strategies wrap u and clamp v in the frame) and for the
    box corners (clipped into the image). Each image's survivors are mapped in one array step."""
    results: list[list[Skeleton]] = []
    for i, lb in enumerate(letterboxes):
        src = source if isinstance(source, str) else source[i]
        keep = np.flatnonzero(output[i, 4] >= score_threshold)
        if keep.size == 0:
            results.append([])
            continue
        cand = output[i][:, keep]  # [56, k]
        xywh = cand[:4].T.copy()  # [k, 4] (cx, cy, bw, bh) -> (x, y, bw, bh)
        xywh[:, :2] -= xywh[:, 2:] / 2
        sel = np.asarray(cv2.dnn.NMSBoxes(xywh, cand[4], score_threshold, nms_iou), dtype=int).reshape(-1)
        if sel.size == 0:
            results.append([])
            continue
        sel = sel[np.argsort(-cand[4, sel])]
        inv = 1.0 / lb.scale
        kp = cand[5:, sel].reshape(NUM_KEYPOINTS, 3, sel.size).transpose(2, 0, 1).astype(np.float64)  # [m, 17, 3]
        kp[..., 0] = (kp[..., 0] - lb.pad_x) * inv
        kp[..., 1] = (kp[..., 1] - lb.pad_y) * inv
        b = xywh[sel].astype(np.float64)
        corners = np.concatenate([b[:, :2], b[:, :2] + b[:, 2:]], axis=1)  # (x, y, x + w, y + h)
        corners -= (lb.pad_x, lb.pad_y, lb.pad_x, lb.pad_y)
        corners *= inv
        np.clip(corners, 0.0, (lb.width, lb.height, lb.width, lb.height), out=corners)
        results.append([Skeleton(keypoints=k, box=tuple(box), score=score, source=src)
                        for k, box, score in zip(kp, corners.tolist(), cand[4, sel].tolist())])
    return results
