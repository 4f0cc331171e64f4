"""The front door: `import panotrack` is light (its names load on first use) and its docstring's
example (open a video, run the pipeline, read the tracks) runs as written, with the real model,
on the default rendered scene."""
import doctest
import subprocess
import sys

import pytest

import panotrack


def test_import_panotrack_loads_nothing_heavy_until_a_name_is_used():
    code = ("import sys, panotrack; heavy = [m for m in ('numpy', 'cv2', 'panotrack.pipeline') if m in sys.modules]; "
            "assert not heavy, heavy; panotrack.PanotrackConfig; assert 'panotrack.pipeline.config' in sys.modules")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_every_front_door_name_exists_and_unknown_names_are_attribute_errors():
    for name in panotrack.__all__:
        assert getattr(panotrack, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        panotrack.nope  # noqa: B018


@pytest.mark.model
def test_the_front_door_example_runs(tmp_path, monkeypatch):
    from panotrack.pipeline.scenes.cache import ensure_scene
    from panotrack.pipeline.scenes.suite import DEFAULT_SCENE

    video, _ = ensure_scene(DEFAULT_SCENE)
    monkeypatch.chdir(tmp_path)  # the example writes tracks.jsonl where it runs
    result = doctest.testmod(panotrack, extraglobs={"video": str(video)}, report=True)
    assert result.attempted == 8 and result.failed == 0
    assert (tmp_path / "tracks.jsonl").read_text().count("\n") == 30
