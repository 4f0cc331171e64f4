"""int8 provisioning (quantise.py): calibration frames are checked, the quantised model is stored
atomically beside the model (manifest last, the previous model intact when a run fails), a stale
or damaged one is not used, `--precision int8` runs it when provisioned and is one clear line when
not. The quantisation itself runs on one rendered frame here (a few model inputs: seconds)."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from panotrack.pipeline.detection import model_store, quantise
from panotrack.pipeline.errors import InputError, ModelError

SHA = "ab" * 32


@pytest.mark.parametrize("frames, message", [
    ([], "needs at least 1 rendered frame"),
    ([np.zeros((8, 16, 3), np.float32)], "frame 0 must be an equirectangular H x 2H x 3 uint8"),
    ([np.zeros((8, 8, 3), np.uint8)], "frame 0 must be an equirectangular"),
    ([np.zeros((8, 16), np.uint8)], "frame 0 must be an equirectangular"),
    (["not an image"], "frame 0 must be an equirectangular"),
    ([np.zeros((8, 16, 3), np.uint8), np.zeros((16, 32, 3), np.uint8)], "must share one size: frame 1 is 32x16"),
])
def test_bad_calibration_frames_are_one_clear_error(frames, message):
    with pytest.raises(InputError, match=message):
        quantise.check_calibration_frames(frames)


def test_nncf_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "nncf", None)  # import nncf -> ImportError
    with pytest.raises(ModelError, match=r"int8 needs NNCF: pip install 'panotrack\[int8\]'"):
        quantise.import_nncf()


def _provision_fake(cache, sha=SHA, version=quantise.INT8_VERSION, bin_bytes=b"weights"):
    folder = quantise.int8_dir(cache) / f"{sha[:16]}-0000"
    folder.mkdir(parents=True)
    (folder / "model.xml").write_text("<net/>")
    (folder / "model.bin").write_bytes(bin_bytes)
    doc = {"version": version, "dir": folder.name, "onnx_sha256": sha, "bin_sha256": model_store.sha256_file(folder / "model.bin")}
    quantise.manifest_path(sha, cache).write_text(json.dumps(doc))
    return folder


def test_find_int8_takes_only_a_complete_matching_model(tmp_path):
    assert quantise.find_int8(SHA, tmp_path) is None  # none provisioned
    folder = _provision_fake(tmp_path)
    found = quantise.find_int8(SHA, tmp_path)
    assert found is not None and found.xml == folder / "model.xml" and len(found.tag) == 16
    assert quantise.find_int8("cd" * 32, tmp_path) is None  # another model's sha
    (folder / "model.bin").write_bytes(b"damaged")
    assert quantise.find_int8(SHA, tmp_path) is None  # the .bin no longer matches its manifest
    quantise.manifest_path(SHA, tmp_path).write_text("{half a manif")
    assert quantise.find_int8(SHA, tmp_path) is None


def test_a_manifest_of_another_version_is_stale(tmp_path):
    _provision_fake(tmp_path, version=quantise.INT8_VERSION - 1)
    assert quantise.find_int8(SHA, tmp_path) is None


# -- the real thing ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def one_frame():
    from panotrack.pipeline.scenes.render import SceneRenderer
    from panotrack.pipeline.scenes.suite import get_scene

    return [SceneRenderer(get_scene("indoor_demo")).render(40)[0]]


@pytest.mark.model
def test_quantise_stores_atomically_and_int8_runs(tmp_path, monkeypatch, one_frame, capsys):
    import openvino as ov

    from panotrack.pipeline.detection import backend_choice
    from panotrack.pipeline.detection.backends import open_backend

    model = model_store.check_model(None).path
    monkeypatch.setenv("PANOTRACK_MODEL", str(model))
    monkeypatch.setenv("PANOTRACK_CACHE", str(tmp_path))  # int8 lookups go to this cache
    sha = model_store.sha256_file(model)
    made = quantise.quantise(None, one_frame, tmp_path, log=lambda s: None)
    assert made.xml.is_file() and made.xml.with_suffix(".bin").is_file()
    doc = json.loads(quantise.manifest_path(sha, tmp_path).read_text())
    assert doc["onnx_sha256"] == sha and doc["calibration"]["frames"] == 1
    from panotrack.pipeline.detection.strategies import DEFAULT_TILE_INPUT

    assert {"640x320", "x".join(map(str, DEFAULT_TILE_INPUT))} <= set(doc["calibration"]["shapes"])  # FULL and TILES inputs
    assert quantise.find_int8(sha, tmp_path).xml == made.xml

    backend = open_backend("openvino", "int8", model, threads=1)
    assert backend.precision == "int8"
    out = backend.run(np.full((1, 320, 640, 3), 114, np.uint8))
    assert out.shape[:2] == (1, 56)
    assert ("openvino", "int8") in backend_choice.candidates(model)

    from panotrack.app.cli import main

    import cv2

    cv2.imwrite(str(tmp_path / "pano.png"), one_frame[0])
    assert main(["detect", str(tmp_path / "pano.png"), "--precision", "int8", "--strategy", "full", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["backend"]["precision"] == "int8"

    # a second run that fails while writing: the first model stays, nothing half-written is left
    def broken_save(model, path, **kw):
        open(path, "w").write("<half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ov, "save_model", broken_save)
    with pytest.raises(OSError):
        quantise.quantise(None, one_frame, tmp_path, log=lambda s: None)
    assert quantise.find_int8(sha, tmp_path).xml == made.xml
    assert sorted(p.name for p in quantise.int8_dir(tmp_path).iterdir()) == sorted([made.xml.parent.name, f"{sha[:16]}.json"])


@pytest.mark.model
def test_precision_int8_is_a_clear_error_when_not_provisioned(tmp_path, monkeypatch, capsys):
    from panotrack.app.cli import main

    monkeypatch.setenv("PANOTRACK_MODEL", str(model_store.check_model(None).path))
    monkeypatch.setenv("PANOTRACK_CACHE", str(tmp_path))  # an empty cache: no int8 model
    import cv2

    pano = tmp_path / "pano.png"
    cv2.imwrite(str(pano), np.zeros((64, 128, 3), np.uint8))
    for backend in ("auto", "openvino"):
        assert main(["detect", str(pano), "--precision", "int8", "--backend", backend]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err[-1].startswith("panotrack: error: ") and "int8 is not provisioned" in err[-1] and "model check" in err[-1]
    assert main(["detect", str(pano), "--precision", "int8", "--backend", "onnxruntime"]) == 2
    assert "onnxruntime runs fp32 only" in capsys.readouterr().err
