"""ensure_scene: render once into the cache, then reuse; a stale stamp renders again."""
import json

import pytest

from panotrack.pipeline.scenes import cache as scene_cache
from panotrack.pipeline.scenes import video as scene_video
from panotrack.pipeline.scenes.suite import get_scene

from scene_fixtures import marker_cutout


@pytest.fixture
def small_render(monkeypatch):
    """Render the suite scene at 480x240 for 0.3 s with a marker cut-out (no model needed)."""
    calls = []
    real = scene_video.render_scene

    def render(scene, out, cache=None, **kw):
        from dataclasses import replace

        calls.append(scene.name)
        return real(replace(scene, width=480, height=240, duration_s=0.3), out, cutouts=[marker_cutout()])

    monkeypatch.setattr(scene_cache, "render_scene", render)
    return calls


def test_ensure_scene_renders_once_then_reuses(tmp_path, small_render):
    v, a = scene_cache.ensure_scene("target_ahead", cache=tmp_path)
    assert v == tmp_path / "scenes" / "target_ahead.mp4" and v.is_file() and a.is_file()
    assert scene_cache.ensure_scene("target_ahead", cache=tmp_path) == (v, a)
    assert small_render == ["target_ahead"]
    stamp = tmp_path / "scenes" / "target_ahead.stamp.json"
    doc = json.loads(stamp.read_text())
    assert doc["seed"] == get_scene("target_ahead").seed
    stamp.write_text(json.dumps({**doc, "render_version": -1}))  # an older renderer
    scene_cache.ensure_scene("target_ahead", cache=tmp_path)
    assert small_render == ["target_ahead", "target_ahead"]


def test_ensure_scene_rejects_unknown_names(tmp_path):
    from panotrack.pipeline.errors import InputError

    with pytest.raises(InputError, match="unknown scene"):
        scene_cache.ensure_scene("nope", cache=tmp_path)
