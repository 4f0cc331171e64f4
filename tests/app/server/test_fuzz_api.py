"""The API under a fuzzer: schemathesis generates requests from the app's own OpenAPI schema (valid
and invalid ones, FUZZ_EXAMPLES per route, in-process through ASGI) and every answer must be no
500 and, where the schema describes the answer, match it. A fake processor stands in for the
tracker; the data folder holds one short video (so some names exist) and the default scene is that
video (nothing is rendered)."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.checks import content_type_conformance, not_a_server_error, response_schema_conformance

import panotrack.app.server.sessions.source_open as source_open
from panotrack.app.server.main import create_app

from panel_fixtures import settings_for
from server_support import FakeFactory, write_video

FUZZ_EXAMPLES = 12  # per route and method, in each of the two tests (CI stays fast)
CHECKS = [not_a_server_error, response_schema_conformance, content_type_conformance]

# schemathesis reads the schema when the module is collected, so the app exists by then; its
# lifespan (sessions, panel) runs for the module's tests only (the fixture below)
_TMP = Path(tempfile.mkdtemp(prefix="panotrack-fuzz-"))
# schemathesis's in-process client says Host: testserver (the Host check has its own tests)
_SETTINGS = settings_for(_TMP, max_sessions=4, allowed_hosts=("testserver",))
_VIDEO = write_video(_SETTINGS.data_dirs[0] / "short.avi", n=6)
APP = create_app(_SETTINGS, processor_factory=FakeFactory())
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def running_app():
    mp = pytest.MonkeyPatch()
    mp.setattr(source_open, "default_scene", lambda cache=None: (_VIDEO, None))
    try:
        with TestClient(APP, base_url="http://127.0.0.1") as c:
            r = c.post("/api/sessions", json={"source": "short.avi", "autoplay": False})
            assert r.status_code == 201, r.text
            APP.state.fuzz_session = r.json()["id"]
            yield APP
    finally:
        mp.undo()
        shutil.rmtree(_TMP, ignore_errors=True)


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
        sessions = APP.state.sessions
        if APP.state.fuzz_session not in {x.id for x in sessions.list()}:  # a fuzzed DELETE took it
            APP.state.fuzz_session = sessions.create(source_open.open_source_spec("short.avi", _SETTINGS),
                                                     autoplay=False).id
        params["session_id"] = APP.state.fuzz_session
    response = case.call()
    case.validate_response(response, checks=CHECKS)
