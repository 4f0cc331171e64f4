"""The parameters the live view lists: every name a session accepts, its real default, and a
one-line description read from pipeline/config.py's own comments."""
from __future__ import annotations

from dataclasses import dataclass

from fastapi.testclient import TestClient

from panotrack.app.server.main import create_app
from panotrack.app.server.sessions.param_catalogue import field_comments, param_catalogue
from panotrack.app.server.settings import Settings
from panotrack.pipeline.config import PanotrackConfig, apply_params, tunable_params


@dataclass(frozen=True)
class Toy:
    """A config section."""

    plain: float = 1.0  # said at the end of its line
    # said above it,
    # over two lines
    above: int = 2
    # --- a divider, not a description ---------------------------------------------------------
    bare: bool = True


def test_a_fields_comment_is_at_the_end_of_its_line_or_right_above_it():
    assert field_comments(Toy) == {"plain": "said at the end of its line", "above": "said above it, over two lines"}


def test_every_tunable_parameter_is_listed_with_its_default_and_a_description():
    cfg = PanotrackConfig()
    listed = {p["name"]: p for p in param_catalogue()}
    for name, (sec, field) in tunable_params(cfg).items():
        p = listed.get(name) or listed.get(field)  # the dotted form is listed only where a name is ambiguous
        assert p is not None, name
        assert p["default"] == getattr(getattr(cfg, sec), field), name
        assert p["description"], f"{name} has no comment in pipeline/config.py"
        apply_params(cfg, {p["name"]: p["default"]})  # the listed name is accepted
    assert listed["score_threshold"]["default"] == 0.25 and listed["score_threshold"]["description"] == "person box confidence"


def test_the_page_gets_the_catalogue_from_api_info(tmp_path):
    s = Settings(data_dirs=(tmp_path,), annotations_dir=tmp_path / "a", open_default_session=False, enable_viser=False)
    with TestClient(create_app(s), base_url="http://127.0.0.1") as c:
        params = c.get("/api/info").json()["params"]
    assert params == [dict(p) for p in param_catalogue()]
