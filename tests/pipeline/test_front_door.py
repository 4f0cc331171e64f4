"""The package docstring's example (open a video, run the pipeline, read the tracks) runs as
written, with the real model, on the default rendered scene."""
import doctest

import pytest

import pipeline


@pytest.mark.model
def test_the_front_door_example_runs(tmp_path, monkeypatch):
    from pipeline.scenes.cache import ensure_scene
    from pipeline.scenes.suite import DEFAULT_SCENE

    video, _ = ensure_scene(DEFAULT_SCENE)
    monkeypatch.chdir(tmp_path)  # the example writes tracks.jsonl where it runs
    result = doctest.testmod(pipeline, extraglobs={"video": str(video)}, report=True)
    assert result.attempted >= 8 and result.failed == 0
    assert (tmp_path / "tracks.jsonl").read_text().count("\n") == 30
