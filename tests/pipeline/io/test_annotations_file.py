"""Reading annotation files: every unreadable file is one clear error naming it."""
import pytest

from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.annotations import load_annotations


@pytest.mark.parametrize(
    "make,message",
    [
        (lambda p: p.write_bytes(b"\xff\xfe\x00binary"), "not a text file"),
        (lambda p: p.mkdir(), "is a folder"),
        (lambda p: p.write_text("   \n"), "empty"),
        (lambda p: p.write_text("{not json"), "not valid JSON"),
        (lambda p: p.write_text('{"images": []}'), "missing field 'annotations'"),
        (lambda p: None, "not found"),
    ],
)
def test_unreadable_annotation_files(tmp_path, make, message):
    path = tmp_path / "clip.json"
    make(path)
    with pytest.raises(InputError, match=message) as err:
        load_annotations(path)
    assert str(path) in str(err.value)
