"""int8 pose model: NNCF post-training quantisation for OpenVINO, done at provisioning time.

`quantise(model_path, frames)` (called by `panotrack model fetch` / `model check`, never at run
time) calibrates on rendered scene panoramas: it runs the real strategies (FULL, TILES, ROI on
the people FULL finds) with onnxruntime fp32, records every letterboxed model input they build
(so the calibration sees exactly the inputs the model sees at run time: the 640x320 frame, the
tiles (800x480 since issue 18), the 576x192 crops) and hands them to `nncf.quantize` (preset MIXED: symmetric
weights, asymmetric activations). The YOLO head's box / keypoint decoding (the Add / Sub / Mul /
Div / DFL nodes and every Sigmoid of `/model.23`) stays in floating point, as Ultralytics' own
int8 OpenVINO export does: quantising the decoded coordinates would cost whole pixels. So does the
head's keypoint branch (`/model.23/cv4*`): quantised, it put the median keypoint 1.2 px off
onnxruntime fp32 on 10 rendered check frames (the bar is 1 px), in float 0.84 px, for ~4 % of
the int8 speed (docs/detection.md, int8).

Storage, beside the model in the cache (key = the first 16 hex digits of the ONNX's sha256):

    <cache>/models/int8/<key>-<token>/model.xml, model.bin   the quantised OpenVINO IR
    <cache>/models/int8/<key>.json                            the manifest (the commit point)

The IR goes into a fresh folder first; the manifest, written atomically last, names that folder
and the sha256 of model.bin. A reader therefore sees the old complete model or the new complete
model, never half of one; a failed run leaves the previous model in place. `find_int8` returns
the IR only when the manifest matches this ONNX and the .bin's hash.
"""
from __future__ import annotations

import contextlib
import json
import logging
import os
import secrets
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError, ModelError, first_line
from ..io.atomic import atomic_write_json
from . import model_store

INT8_VERSION = 2  # 2: the keypoint branch stays in float
MIN_CALIBRATION_FRAMES = 1
HEAD = "/model.23"  # the pose head of YOLO11n-pose as exported by Ultralytics
NNCF_HINT = "int8 needs NNCF: pip install 'panotrack[int8]' (scripts/setup.sh installs it)"


def int8_dir(cache: Path | None = None) -> Path:
    return (cache or model_store.cache_dir()) / "models" / "int8"


def _key(onnx_sha256: str) -> str:
    return onnx_sha256[:16]


def manifest_path(onnx_sha256: str, cache: Path | None = None) -> Path:
    return int8_dir(cache) / f"{_key(onnx_sha256)}.json"


@dataclass(frozen=True)
class Int8Model:
    xml: Path
    manifest: dict

    @property
    def tag(self) -> str:
        """Identifies this quantised model (part of the backend choice's cache key)."""
        return self.manifest["bin_sha256"][:16]


def find_int8(onnx_sha256: str, cache: Path | None = None, verify: bool = True) -> Int8Model | None:
    """The provisioned int8 IR of the ONNX with this sha256, or None (none, stale or damaged)."""
    path = manifest_path(onnx_sha256, cache)
    try:
        doc = json.loads(path.read_text())
        if doc.get("version") != INT8_VERSION or doc.get("onnx_sha256") != onnx_sha256:
            return None
        folder = path.parent / doc["dir"]
        xml, binf = folder / "model.xml", folder / "model.bin"
        if not (xml.is_file() and binf.is_file()):
            return None
        if verify and model_store.file_sha256(binf) != doc["bin_sha256"]:
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return Int8Model(xml, doc)


