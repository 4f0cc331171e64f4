"""Inference backends: provider selection (no GPU here: the CUDA provider list is monkeypatched,
never run on a GPU), errors for what cannot run, the auto fallback when OpenVINO is missing or
fails to compile, and the real model on OpenVINO agreeing with onnxruntime."""
from __future__ import annotations

import logging
import sys

import cv2
import numpy as np
import pytest

from panotrack.pipeline.config import DetectorConfig
from panotrack.pipeline.detection import backend_choice, backends, model_store
from panotrack.pipeline.detection.backends import BackendUnavailable, open_backend, ort_providers
from panotrack.pipeline.detection.pose import PoseEstimator


def test_cuda_goes_first_when_onnxruntime_gpu_offers_it():
    assert ort_providers(["CUDAExecutionProvider", "CPUExecutionProvider"]) == ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert ort_providers(["TensorrtExecutionProvider", "CUDAExecutionProvider", "CPUExecutionProvider"])[0] == "CUDAExecutionProvider"
    assert ort_providers(["AzureExecutionProvider", "CPUExecutionProvider"]) == ["CPUExecutionProvider"]
    assert ort_providers([]) == ["CPUExecutionProvider"]


def test_the_session_asks_for_cuda_and_reports_the_device_it_got(monkeypatch, tmp_path):
    import onnxruntime as ort

    asked = {}

    class FakeSession:
        def __init__(self, path, sess_options=None, providers=None):
            asked["providers"] = providers

        def get_providers(self):  # what a machine with a GPU answers
            return ["CUDAExecutionProvider", "CPUExecutionProvider"]

        def get_inputs(self):
            return [type("I", (), {"name": "images"})()]

    monkeypatch.setattr(ort, "get_available_providers", lambda: ["CUDAExecutionProvider", "CPUExecutionProvider"])
    monkeypatch.setattr(ort, "InferenceSession", FakeSession)
    b = backends.OnnxRuntimeBackend(tmp_path / "m.onnx", threads=2)
    assert asked["providers"] == ["CUDAExecutionProvider", "CPUExecutionProvider"]
    assert (b.name, b.precision, b.device) == ("onnxruntime", "fp32", "cuda")


@pytest.mark.parametrize("name, precision, message", [
    ("onnxruntime", "bf16", "onnxruntime runs fp32 only"),
    ("onnxruntime", "int8", "onnxruntime runs fp32 only"),
    ("openvino", "int8", "int8 is not provisioned for this model"),
    ("tensorrt", "fp32", "unknown backend 'tensorrt'"),
])
def test_what_a_backend_cannot_do_is_a_one_line_error(tmp_path, name, precision, message):
    with pytest.raises(BackendUnavailable, match=message):
        open_backend(name, precision, tmp_path / "m.onnx", threads=1)


def test_openvino_missing_is_backend_unavailable(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "openvino", None)  # import openvino -> ImportError
    with pytest.raises(BackendUnavailable, match="openvino is not installed"):
        open_backend("openvino", "auto", tmp_path / "m.onnx", threads=1)


def test_openvino_config_by_precision():
    assert backends.openvino_config(2, None) == {"PERFORMANCE_HINT": "LATENCY", "INFERENCE_NUM_THREADS": 2, "NUM_STREAMS": 1}
    assert backends.openvino_config(4, "bf16")["INFERENCE_PRECISION_HINT"] == "bf16"
    assert backends.openvino_config(4, "fp32")["INFERENCE_PRECISION_HINT"] == "f32"


def _faked_capabilities(monkeypatch, caps):
    """This CPU as OpenVINO would describe another one (the real compile still runs on this one)."""
    monkeypatch.setattr(backends, "cpu_capabilities", lambda core=None: tuple(caps))
    monkeypatch.setattr(backend_choice, "cpu_capabilities", lambda core=None: tuple(caps))


def test_bf16_on_a_cpu_without_it_is_a_one_line_error(monkeypatch, tmp_path):
    pytest.importorskip("openvino")
    _faked_capabilities(monkeypatch, ["FP32", "INT8", "BIN", "EXPORT_IMPORT"])  # an AVX2-only CPU
    with pytest.raises(BackendUnavailable, match="precision bf16 is not supported by this CPU"):
        open_backend("openvino", "bf16", tmp_path / "m.onnx", threads=1)


@pytest.mark.parametrize("caps, offered", [
    (["FP32", "INT8", "BIN", "EXPORT_IMPORT"], {("onnxruntime", "fp32"), ("openvino", "fp32")}),  # AVX2 only
    (["FP32", "BF16", "INT8", "BIN", "EXPORT_IMPORT"], {("onnxruntime", "fp32"), ("openvino", "fp32"), ("openvino", "bf16")}),
])
def test_auto_tries_bf16_only_where_the_cpu_lists_it(monkeypatch, caps, offered):
    pytest.importorskip("openvino")
    _faked_capabilities(monkeypatch, caps)
    monkeypatch.setattr(backend_choice, "int8_tag", lambda model_path: None)  # no int8 provisioned
    assert set(backend_choice.candidates()) == offered and backend_choice.candidates()[0] == backend_choice.REFERENCE


# -- the real model -----------------------------------------------------------------------------


def _has_bf16() -> bool:
    return "BF16" in backends.cpu_capabilities()


