"""Inference backends for the pose model: one small class per runtime behind one protocol.

Contract of `InferenceBackend.run(batch)`: `batch` is the letterboxed model input as the
estimator builds it, uint8 [N, h, w, 3] BGR (C-contiguous); the backend turns it into the model's
float input x = RGB / 255 in [N, 3, h, w] (on the CPU for onnxruntime, inside the compiled graph
for OpenVINO) and returns the raw output [N, 56, A] float32. The returned array may be a view of
the backend's own memory: valid until the next `run` (the estimator decodes it at once).

- `OnnxRuntimeBackend`: the portable path and the reference (fp32). With `onnxruntime-gpu` and a
  GPU the CUDA execution provider goes first (`cuda_available` decides; CPU stays the fallback).
- `OpenVinoBackend`: Intel's inference runtime reading the same ONNX (no conversion step). Static
  shapes are markedly faster than a dynamic batch, so the model is reshaped and compiled once per
  input shape a strategy uses (FULL 1x640x320, TILES 3x576x352, ROI crop 1x576x192) and the
  compiled models are kept. Precision is `INFERENCE_PRECISION_HINT`: "fp32" (f32) or "bf16"
  (bf16, OpenVINO's default on CPUs with bf16 support); "int8" runs the NNCF-quantised IR that
  provisioning stored beside the model (quantise.py), its float remainder (the head's decoding and
  keypoint branch) in f32.

`open_backend(name, precision, ...)` builds a concrete one; anything that keeps it from working
(the module missing, a compile failure, a precision the backend has not) is a BackendUnavailable
(a ModelError: one line, exit 2) naming the cause. `auto` is resolved before this, in
backend_choice.py.
"""
from __future__ import annotations

import os
import typing
from pathlib import Path
from typing import Protocol

import numpy as np

from ..config import BackendName, PrecisionName
from ..errors import ModelError, first_line
from . import model_store

BACKEND_NAMES: tuple[str, ...] = typing.get_args(BackendName)
PRECISION_NAMES: tuple[str, ...] = typing.get_args(PrecisionName)
INT8_MISSING = ("precision int8 is not provisioned for this model: `panotrack model check` quantises it "
                "(NNCF, calibrated on rendered scenes; README, Speed)")


class BackendUnavailable(ModelError):
    """A backend that cannot run here (missing module, compile failure, unsupported precision)."""


class InferenceBackend(Protocol):
    name: str  # "onnxruntime" | "openvino"
    precision: str  # "fp32" | "bf16" | "int8": what the backend actually computes in
    device: str  # "cpu" | "cuda"

    def run(self, batch: np.ndarray) -> np.ndarray:
        """uint8 [N, h, w, 3] BGR -> raw output [N, 56, A] float32 (valid until the next run)."""
        ...