def check_calibration_frames(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The frames as a list of H x W x 3 uint8 BGR panoramas of one size; InputError otherwise."""
    frames = list(frames)
    if len(frames) < MIN_CALIBRATION_FRAMES:
        raise InputError(f"int8 calibration needs at least {MIN_CALIBRATION_FRAMES} rendered frame(s); got none")
    for k, f in enumerate(frames):
        if not isinstance(f, np.ndarray) or f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3 or f.shape[1] != 2 * f.shape[0]:
            raise InputError(f"int8 calibration frame {k} must be an equirectangular H x 2H x 3 uint8 BGR image, "
                             f"got {getattr(f, 'dtype', type(f).__name__)} {getattr(f, 'shape', None)}")
        if f.shape != frames[0].shape:
            raise InputError(f"int8 calibration frames must share one size: frame {k} is {f.shape[1]}x{f.shape[0]}, "
                             f"frame 0 {frames[0].shape[1]}x{frames[0].shape[0]}")
    return frames


def calibration_inputs(model_path, frames: Sequence[np.ndarray], rois_per_frame: int = 2) -> list[np.ndarray]:
    """Every letterboxed model input [1, h, w, 3] uint8 BGR that FULL, TILES and ROI (on up to
    `rois_per_frame` of the people FULL finds) build for these frames."""
    from ..camera import EquirectCamera
    from ..config import DetectorConfig
    from .pose import PoseEstimator
    from .strategies import body_centre, make_strategy

    frames = check_calibration_frames(frames)
    cfg = DetectorConfig(backend="onnxruntime", precision="fp32")
    est = PoseEstimator(model_path, cfg)
    recorded: list[np.ndarray] = []
    run = est.backend.run

    def recording_run(batch: np.ndarray) -> np.ndarray:
        recorded.extend(batch[i : i + 1].copy() for i in range(batch.shape[0]))
        return run(batch)

    est.backend.run = recording_run  # this estimator is private to the calibration
    H, W = frames[0].shape[:2]
    camera = EquirectCamera(W, H)
    full, tiles, roi = (make_strategy(s, est, cfg) for s in ("full", "tiles", "roi"))
    for f in frames:
        people = full.detect(f, camera).detections
        tiles.detect(f, camera)
        for p in people[:rois_per_frame]:
            roi.reset()
            roi.set_target(body_centre(p, W))
            roi.detect(f, camera)
    return recorded


def import_nncf():
    try:
        import nncf  # noqa: F401  (provisioning only; heavy)
    except ImportError:
        raise ModelError(NNCF_HINT) from None
    return nncf


def quantise(model_path, frames: Sequence[np.ndarray], cache: Path | None = None,
             log: Callable[[str], None] = print, subset_size: int = 300) -> Int8Model:
    """Calibrate on `frames` (rendered panoramas), quantise, store atomically -> the new model."""
    from .backends import import_openvino, model_input

    nncf = import_nncf()
    nncf.set_log_level(logging.ERROR)  # NNCF lists every node it leaves out at INFO
    ov = import_openvino()
    path, _ = model_store.resolve_model_path(model_path)
    model_store.check_model(model_path)
    onnx_sha = model_store.sha256_file(path)
    t0 = time.perf_counter()
    inputs = calibration_inputs(path, frames)
    if not inputs:
        raise InputError("int8 calibration produced no model inputs")
    log(f"int8: calibrating on {len(frames)} rendered frames ({len(inputs)} model inputs: FULL, TILES, ROI)")
    ignored = nncf.IgnoredScope(patterns=[f".*{HEAD}/.*Add.*", f".*{HEAD}/.*Sub.*", f".*{HEAD}/.*Mul.*",
                                          f".*{HEAD}/.*Div.*", f".*{HEAD}/dfl.*", f".*{HEAD}/cv4.*"],
                                types=["Sigmoid"], validate=False)
    try:
        with contextlib.redirect_stdout(sys.stderr):  # NNCF's progress bars: never into a --json stdout
            quantised = nncf.quantize(ov.Core().read_model(str(path)), nncf.Dataset(inputs, model_input),
                                      preset=nncf.QuantizationPreset.MIXED, ignored_scope=ignored,
                                      subset_size=min(subset_size, len(inputs)))
    except Exception as exc:  # NNCF / OpenVINO raise their own types
        raise ModelError(f"int8 quantisation of {path.name} failed ({first_line(exc)})") from None
    folder_dir = int8_dir(cache)
    folder_dir.mkdir(parents=True, exist_ok=True)
    man = manifest_path(onnx_sha, cache)
    old = find_int8(onnx_sha, cache, verify=False)
    name = f"{_key(onnx_sha)}-{secrets.token_hex(4)}"
    folder = folder_dir / name
    try:
        folder.mkdir()
        ov.save_model(quantised, str(folder / "model.xml"), compress_to_fp16=False)
        for f in folder.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        doc = {"version": INT8_VERSION, "dir": name, "onnx": path.name, "onnx_sha256": onnx_sha,
               "bin_sha256": model_store.sha256_file(folder / "model.bin"),
               "tool": f"nncf {nncf.__version__}, openvino {ov.__version__}", "preset": "mixed",
               "calibration": {"frames": len(frames), "frame_size": [int(frames[0].shape[1]), int(frames[0].shape[0])],
                               "model_inputs": len(inputs), "shapes": sorted({"x".join(map(str, x.shape[2:0:-1])) for x in inputs})},
               "created_at": time.time()}
        atomic_write_json(man, doc)  # the commit point
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    if old is not None and old.xml.parent != folder:
        shutil.rmtree(old.xml.parent, ignore_errors=True)
    _remove_orphans(folder_dir, _key(onnx_sha), keep=name)
    log(f"int8 model ready: {folder / 'model.xml'} ({time.perf_counter() - t0:.0f} s)")
    return Int8Model(folder / "model.xml", doc)


def _remove_orphans(folder_dir: Path, key: str, keep: str) -> None:
    """Folders of this key that no manifest names (a run killed before its commit)."""
    for p in folder_dir.glob(f"{key}-*"):
        # an hour old at least: never the folder of a run still under way in another process
        if p.is_dir() and p.name != keep and time.time() - p.stat().st_mtime > 3600:
            shutil.rmtree(p, ignore_errors=True)


__all__ = ["Int8Model", "find_int8", "quantise", "calibration_inputs", "check_calibration_frames", "manifest_path", "NNCF_HINT"]
