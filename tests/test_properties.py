"""Property tests (hypothesis) of what reads a client's JSON: the annotation validator, the
`params` of a session and the `/control` model. For any JSON value at all -- NaN, infinities,
huge integers, wrong types, deep lists -- each either accepts it, and then what it made is within
its ranges and writes back as standard JSON, or refuses it with the one error type the callers
turn into a 4xx (InputError, pydantic's ValidationError). Nothing else escapes."""
from __future__ import annotations

import json
import math

import pydantic
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from panotrack.pipeline.config import PanotrackConfig, apply_params, check_config, tunable_params
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.annotations import parse_annotations

PROPERTY_EXAMPLES = 200

scalars = st.none() | st.booleans() | st.integers(min_value=-(2**70), max_value=2**70) \
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
json_values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                           max_leaves=20)
numbers = st.integers(min_value=-(2**64), max_value=2**64) | st.floats(allow_nan=True, allow_infinity=True)
# near-valid values reach the deeper checks: a number where a number goes, sometimes not
loose_number = numbers | json_values


def _person():
    return st.fixed_dictionaries({
        "image_id": st.sampled_from([0, 1, 2]) | loose_number,
        "track_id": st.integers(min_value=0, max_value=5) | loose_number,
        "keypoints": st.lists(st.sampled_from([0, 1, 2, 100.0, 639.5, 320]) | loose_number, min_size=9, max_size=9) | json_values,
    }, optional={
        "id": loose_number, "is_target": st.booleans() | json_values, "position": st.lists(loose_number, max_size=3) | json_values,
        "neck_height": loose_number, "keyframe": json_values, "out_of_view": json_values,
    })


def _document():
    image = st.fixed_dictionaries({"id": st.sampled_from([0, 1, 2]) | loose_number,
                                   "width": st.just(640) | loose_number, "height": st.just(320) | loose_number},
                                  optional={"t": loose_number})
    camera = st.fixed_dictionaries({}, optional={k: loose_number for k in ("fov_h_deg", "fov_v_deg", "height_m", "ankle_height_m")})
    return st.fixed_dictionaries({"images": st.lists(image, max_size=3), "annotations": st.lists(_person(), max_size=3)},
                                 optional={"version": loose_number, "camera": camera | json_values,
                                           "target_track_id": loose_number, "video": json_values})


def _finite_everywhere(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_finite_everywhere(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(_finite_everywhere(v) for v in obj)
    return True


@settings(max_examples=PROPERTY_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_document() | json_values)
def test_the_annotation_validator_accepts_within_ranges_or_says_why(doc):
    try:
        parsed = parse_annotations(doc, "body")
    except InputError as exc:
        assert str(exc).startswith("body") and "\n" not in str(exc)
        return
    out = parsed.to_json()
    text = json.dumps(out, allow_nan=False)  # never a NaN literal on disk
    again = parse_annotations(json.loads(text), "again").to_json()
    assert again == out  # what is saved reads back the same
    c = parsed.camera
    assert 0 < c.fov_h_deg <= 360 and 0 < c.fov_v_deg <= 180 and 0 <= c.ankle_height_m < c.height_m <= 10
    for a in parsed.annotations:
        assert 0 <= a.track_id <= 2**53


PARAM_NAMES = sorted(tunable_params())


@settings(max_examples=PROPERTY_EXAMPLES, deadline=None)
@given(st.dictionaries(st.sampled_from(PARAM_NAMES) | st.text(max_size=10), numbers | scalars | json_values, max_size=4)
       | json_values)
def test_params_give_a_config_within_every_range_or_an_input_error(params):
    try:
        cfg = apply_params(PanotrackConfig(), params)
    except InputError as exc:
        assert str(exc).startswith("params") and "\n" not in str(exc)
        return
    check_config(cfg)  # every section, every field in its range
    import dataclasses

    assert _finite_everywhere(dataclasses.asdict(cfg))


@settings(max_examples=PROPERTY_EXAMPLES, deadline=None)
@given(st.fixed_dictionaries({"action": st.sampled_from(["play", "pause", "step", "seek", "speed", "loop", "activate"])
                              | json_values}, optional={"value": numbers | json_values}) | json_values)
def test_the_control_model_takes_only_finite_bounded_values(body):
    from panotrack.app.server.sessions.sessions_api import SessionConfig, SessionControl, SessionCreate

    try:
        ctl = SessionControl.model_validate(body)
    except pydantic.ValidationError:
        pass
    else:
        assert ctl.value is None or (math.isfinite(ctl.value) and abs(ctl.value) <= 1e9)
    for model in (SessionCreate, SessionConfig):
        try:
            m = model.model_validate(body)
        except pydantic.ValidationError:
            continue
        assert _finite_everywhere(m.model_dump())


@pytest.fixture(scope="module")
def live_client(tmp_path_factory):
    from fastapi.testclient import TestClient

    from panotrack.app.server.main import create_app

    from panel_fixtures import settings_for
    from server_support import FakeFactory, write_video

    s = settings_for(tmp_path_factory.mktemp("props"))
    write_video(s.data_dirs[0] / "short.avi", n=6)
    with TestClient(create_app(s, processor_factory=FakeFactory()), base_url="http://127.0.0.1") as c:
        sid = c.post("/api/sessions", json={"source": "short.avi", "autoplay": False}).json()["id"]
        yield c, sid


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(body=st.fixed_dictionaries({"action": st.sampled_from(["step", "seek", "speed", "loop", "play", "pause"])},
                                  optional={"value": numbers | json_values}),
       params=st.dictionaries(st.sampled_from(PARAM_NAMES), numbers | scalars, max_size=3))
def test_control_and_params_over_http_never_answer_500(live_client, body, params):
    c, sid = live_client
    text = json.dumps(body)  # NaN / Infinity go out as the literals a careless client sends
    r = c.post(f"/api/sessions/{sid}/control", content=text, headers={"content-type": "application/json"})
    assert r.status_code < 500, r.text
    r = c.patch(f"/api/sessions/{sid}/config", content=json.dumps({"params": params}), headers={"content-type": "application/json"})
    assert r.status_code < 500, r.text
    assert c.get(f"/api/sessions/{sid}").json()["state"] != "error"
