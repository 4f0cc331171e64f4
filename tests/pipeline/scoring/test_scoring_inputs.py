"""Bad input to the scorer: one clear error naming the file and the field; annotations untouched."""
import json
import os

import pytest

from panotrack.app.cli import main
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.tracks_jsonl import read_tracks
from panotrack.pipeline.scoring.evaluate import evaluate_files

from scoring_cases import frame_line, person, track, write_annotations, write_tracks


@pytest.fixture
def ann(tmp_path):
    return write_annotations(tmp_path / "ann.json", [person(f, 1, 2.0, 0.0, target=True) for f in range(3)], range(3))


def _tracks(tmp_path, lines, name="t.jsonl"):
    return write_tracks(tmp_path / name, lines)


def test_empty_tracks_file(tmp_path, ann):
    t = tmp_path / "empty.jsonl"
    t.write_text("\n\n")
    with pytest.raises(InputError, match=r"empty\.jsonl: tracks file is empty"):
        evaluate_files(t, ann)


def test_empty_annotation_file(tmp_path):
    a = tmp_path / "a.json"
    a.write_text("")
    t = _tracks(tmp_path, [frame_line(0, [])])
    with pytest.raises(InputError, match=r"a\.json: annotation file is empty"):
        evaluate_files(t, a)


def test_annotation_missing_field(tmp_path):
    a = tmp_path / "a.json"
    a.write_text(json.dumps({"images": [{"id": 0, "width": 1920, "height": 960}],
                             "annotations": [{"image_id": 0, "keypoints": [1, 2, 2, 3, 4, 2, 5, 6, 2]}]}))
    t = _tracks(tmp_path, [frame_line(0, [])])
    with pytest.raises(InputError, match=r"a\.json: annotations\[0\]: missing field 'track_id'"):
        evaluate_files(t, a)


def test_annotation_without_target(tmp_path):
    a = write_annotations(tmp_path / "a.json", [person(0, 1, 2.0, 0.0)], [0], target=None)
    with pytest.raises(InputError, match=r"a\.json: no target.*'target_track_id'"):
        evaluate_files(_tracks(tmp_path, [frame_line(0, [])]), a)


@pytest.mark.parametrize("line, field", [
    ({"t": 0, "image_size": [1920, 960], "tracks": []}, "missing field 'frame'"),
    ({"frame": 0, "tracks": []}, "missing field 'image_size'"),
    ({"frame": 0, "image_size": [1920], "tracks": []}, "field 'image_size' must be"),
    ({"frame": 0, "image_size": [1920, 960]}, "missing field 'tracks'"),
    ({"frame": 0, "image_size": [1920, 960], "tracks": [{"id": 1, "y": 0}]}, r"tracks\[0\]: missing field 'x'"),
    ({"frame": 0, "image_size": [1920, 960], "tracks": [{"id": 1, "x": "a", "y": 0}]}, r"tracks\[0\]: field 'x' must be a finite number"),
    ({"frame": 0.5, "image_size": [1920, 960], "tracks": []}, "field 'frame' must be an integer"),
    ({"frame": 0, "image_size": [1920, 960], "tracks": [], "target_id": "x"}, "field 'target_id'"),
])
def test_bad_tracks_line_names_line_and_field(tmp_path, line, field):
    t = tmp_path / "bad.jsonl"
    t.write_text(json.dumps(frame_line(0, [])) + "\n" + json.dumps(line) + "\n")
    with pytest.raises(InputError, match=rf"bad\.jsonl: line 2: .*{field}"):
        read_tracks(t)


def test_not_json_and_duplicate_frame(tmp_path):
    t = tmp_path / "bad.jsonl"
    t.write_text('{"frame": 0\n')
    with pytest.raises(InputError, match=r"bad\.jsonl: line 1: not valid JSON"):
        read_tracks(t)
    _tracks(tmp_path, [frame_line(0, []), frame_line(0, [])], "bad.jsonl")
    with pytest.raises(InputError, match=r"line 2: frame 0 already given on line 1"):
        read_tracks(t)


def test_tracks_from_a_video_of_another_size(tmp_path, ann):
    t = _tracks(tmp_path, [frame_line(f, [], size=(1280, 640)) for f in range(3)])
    with pytest.raises(InputError, match=r"t\.jsonl: line 1: field 'image_size' is 1280x640 but .*ann\.json image 0 is 1920x960: tracks from a video of another size"):
        evaluate_files(t, ann)


def test_no_annotated_frame_in_tracks(tmp_path, ann):
    t = _tracks(tmp_path, [frame_line(f, []) for f in (10, 11)])
    with pytest.raises(InputError, match=r"none of the 3 annotated frames .* is in the tracks file .*field 'frame'"):
        evaluate_files(t, ann)


