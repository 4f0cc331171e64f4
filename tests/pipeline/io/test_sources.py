"""Recorded frame sources: images, videos, folders, and every way they can be bad."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.sources import Frame, open_source

from media import corrupt_jpeg_frame, numbered_frame, truncate, write_mjpg_avi


def test_image_is_one_frame(tmp_path):
    p = tmp_path / "pano.png"
    cv2.imwrite(str(p), numbered_frame(3))
    src = open_source(p)
    frames = list(src)
    assert len(frames) == 1 and isinstance(frames[0], Frame)
    assert frames[0].index == 0 and frames[0].t == 0.0 and frames[0].image.shape == (32, 64, 3)
    assert src.frame_count == 1 and src.skipped == 0


def test_grey_png_becomes_bgr(tmp_path):
    p = tmp_path / "grey.png"
    cv2.imwrite(str(p), np.full((20, 40), 77, np.uint8))
    assert next(iter(open_source(p))).image.shape == (20, 40, 3)


def test_video_frames_indices_times_and_seek(tmp_path):
    p = write_mjpg_avi(tmp_path / "v.avi", [numbered_frame(i) for i in range(12)], fps=10)
    src = open_source(p)
    assert src.frame_count == 12 and src.fps == pytest.approx(10)
    frames = list(src)
    assert [f.index for f in frames] == list(range(12))
    assert frames[5].t == pytest.approx(0.5)
    src.seek(7)
    f = next(src)
    assert f.index == 7 and f.t == pytest.approx(0.7)
    # seeking really moved the stream: frame 7's pixels, not frame 0's
    assert abs(float(f.image.mean()) - float(frames[7].image.mean())) < 3
    src.close()


def test_bad_frame_in_the_middle_is_skipped_and_counted(tmp_path):
    p = corrupt_jpeg_frame(write_mjpg_avi(tmp_path / "v.avi", [numbered_frame(i) for i in range(20)]), 10)
    src = open_source(p)
    frames = list(src)
    assert src.skipped == 1
    assert len(frames) == 19


def test_truncated_video_is_an_input_error(tmp_path):
    p = truncate(write_mjpg_avi(tmp_path / "v.avi", [numbered_frame(i) for i in range(20)]), 0.5)
    with pytest.raises(InputError, match="truncated"):
        list(open_source(p))


def test_truncated_mp4_cannot_be_opened(tmp_path):
    p = tmp_path / "v.mp4"
    writer = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"mp4v"), 10, (64, 32))
    for i in range(10):
        writer.write(numbered_frame(i))
    writer.release()
    truncate(p, 0.5)  # the moov atom lives at the end: gone
    with pytest.raises(InputError, match="v.mp4"):
        open_source(p)


def test_folder_in_name_order_with_a_bad_file(tmp_path):
    for i in (2, 0, 1):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.png"), numbered_frame(i))
    (tmp_path / "f001b.jpg").write_text("not a jpeg")  # sorts between f001 and f002
    (tmp_path / "notes.txt").write_text("ignored")
    src = open_source(tmp_path, fps=5)
    frames = list(src)
    assert [f.index for f in frames] == [0, 1, 3]
    assert frames[2].t == pytest.approx(0.6)
    assert src.skipped == 1 and src.frame_count == 4


def _file(name: str, data: bytes):
    def make(d):
        (d / name).write_bytes(data)
        return d / name

    return make


def _subdir(d):
    (d / "sub").mkdir()
    return d / "sub"


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda d: d / "missing.mp4", "not found"),
        (_file("empty.mp4", b""), "empty"),
        (_file("text.jpg", b"hello, I am text"), "not a readable image"),
        (_file("text.mp4", b"hello, I am text"), "cannot be opened as a video"),
        (_subdir, "no image files"),
    ],
)
def test_bad_inputs_are_one_line_input_errors(tmp_path, make, match):
    path = make(tmp_path)
    with pytest.raises(InputError, match=match) as info:
        list(open_source(path))
    assert "\n" not in str(info.value) and str(path.name) in str(info.value)


def test_folder_of_only_broken_images(tmp_path):
    (tmp_path / "a.jpg").write_text("x")
    (tmp_path / "b.png").write_bytes(b"\x89PNG broken")
    with pytest.raises(InputError, match="none of its 2 image files"):
        list(open_source(tmp_path))


def test_truncated_jpeg_still_decodes_or_errors_cleanly(tmp_path):
    p = tmp_path / "cut.jpg"
    ok, buf = cv2.imencode(".jpg", np.random.default_rng(0).integers(0, 255, (64, 128, 3), dtype=np.uint8))
    p.write_bytes(buf.tobytes()[:40])  # header only
    with pytest.raises(InputError, match="cut.jpg"):
        list(open_source(p))


def test_folder_seek(tmp_path):
    for i in range(5):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), numbered_frame(i))
    src = open_source(tmp_path)
    src.seek(3)
    assert [f.index for f in src] == [3, 4]
    src.seek(10)
    assert list(src) == []
