"""The API under a fuzzer: schemathesis generates requests from the app's own OpenAPI schema (valid
and invalid ones, FUZZ_EXAMPLES per route, in-process through ASGI) and every answer must be no
500 and match the schema of its status code. A fake processor stands in for the tracker; the data
folder holds one short video (so some names exist) and the default scene is that video (nothing is
rendered).

The schema check is worth something only if the schema says something: every operation declares
a model with fields for its answers (or a media type other than JSON) and ErrorBody for its
refusals, and an answer off its model fails the check (a document handed on as written: the
schema check; an answer the server assembles: FastAPI's own check, a 500).
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import content_type_conformance, not_a_server_error, response_schema_conformance
from schemathesis.python import asgi

import panotrack.app.server.sessions.source_open as source_open
from panotrack.app.server.main import create_app

from panel_fixtures import settings_for
from server_support import FakeFactory, write_video

FUZZ_EXAMPLES = 12  # per route and method, in each of the two tests (CI stays fast)
CHECKS = [not_a_server_error, response_schema_conformance, content_type_conformance]

# schemathesis reads the schema when the module is collected, so the app exists by then
_TMP = Path(tempfile.mkdtemp(prefix="panotrack-fuzz-"))
# schemathesis's in-process client says Host: testserver (the Host check has its own tests)
_SETTINGS = settings_for(_TMP, max_sessions=4, allowed_hosts=("testserver",))
_VIDEO = write_video(_SETTINGS.data_dirs[0] / "short.avi", n=6)
APP = create_app(_SETTINGS, processor_factory=FakeFactory())
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def scene_is_the_short_video():
    mp = pytest.MonkeyPatch()
    mp.setattr(source_open, "default_scene", lambda cache=None: (_VIDEO, None))
    try:
        yield
    finally:
        mp.undo()
        shutil.rmtree(_TMP, ignore_errors=True)


def existing_session() -> str:
    """A session of the app as the next `case.call()` reaches it. schemathesis runs the app's
    lifespan once per test (its first call starts it, the test's end stops it), so the session is
    made in that lifespan, started here if no call has yet."""
    with asgi.get_client(APP):
        sessions = APP.state.sessions
        if getattr(APP.state, "fuzz_session", None) not in {x.id for x in sessions.list()}:
            APP.state.fuzz_session = sessions.create(source_open.open_source_spec("short.avi", _SETTINGS), autoplay=False).id
    return APP.state.fuzz_session


@schema.parametrize()
@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_no_route_answers_500_or_off_its_schema(case):
    response = case.call()
    case.validate_response(response, checks=CHECKS)


@schema.parametrize()
@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_no_route_answers_500_on_existing_resources(case):
    """The same with the path naming what exists (the video, a running session), so that the
    generated bodies and queries reach the routes' own validation instead of a 404."""
    params = case.path_parameters or {}
    if "name" in params:
        params["name"] = "short.avi"
    if "session_id" in params:
        params["session_id"] = existing_session()
    response = case.call()
    case.validate_response(response, checks=CHECKS)


# -- the schema check means something ------------------------------------------------------------

GUARD_CODES = ("400", "401", "403", "413", "415")


def resolved(spec: dict, s: dict) -> dict:
    return spec["components"]["schemas"][s["$ref"].rsplit("/", 1)[1]] if "$ref" in s else s


def described(spec: dict, s: dict) -> bool:
    """A schema that says something: an object with properties, a list of such, or a choice of
    them (not `{}` nor a bare "an object")."""
    s = resolved(spec, s)
    if "anyOf" in s or "oneOf" in s:
        return all(described(spec, x) for x in s.get("anyOf", s.get("oneOf")))
    if s.get("type") == "array":
        return described(spec, s.get("items", {}))
    return s.get("type") == "object" and bool(s.get("properties"))


def test_every_operation_declares_its_answers_and_refusals():
    spec = APP.openapi()
    operations = [(path, method, op) for path, ops in spec["paths"].items() for method, op in ops.items()]
    assert len(operations) >= 30
    for path, method, op in operations:
        where = f"{method.upper()} {path}"
        ok = {code: r for code, r in op["responses"].items() if code.startswith("2")}
        assert ok, where
        for code, r in ok.items():
            content = r.get("content", {})
            assert bool(content) == (code != "204"), where
            for media_type, body in content.items():
                if media_type == "application/json":
                    assert described(spec, body["schema"]), (where, code, body)
                else:  # JPEG, zip, JSONL, CSV, HTML: the bytes or text of that type
                    assert body["schema"]["type"] == "string", (where, media_type)
        for code in (c for c in op["responses"] if c[0] in "45" and c != "422"):  # 422: HTTPValidationError
            body = resolved(spec, op["responses"][code]["content"]["application/json"]["schema"])
            assert body["required"][0] == "detail" and body["properties"]["detail"]["type"] == "string", (where, code)
        assert all(code in op["responses"] for code in GUARD_CODES), where
    # a route's own refusals beside them (a few by hand)
    assert {"404", "409"} <= set(spec["paths"]["/api/sessions/{session_id}/target"]["post"]["responses"])
    assert {"404", "409", "413"} <= set(spec["paths"]["/api/annotations/{name}"]["put"]["responses"])
    assert "503" in spec["paths"]["/api/sessions/{session_id}/recording.viser"]["get"]["responses"]


def test_the_schema_check_fails_a_document_handed_on_off_its_schema(monkeypatch):
    """The annotation document is handed on as written (no re-validation): when it drifts from its
    model, the fuzz test's response-schema check is what says so."""
    from schemathesis.core.failures import FailureGroup

    from panotrack.pipeline.io.annotations import AnnotationSet

    case = schema["/api/annotations/{name}"]["GET"].Case(path_parameters={"name": "short.avi"})
    case.validate_response(case.call(), checks=CHECKS)  # the real answer is on its schema
    written = AnnotationSet.to_json
    monkeypatch.setattr(AnnotationSet, "to_json", lambda self: {k: v for k, v in written(self).items() if k != "camera"})
    response = case.call()
    assert response.status_code == 200
    with pytest.raises(FailureGroup, match="camera"):
        case.validate_response(response, checks=CHECKS)


def test_an_assembled_answer_off_its_model_is_an_error_the_fuzzer_sees(monkeypatch):
    """Answers the server assembles are checked against their model by FastAPI itself: an extra
    field is a logged 500 (never sent), which the fuzzer's first check refuses."""
    from schemathesis.core.failures import FailureGroup

    import panotrack.app.server.sessions.sessions_api as sessions_api

    case = schema["/api/sessions/{session_id}/tracks/{track_id}/history"]["GET"].Case(
        path_parameters={"session_id": existing_session(), "track_id": 1})
    case.validate_response(case.call(), checks=CHECKS)
    history = sessions_api.track_history
    monkeypatch.setattr(sessions_api, "track_history", lambda results, tid: {**history(results, tid), "speed": []})
    response = case.call()
    assert response.status_code == 500, response.text
    with pytest.raises(FailureGroup):
        case.validate_response(response, checks=CHECKS)


def test_the_existing_session_is_the_one_the_calls_reach():
    """A control of the second fuzz test: the session it names is found (not a 404)."""
    case = schema["/api/sessions/{session_id}"]["GET"].Case(path_parameters={"session_id": existing_session()})
    assert case.call().status_code == 200