def model_input(batch: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """uint8 [N, h, w, 3] BGR -> the ONNX's own input, float32 [N, 3, h, w] RGB / 255: BGR -> RGB,
    HWC -> CHW and the scale in one strided pass (into `out` when given)."""
    if out is None:
        n, h, w, _ = batch.shape
        out = np.empty((n, 3, h, w), dtype=np.float32)  # C order: the model's layout
    return np.multiply(batch[..., ::-1].transpose(0, 3, 1, 2), np.float32(1.0 / 255.0), out=out)


# -- onnxruntime --------------------------------------------------------------------------------


def cuda_available(available_providers: list[str]) -> bool:
    """onnxruntime-gpu is installed with its CUDA provider (the session itself finds out whether
    a GPU is there, and falls back to the CPU provider when none is)."""
    return "CUDAExecutionProvider" in available_providers


def ort_providers(available_providers: list[str]) -> list[str]:
    """Execution providers in order of preference: CUDA first when present, CPU always."""
    return (["CUDAExecutionProvider"] if cuda_available(available_providers) else []) + ["CPUExecutionProvider"]


class OnnxRuntimeBackend:
    name = "onnxruntime"
    precision = "fp32"

    def __init__(self, model_path: str | os.PathLike, threads: int, spinning: bool = True):
        import onnxruntime as ort

        opts = ort.SessionOptions()
        # All of this process's cores for one inference at a time; inter-op parallelism only adds
        # contention on a 2-core machine.
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        if not spinning:
            # Idle worker threads sleep instead of busy-waiting: kinder to a shared machine.
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        providers = ort_providers(list(ort.get_available_providers()))
        try:
            self.session = ort.InferenceSession(str(model_path), sess_options=opts, providers=providers)
        except Exception as exc:  # onnxruntime raises its own exception types for bad files
            raise ModelError(f"pose model {model_path} cannot be loaded ({first_line(exc)})") from None
        self.device = "cuda" if "CUDAExecutionProvider" in self.session.get_providers() else "cpu"
        self.input_name = self.session.get_inputs()[0].name
        self._blobs: dict[tuple, np.ndarray] = {}  # float input per batch shape, reused

    def run(self, batch: np.ndarray) -> np.ndarray:
        blob = self._blobs.get(batch.shape)
        if blob is None:
            if len(self._blobs) >= 8:
                self._blobs.pop(next(iter(self._blobs)))
            n, h, w, _ = batch.shape
            blob = self._blobs[batch.shape] = np.empty((n, 3, h, w), dtype=np.float32)
        return self.session.run(None, {self.input_name: model_input(batch, out=blob)})[0]


# -- OpenVINO -----------------------------------------------------------------------------------


def import_openvino():
    """openvino, with its usage telemetry opted out: reading a model otherwise starts a thread
    that sends usage data to Intel (a tracker on a robot phones nobody, and the thread would
    outlive the server)."""
    os.environ.setdefault("OPENVINO_TELEMETRY_OPTOUT", "1")
    import openvino

    return openvino

OV_PRECISION = {"fp32": "f32", "bf16": "bf16"}


def cpu_capabilities(core=None) -> tuple[str, ...]:
    """What OpenVINO says this CPU can compute in (`OPTIMIZATION_CAPABILITIES`: "FP32", "INT8",
    "BF16" on AVX-512 BF16 or AMX, ...); the one place the rest of panotrack (and its tests, which
    fake it) asks. Empty without OpenVINO."""
    if core is None:
        try:
            core = import_openvino().Core()
        except ImportError:
            return ()
    return tuple(core.get_property("CPU", "OPTIMIZATION_CAPABILITIES"))


def openvino_config(threads: int, precision: str | None) -> dict:
    """compile_model properties: latency (one request at a time), `threads` threads, and the
    precision hint unless the device default is wanted (None)."""
    cfg = {"PERFORMANCE_HINT": "LATENCY", "INFERENCE_NUM_THREADS": int(threads), "NUM_STREAMS": 1}
    if precision is not None:
        cfg["INFERENCE_PRECISION_HINT"] = OV_PRECISION[precision]
    return cfg


class OpenVinoBackend:
    name = "openvino"
    device = "cpu"
    MAX_SHAPES = 12  # compiled models kept (ROI uses two shapes, TILES one; bench-detect --recall ten)

    def __init__(self, model_path: str | os.PathLike, threads: int, precision: str = "auto", warm_shape=(1, 320, 640)):
        try:
            ov = import_openvino()
        except ImportError as exc:
            raise BackendUnavailable(f"backend openvino is not installed ({first_line(exc)}); pip install openvino") from None
        self._ov = ov
        self.model_path = Path(model_path)
        self.int8 = precision == "int8"
        if self.int8:
            self.model_path = int8_model_for(self.model_path).xml
        self.threads = threads
        self.core = ov.Core()
        if precision == "bf16" and "BF16" not in cpu_capabilities(self.core):
            raise BackendUnavailable("precision bf16 is not supported by this CPU (OpenVINO lists no BF16 capability)")
        self._hint = None if precision == "auto" else ("fp32" if self.int8 else precision)
        self._compiled: dict[tuple, object] = {}  # (N, h, w) -> infer request
        # Compile one shape now: a model OpenVINO cannot take fails here, where auto can fall back.
        self._request(tuple(warm_shape))
        self.precision = self._actual_precision

    def _request(self, key: tuple):
        req = self._compiled.get(key)
        if req is not None:
            return req
        ov = self._ov
        from openvino.preprocess import ColorFormat, PrePostProcessor

        n, h, w = key
        try:
            model = self.core.read_model(str(self.model_path))
            model.reshape([n, 3, h, w])
            # The letterboxed uint8 BGR batch goes in as it is: layout, colour order and /255 are
            # compiled into the graph (one fused pass instead of numpy's strided copy).
            ppp = PrePostProcessor(model)
            ppp.input().tensor().set_element_type(ov.Type.u8).set_layout(ov.Layout("NHWC")).set_color_format(ColorFormat.BGR)
            ppp.input().model().set_layout(ov.Layout("NCHW"))
            ppp.input().preprocess().convert_element_type(ov.Type.f32).convert_color(ColorFormat.RGB).scale(255.0)
            compiled = self.core.compile_model(ppp.build(), "CPU", openvino_config(self.threads, self._hint))
        except Exception as exc:  # OpenVINO raises RuntimeError subclasses of its own
            raise BackendUnavailable(f"backend openvino cannot compile {self.model_path.name} for input {n}x{w}x{h} ({first_line(exc)})") from None
        if len(self._compiled) >= self.MAX_SHAPES:
            self._compiled.pop(next(iter(self._compiled)))
        self._actual_precision = ("int8" if self.int8 else
                                  "bf16" if compiled.get_property("INFERENCE_PRECISION_HINT") == ov.Type.bf16 else "fp32")
        req = self._compiled[key] = compiled.create_infer_request()
        return req

    def prepare(self, shape: tuple[int, int, int]) -> None:
        """Compile the model for input (N, h, w) now, not on its first frame (a 0.3-1 s stall)."""
        self._request(tuple(int(x) for x in shape))

    def run(self, batch: np.ndarray) -> np.ndarray:
        n, h, w, _ = batch.shape
        req = self._request((n, h, w))
        req.infer({0: batch}, share_inputs=True)  # the letterbox buffer itself, no copy (infer is synchronous)
        return req.get_output_tensor(0).data


def int8_model_for(onnx_path: Path):
    """The provisioned int8 IR of this ONNX (quantise.py); BackendUnavailable when there is none."""
    from .quantise import find_int8

    try:
        found = find_int8(model_store.file_sha256(onnx_path))
    except OSError:  # no model file: nothing can have been quantised from it
        found = None
    if found is None:
        raise BackendUnavailable(INT8_MISSING)
    return found


# -- by name ------------------------------------------------------------------------------------


def open_backend(name: str, precision: str, model_path: str | os.PathLike, threads: int, spinning: bool = True) -> InferenceBackend:
    """A concrete backend ("onnxruntime" or "openvino") at `precision` ("auto" = its default)."""
    if name == "onnxruntime":
        if precision not in ("auto", "fp32"):
            raise BackendUnavailable(f"backend onnxruntime runs fp32 only, not {precision}; use --backend openvino for {precision}")
        return OnnxRuntimeBackend(model_path, threads, spinning)
    if name == "openvino":
        return OpenVinoBackend(model_path, threads, precision)
    raise BackendUnavailable(f"unknown backend {name!r}; choose one of {', '.join(BACKEND_NAMES)}")
