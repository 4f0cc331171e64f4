"""Model provisioning and lookup: the cached model is checked by hash; bad models fail in one clear line."""
import json
import shutil
import subprocess
import sys

import pytest

from panotrack.pipeline.detection import model_store
from panotrack.pipeline.errors import ModelError


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "panotrack", *args], capture_output=True, text=True, env=env)


def test_missing_model_names_the_fixing_command(tmp_path, monkeypatch):
    monkeypatch.setenv("PANOTRACK_CACHE", str(tmp_path))
    monkeypatch.delenv("PANOTRACK_MODEL", raising=False)
    with pytest.raises(ModelError, match="panotrack model fetch"):
        model_store.check_model()


def test_cli_reports_missing_model_without_traceback(tmp_path):
    import os

    env = dict(os.environ, PANOTRACK_CACHE=str(tmp_path))
    env.pop("PANOTRACK_MODEL", None)
    proc = _cli("model", "check", env=env)
    assert proc.returncode == 2
    assert "panotrack model fetch" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.model
def test_corrupt_cached_model_is_detected_by_hash(tmp_path, monkeypatch):
    real = model_store.check_model(model_store.default_model_path())  # the provisioned model must exist
    cache = tmp_path / "cache"
    (cache / "models").mkdir(parents=True)
    shutil.copy(real.path, cache / "models" / model_store.ONNX_NAME)
    shutil.copy(real.path.parent / "manifest.json", cache / "models" / "manifest.json")
    monkeypatch.setenv("PANOTRACK_CACHE", str(cache))
    monkeypatch.delenv("PANOTRACK_MODEL", raising=False)
    assert model_store.check_model().from_cache
    with open(cache / "models" / model_store.ONNX_NAME, "r+b") as fh:
        fh.seek(5000)
        fh.write(b"\x00" * 64)
    with pytest.raises(ModelError, match="corrupt"):
        model_store.check_model()


def test_explicit_model_that_is_not_onnx(tmp_path):
    bad = tmp_path / "model.onnx"
    bad.write_text("not a model")
    with pytest.raises(ModelError, match="cannot be loaded"):
        model_store.check_model(bad)


def test_env_variable_overrides_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PANOTRACK_MODEL", str(tmp_path / "mine.onnx"))
    path, from_cache = model_store.resolve_model_path()
    assert path == tmp_path / "mine.onnx" and not from_cache
    assert model_store.resolve_model_path(tmp_path / "x.onnx") == (tmp_path / "x.onnx", False)


@pytest.mark.model
def test_fetch_reuses_a_valid_cache_without_building_an_environment(tmp_path, monkeypatch):
    real = model_store.check_model(model_store.default_model_path())
    cache = tmp_path / "cache"
    shutil.copytree(real.path.parent, cache / "models")
    shutil.copytree(model_store.assets_dir(), cache / "assets")
    monkeypatch.setattr(model_store, "_run", lambda *a, **k: pytest.fail("fetch must not rebuild a valid cache"))
    lines = []
    assert model_store.fetch(cache, log=lines.append) == cache / "models" / model_store.ONNX_NAME
    assert "already provisioned" in lines[0]
    manifest = json.loads((cache / "models" / "manifest.json").read_text())
    assert manifest["source_sha256"] == model_store.PT_SHA256