@pytest.fixture
def auto_is_openvino(monkeypatch):
    """`auto` resolved to OpenVINO whatever this machine's cache says, in the best precision this
    CPU has (bf16 where OpenVINO lists it, else fp32): the fallbacks below are the same on both."""
    best = "bf16" if _has_bf16() else "fp32"
    monkeypatch.setattr(backend_choice, "resolve", lambda backend, precision, *a, **k: ("openvino", best) if backend == "auto" else (backend, precision))
    backend_choice.say_once.cache_clear()


def _break_compile(monkeypatch):
    import openvino as ov

    def fail(self, *a, **k):
        raise RuntimeError("Exception from src/plugin.cpp: unsupported operation Foo")

    monkeypatch.setattr(ov.Core, "compile_model", fail)


@pytest.mark.model
def test_auto_falls_back_to_onnxruntime_when_openvino_fails_to_compile(monkeypatch, auto_is_openvino, caplog):
    _break_compile(monkeypatch)
    with caplog.at_level(logging.WARNING, logger="panotrack.backend"):
        est = PoseEstimator(None, DetectorConfig(backend="auto"))
        PoseEstimator(None, DetectorConfig(backend="auto"))
    assert est.describe()["backend"] == "onnxruntime"
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and "cannot compile" in lines[0] and lines[0].endswith("using onnxruntime")
    # asked for by name, the same failure is an error
    with pytest.raises(BackendUnavailable, match="cannot compile"):
        PoseEstimator(None, DetectorConfig(backend="openvino"))


@pytest.mark.model
def test_auto_falls_back_when_openvino_is_missing(monkeypatch, auto_is_openvino, caplog):
    monkeypatch.setitem(sys.modules, "openvino", None)
    with caplog.at_level(logging.WARNING, logger="panotrack.backend"):
        est = PoseEstimator(None, DetectorConfig(backend="auto"))
    assert est.describe()["backend"] == "onnxruntime"
    assert "not installed" in caplog.records[0].getMessage()


@pytest.mark.model
def test_a_shape_that_fails_to_compile_later_falls_back_too(monkeypatch, auto_is_openvino):
    est = PoseEstimator(None, DetectorConfig(backend="auto"))
    assert est.describe()["backend"] == "openvino"
    _break_compile(monkeypatch)  # the FULL shape compiled at start; a new shape now fails
    img = cv2.imread(str(model_store.assets_dir() / "bus.jpg"))
    people = est.infer([img], (480, 640))[0]
    assert est.describe()["backend"] == "onnxruntime" and len(people) >= 3


@pytest.fixture(scope="module")
def photos():
    out = [cv2.imread(str(model_store.assets_dir() / n)) for n in ("bus.jpg", "zidane.jpg")]
    assert all(p is not None for p in out), "run `panotrack model fetch`"
    return out


@pytest.fixture(scope="module")
def reference():
    return PoseEstimator(None, DetectorConfig(backend="onnxruntime"))


@pytest.mark.model
@pytest.mark.parametrize("size, n", [((640, 320), 1), ((576, 352), 3), ((576, 192), 1)])
def test_openvino_fp32_gives_onnxruntimes_raw_output(reference, photos, size, n):
    ov = PoseEstimator(None, DetectorConfig(backend="openvino", precision="fp32"))
    images = [photos[k % 2] for k in range(n)]
    batch, _ = reference.preprocess(images, size)
    a = reference.run(batch.copy())
    b = ov.run(batch.copy())
    assert a.shape == b.shape == (n, 56, (size[0] // 8) * (size[1] // 8) * 21 // 16)
    # the same network in float32: raw boxes and joints (pixels) agree to well under a pixel
    assert np.max(np.abs(a[:, :4] - b[:, :4])) < 0.05
    assert np.max(np.abs(a[:, 4] - b[:, 4])) < 1e-3


@pytest.mark.model
@pytest.mark.skipif(not _has_bf16(), reason="this CPU has no bf16 (OpenVINO lists no BF16 capability: no AVX-512 BF16, no AMX)")
def test_openvino_bf16_finds_the_same_people_within_a_pixel(reference, photos):
    import threading

    ov = PoseEstimator(None, DetectorConfig(backend="openvino", precision="bf16"))
    assert ov.describe()["precision"] == "bf16"
    # OpenVINO's usage telemetry is opted out: no thread that phones home and outlives a server
    assert "openvino_telemetry_sender" not in [t.name for t in threading.enumerate()]
    ref = reference.infer(photos, (640, 640))
    got = ov.infer(photos, (640, 640))
    from panotrack.pipeline.types import Detection

    as_det = lambda frames: [[Detection(s, None, None, 0.0) for s in f] for f in frames]  # noqa: E731
    ag = backend_choice.agreement(as_det(ref), as_det(got), width=0)
    assert ag.same_detections and ag.paired >= 5
    assert ag.box_median_px <= 1.0 and ag.keypoint_median_px <= 1.0


@pytest.mark.model
def test_measure_runs_every_candidate_against_the_reference():
    from panotrack.pipeline.scenes.photo_panoramas import default_sample

    frame = default_sample().image  # 1920x960, people around the seam
    results = backend_choice.measure(None, [frame], threads=2, passes=1, say=lambda s: None)
    by = {(m.backend, m.precision): m for m in results}
    assert set(by) == set(backend_choice.candidates())
    ref = by[("onnxruntime", "fp32")]
    assert ref.passes and ref.agreement["box_median_px"] == 0.0 and ref.agreement["reference_detections"] >= 3
    fp32 = by[("openvino", "fp32")]
    assert fp32.passes and fp32.agreement["box_median_px"] < 0.05 and 0 < fp32.ms < float("inf")