def test_some_frames_missing_are_lost_or_fail_strict(tmp_path, ann):
    t = _tracks(tmp_path, [frame_line(0, [track(1, 2.0, 0.0, target=True)])])
    s = evaluate_files(t, ann).score
    assert s.missing_frames == [1, 2] and s.m1 == pytest.approx(1 / 3)
    with pytest.raises(InputError, match=r"2 annotated frames are not in the tracks file"):
        evaluate_files(t, ann, strict=True)


def test_cli_scores_and_never_writes_annotations(tmp_path, ann, capsys):
    t = _tracks(tmp_path, [frame_line(f, [track(4, 2.1, 0.0, target=True)]) for f in range(3)])
    before = (ann.read_bytes(), os.stat(ann).st_mtime_ns)
    listing = sorted(os.listdir(tmp_path))
    assert main(["score", str(t), str(ann), "--json", "--sequence"]) == 0
    out = json.loads(capsys.readouterr().out)
    v = out["videos"][0]
    assert (v["M1"], v["M2"], v["M3"]) == (1.0, 1.0, pytest.approx(0.1))
    assert [s["status"] for s in v["sequence"]] == ["tracked"] * 3
    assert out["average"]["M1"] == 1.0
    assert main(["score", str(t), str(ann)]) == 0
    assert "M1" in capsys.readouterr().out
    assert (ann.read_bytes(), os.stat(ann).st_mtime_ns) == before
    assert sorted(os.listdir(tmp_path)) == listing  # no side files either


def test_cli_bad_input_is_one_line(tmp_path, ann, capsys):
    assert main(["score", str(tmp_path / "nope.jsonl"), str(ann)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("panotrack: error:") and "nope.jsonl: tracks file not found" in err and "\n" not in err
    assert main(["score", str(ann)]) == 2
    assert "pairs" in capsys.readouterr().err


def test_cli_says_when_the_two_files_are_swapped(tmp_path, ann, capsys):
    t = _tracks(tmp_path, [frame_line(f, [track(4, 2.1, 0.0, target=True)]) for f in range(3)])
    assert main(["score", str(ann), str(t)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("panotrack: error: the files look swapped:") and "\n" not in err
    assert f"{ann} looks like an annotation file and {t} like a tracks JSONL" in err
    assert f"panotrack score {t} {ann}" in err  # the command the user meant
    assert main(["score", str(t), str(t)]) == 2
    assert "looks like a tracks JSONL, but an annotation file goes second" in capsys.readouterr().err


def test_tracks_of_another_video_warn_instead_of_a_silent_zero(tmp_path, capsys):
    from panotrack.pipeline.io.annotations import load_annotations, save_annotations

    path = write_annotations(tmp_path / "walk.json", [person(f, 1, 2.0, 0.0, target=True) for f in range(0, 40, 10)], range(0, 40, 10))
    doc = load_annotations(path)
    doc.video = "walk.mp4"
    save_annotations(path, doc)
    # another video's tracker output: somebody far from the annotated target, and only 25 frames
    other = _tracks(tmp_path, [frame_line(f, [track(2, -3.0, 2.0, target=True)]) for f in range(25)], name="corridor.tracks.jsonl")
    assert main(["score", str(other), str(path)]) == 0
    captured = capsys.readouterr()
    warnings = [ln for ln in captured.err.splitlines() if ln.startswith("panotrack: warning:")]
    assert any("the annotations are of walk.mp4 but the tracks file is corridor.tracks.jsonl" in w for w in warnings), warnings
    assert any("1 of 4 annotated frames are past the tracks' last frame (24)" in w for w in warnings), warnings
    assert any("never one near the annotated target" in w for w in warnings), warnings
    assert " 0.000 " in captured.out  # the score is still printed, now with the reasons to doubt it
    assert main(["score", str(other), str(path), "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["videos"][0]["warnings"]) == 3
    # the right pair says nothing
    mine = _tracks(tmp_path, [frame_line(f, [track(4, 2.05, 0.0, target=True)]) for f in range(40)], name="walk.tracks.jsonl")
    assert main(["score", str(mine), str(path)]) == 0
    assert "warning" not in capsys.readouterr().err


def test_json_into_a_closed_pipe_ends_quietly(tmp_path, ann):
    import subprocess
    import sys

    t = _tracks(tmp_path, [frame_line(f, [track(4, 2.1, 0.0, target=True)]) for f in range(3)])
    # like `panotrack score ... --json | head -1`: the reader is gone before the output is written
    proc = subprocess.Popen([sys.executable, "-m", "panotrack", "score", str(t), str(ann), "--json", "--sequence"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141
    assert "Traceback" not in err and "BrokenPipe" not in err and err == ""
