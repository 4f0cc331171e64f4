"""Issue 16's probe of the server, item by item: each reproduction that once gave a 500, a dying
session, a corrupt document or a cross-site action now gives a 4xx naming the field (or is
refused at the door), and the server goes on answering."""
from __future__ import annotations

import json
import logging
import threading

import pytest
from fastapi.testclient import TestClient

from panotrack.app.server.security.auth import RedactToken
from panotrack.app.server.main import create_app
from panotrack.app.server.settings import Settings
from panotrack.pipeline.errors import InputError

from panel_fixtures import doc_with, make_video, person, settings_for
from server_support import FakeFactory, FakeProcessor, extra_threads, wait_until, write_video

LOOPBACK = "http://127.0.0.1"


@pytest.fixture(scope="module")
def clip_bytes(tmp_path_factory) -> bytes:
    return make_video(tmp_path_factory.mktemp("v") / "clip.mp4").read_bytes()


def client_for(tmp_path, factory=None, **kw) -> TestClient:
    settings = settings_for(tmp_path, **kw)
    write_video(settings.data_dirs[0] / "short.avi", n=8)
    return TestClient(create_app(settings, processor_factory=factory or FakeFactory()), base_url=LOOPBACK)


@pytest.fixture
def api(tmp_path, clip_bytes):
    with client_for(tmp_path) as c:
        (tmp_path / "data" / "clip.mp4").write_bytes(clip_bytes)
        yield c, tmp_path


def raw(c, method, url, text, **headers):
    """A body sent as it is (NaN literals, deep nesting: what json= would refuse to encode)."""
    return c.request(method, url, content=text.encode(), headers={"content-type": "application/json", **headers})


# -- 1. a range on every run-time parameter; a deleted session stops ----------------------------


@pytest.mark.parametrize("params", [{"threads": 100000}, {"tile_count": 0}, {"score_threshold": -1}, {"nms_iou": -3},
                                    {"confirm_after": -1}, {"sigma_alpha": 0}, {"association": "nope"}, {"rule": "nope"}])
def test_create_refuses_out_of_range_params_and_makes_no_session(api, params):
    c, _ = api
    r = c.post("/api/sessions", json={"source": "short.avi", "autoplay": False, "params": params})
    assert r.status_code == 400 and next(iter(params)) in r.json()["detail"], r.text
    assert c.get("/api/sessions").json() == []


def test_patch_refuses_zero_tiles_and_nan(api):
    c, _ = api
    sid = c.post("/api/sessions", json={"source": "short.avi", "autoplay": False}).json()["id"]
    assert c.patch(f"/api/sessions/{sid}/config", json={"params": {"tile_count": 0}}).status_code == 400
    r = raw(c, "PATCH", f"/api/sessions/{sid}/config", '{"params": {"score_threshold": NaN}}')
    assert r.status_code == 422 and "score_threshold" in r.text
    assert c.get(f"/api/sessions/{sid}").json()["params"] == {}


class Stuck(FakeProcessor):
    """A frame that takes as long as the test says (onnxruntime with too many threads, a huge tile)."""

    release = threading.Event()

    def process(self, frame, index, t):
        Stuck.release.wait(30)
        return super().process(frame, index, t)


def test_a_deleted_session_stops_its_threads_or_says_it_could_not(tmp_path, monkeypatch):
    import panotrack.app.server.sessions.session as session_mod

    monkeypatch.setattr(session_mod, "CLOSE_TIMEOUT_S", 0.5)
    before = {t.ident for t in threading.enumerate()}
    Stuck.release.clear()
    factory = FakeFactory(kind=Stuck)
    with client_for(tmp_path, factory) as c:
        sid = c.post("/api/sessions", json={"source": "short.avi"}).json()["id"]
        wait_until(lambda: factory.made, what="the processor")
        sess = c.app.state.sessions.get(sid)
        r = c.delete(f"/api/sessions/{sid}")
        assert r.status_code == 202 and "still finishing a frame" in r.json()["detail"]
        assert c.get(f"/api/sessions/{sid}").status_code == 404  # gone from the list at once
        Stuck.release.set()  # the frame ends: the worker releases what it held itself
        wait_until(lambda: not sess.alive, what="the worker to end")
        wait_until(lambda: sess._processor is None, what="the model session to be released")
        assert sess.results() == [] and sess.shown is None
        # a session whose frames are quick stops within the bound: 204
        sid = c.post("/api/sessions", json={"source": "short.avi"}).json()["id"]
        assert c.delete(f"/api/sessions/{sid}").status_code == 204
    assert extra_threads(before) == []


# -- 2. NaN / Infinity never in a document; an unreadable document does not block the panel -----


def test_nan_in_an_annotation_save_is_a_422_and_never_reaches_the_file(api):
    c, tmp = api
    body = json.dumps(doc_with([person(0, position=[1.0, 1.0])])).replace("[1.0, 1.0]", "[NaN, 1]")
    r = raw(c, "PUT", "/api/annotations/clip.mp4", body)
    assert r.status_code == 422 and "NaN" in r.json()["detail"], r.text
    assert not (tmp / "annotations" / "clip.json").exists()
    assert c.get("/api/annotations/clip.mp4").status_code == 200
    for literal in ("Infinity", "-Infinity"):
        assert raw(c, "PUT", "/api/annotations/clip.mp4", body.replace("NaN", literal)).status_code == 422


def test_an_unreadable_document_is_reported_with_its_path_and_the_video_list_still_works(api):
    c, tmp = api
    (tmp / "annotations").mkdir(exist_ok=True)
    (tmp / "annotations" / "clip.json").write_text('{"images": [], "annotations": [], "camera": {"height_m": NaN}}')
    r = c.get("/api/annotations/clip.mp4")
    assert r.status_code == 409 and "annotations/clip.json" in r.json()["detail"], r.text
    r = c.put("/api/annotations/clip.mp4", json=doc_with([person(0)], version=0))
    assert r.status_code == 409  # never overwritten
    assert "NaN" in (tmp / "annotations" / "clip.json").read_text()
    listed = c.get("/api/videos")
    assert listed.status_code == 200 and "clip.mp4" in [v["name"] for v in listed.json()["videos"]]


# -- 3. the 26 distinct 500s ----------------------------------------------------------------------


@pytest.mark.parametrize("change", [
    {"position": ["a", "b"]}, {"neck_height": "abc"}, {"id": "abc"}, {"track_id": 1e300},  # 10: track_id 1e300
    {"position": [1e308, 0]}, {"neck_height": 50},
])
def test_bad_annotation_fields_are_422_naming_the_field(api, change):
    c, tmp = api
    r = c.put("/api/annotations/clip.mp4", json=doc_with([person(0, **change)]))
    assert r.status_code == 422 and next(iter(change)) in r.json()["detail"], r.text
    assert not (tmp / "annotations" / "clip.json").exists()


@pytest.mark.parametrize("camera, field", [({"height_m": -1}, "height_m"), ({"height_m": 0}, "height_m"),
                                           ({"fov_h_deg": 0}, "fov_h_deg"), ({"ankle_height_m": 5}, "ankle_height_m"),
                                           ({"height_m": "abc"}, "height_m")])
def test_annotation_camera_values_have_physical_ranges(api, camera, field):
    c, _ = api
    r = c.put("/api/annotations/clip.mp4", json=doc_with([person(0)], camera=camera))
    assert r.status_code == 422 and field in r.json()["detail"], r.text


def test_image_time_must_be_a_number_and_deep_nesting_is_a_422(api):
    c, _ = api
    d = doc_with([person(0)])
    d["images"][0]["t"] = "abc"
    assert c.put("/api/annotations/clip.mp4", json=d).status_code == 422
    deep = '{"version": 0, "images": [], "annotations": [], "x": ' + "[" * 100_000 + "]" * 100_000 + "}"
    r = raw(c, "PUT", "/api/annotations/clip.mp4", deep)
    assert r.status_code == 422 and "deeply" in r.json()["detail"]
    r = raw(c, "POST", "/api/sessions", '{"source": ' + "[" * 100_000 + "]" * 100_000 + "}")
    assert 400 <= r.status_code < 500


@pytest.mark.parametrize("body", ['{"action": "seek", "value": NaN}', '{"action": "seek", "value": Infinity}',
                                  '{"action": "seek", "value": 1e999}', '{"action": "step", "value": NaN}',
                                  '{"action": "step", "value": -Infinity}', '{"action": "step", "value": 1e300}'])
def test_control_values_must_be_finite(api, body):
    c, _ = api
    sid = c.post("/api/sessions", json={"source": "short.avi", "autoplay": False}).json()["id"]
    r = raw(c, "POST", f"/api/sessions/{sid}/control", body)
    assert r.status_code == 422 and "value" in r.text, r.text
    assert c.get(f"/api/sessions/{sid}").json()["state"] != "error"


def test_params_1e999_is_a_422(api):
    c, _ = api
    r = raw(c, "POST", "/api/sessions", '{"source": "short.avi", "params": {"tile_count": 1e999}}')
    assert r.status_code == 422 and "tile_count" in r.text


def test_names_over_255_bytes_are_4xx(api):
    c, tmp = api
    assert c.post("/api/sessions", json={"source": "x" * 5000}).status_code == 422  # max_length of the model
    assert c.post("/api/sessions", json={"source": "x" * 300}).status_code == 403
    long = "v" * 300 + ".mp4"
    for r in (c.get(f"/api/videos/{long}"), c.get(f"/api/annotations/{long}"),
              c.put(f"/api/annotations/{long}", json=doc_with([]))):
        assert 400 <= r.status_code < 500, r.text


def test_a_legal_250_byte_file_name_does_not_break_the_video_list(api):
    c, tmp = api
    (tmp / "data" / ("n" * 246 + ".mp4")).write_bytes(b"not really a video")
    r = c.get("/api/videos")
    assert r.status_code == 200 and "clip.mp4" in [v["name"] for v in r.json()["videos"]]


def test_unicode_and_crlf_names_export_with_rfc6266_filenames(api, clip_bytes):
    c, tmp = api
    from urllib.parse import quote, unquote

    for name in ("vidéo 测试 🎥.mp4", "cr\r\nlf.mp4"):
        (tmp / "data" / name).write_bytes(clip_bytes)
        q = quote(name, safe="")  # as the panel's encodeURIComponent sends it
        assert c.put(f"/api/annotations/{q}", json=doc_with([person(0)])).status_code == 200
        for fmt in ("csv", "coco"):
            r = c.get(f"/api/annotations/{q}/export/{fmt}")
            assert r.status_code == 200, r.text
            cd = r.headers["content-disposition"]
            assert "filename*=UTF-8''" in cd and "\r" not in cd and "\n" not in cd
    assert unquote(cd.split("filename*=UTF-8''")[1]) == "cr\r\nlf.coco.json"


def test_serve_refuses_an_annotations_file_at_start(tmp_path):
    (tmp_path / "ann.json").write_text("{}")
    with pytest.raises(InputError, match="is a file, not a folder"):
        Settings(data_dirs=(tmp_path,), annotations_dir=tmp_path / "ann.json")


def test_an_unexpected_error_is_one_json_500_with_a_request_id_logged_once(api, caplog):
    c, _ = api

    def boom():
        raise RuntimeError("a bug")

    c.app.router.add_api_route("/api/boom", boom)
    c.app.router.routes.insert(0, c.app.router.routes.pop())  # before the static mount at "/"
    with caplog.at_level(logging.ERROR, logger="panotrack.server"):
        r = c.get("/api/boom")
    assert r.status_code == 500
    rid = r.json()["request_id"]
    assert r.headers["x-request-id"] == rid and rid in r.json()["detail"]
    logged = [rec for rec in caplog.records if rid in rec.getMessage()]
    assert len(logged) == 1 and logged[0].exc_info is not None
    assert c.get("/api/info").status_code == 200  # and the server goes on


# -- 5. cross-site control --------------------------------------------------------------------------


def test_a_foreign_host_header_is_refused(api):
    c, _ = api
    r = c.get("/api/info", headers={"host": "evil.example:8000"})
    assert r.status_code == 400 and "allowed-host" in r.json()["detail"]
    for ok in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000"):
        assert c.get("/api/info", headers={"host": ok}).status_code == 200, ok


def test_allowed_host_adds_a_name(tmp_path):
    with client_for(tmp_path, allowed_hosts=("robot.lan",)) as c:
        assert c.get("/api/info", headers={"host": "robot.lan:8000"}).status_code == 200
        assert c.get("/api/info", headers={"host": "other.lan"}).status_code == 400


def test_cross_origin_state_changes_and_websockets_are_refused(api):
    c, _ = api
    evil = {"origin": "http://evil.example"}
    r = c.post("/api/sessions", json={"source": "short.avi"}, headers=evil)
    assert r.status_code == 403 and c.get("/api/sessions").json() == []
    r = c.post("/api/videos/clip.mp4/track", headers=evil)
    assert r.status_code == 403
    from starlette.websockets import WebSocketDisconnect

    for path in ("/ws/tracks", "/viser/ws"):
        with pytest.raises(WebSocketDisconnect):
            with c.websocket_connect(f"ws://127.0.0.1{path}", headers=evil) as ws:
                ws.receive_text()
    # the page's own origin passes
    own = {"origin": "http://127.0.0.1"}
    assert c.post("/api/sessions", json={"source": "short.avi", "autoplay": False}, headers=own).status_code == 201


def test_a_form_encoded_post_is_refused_before_it_starts_a_job(api):
    c, tmp = api
    r = c.post("/api/videos/clip.mp4/track", content=b"a=1", headers={"content-type": "application/x-www-form-urlencoded"})
    assert r.status_code == 415
    r = c.post("/api/videos/clip.mp4/track", content=b"x", headers={"content-type": "text/plain"})
    assert r.status_code == 415
    assert c.get("/api/videos/clip.mp4/track").json() == {"state": "idle"}
    assert not (tmp / "annotations" / "clip.tracks.jsonl").exists()


def test_network_sources_need_allow_sources(tmp_path):
    for spec in ("rtsp://10.0.0.1/stream", "http://10.0.0.1/video.mjpg", "udp://0.0.0.0:5000", "tcp://10.0.0.1:5000",
                 "https://10.0.0.1/v.m3u8", "/dev/video0", "/dev/video7", "0"):
        with client_for(tmp_path) as c:
            r = c.post("/api/sessions", json={"source": spec})
            assert r.status_code == 403 and "--allow-sources" in r.json()["detail"], (spec, r.text)


# -- 6. the token -------------------------------------------------------------------------------------


def test_the_token_is_redacted_in_access_logs():
    rec = logging.LogRecord("uvicorn.access", logging.INFO, "", 0, '%s - "%s %s HTTP/%s" %d',
                            ("127.0.0.1:5", "GET", "/api/info?a=1&token=s3cret&b=2", "1.1", 200), None)
    RedactToken().filter(rec)
    assert "s3cret" not in rec.getMessage() and "token=***&b=2" in rec.getMessage()


def test_the_token_cookie_is_set_once_and_then_enough(tmp_path):
    settings = settings_for(tmp_path, token="s3cret")
    with TestClient(create_app(settings, processor_factory=FakeFactory()), base_url=LOOPBACK) as c:
        assert c.get("/api/info").status_code == 401
        r = c.get("/api/info?token=s3cret")
        assert r.status_code == 200 and "HttpOnly" in r.headers["set-cookie"]
        assert c.get("/api/info").status_code == 200  # the cookie from now on


# -- 10. body limits -----------------------------------------------------------------------------------


def test_session_bodies_have_a_limit(api):
    c, _ = api
    big = json.dumps({"source": "short.avi", "image_topic": "x" * (2 * 1024 * 1024)})
    r = raw(c, "POST", "/api/sessions", big)
    assert r.status_code == 413
    assert c.get("/api/sessions").json() == []


def test_a_wildcard_bind_answers_any_address_and_the_machines_names_but_no_other_name(tmp_path):
    import socket

    names = Settings(host="0.0.0.0", token="t", data_dirs=(tmp_path,), annotations_dir=tmp_path / "a").allowed_host_names()
    assert "192.168.1.20" in names and "::1" in names and socket.gethostname().lower() in names
    assert f"{socket.gethostname().lower()}.local" in names and "evil.example" not in names
    loop = Settings(data_dirs=(tmp_path,), annotations_dir=tmp_path / "a").allowed_host_names()
    assert "192.168.1.20" not in loop and "localhost" in loop


def test_the_parameter_list_says_each_range(api):
    c, _ = api
    params = {p["name"]: p for p in c.get("/api/info").json()["params"]}
    assert params["threads"]["range"].startswith("[0, ") and "cores" in params["threads"]["range"]
    assert params["score_threshold"]["range"] == "[0, 1]" and params["association"]["range"] == "'gnn' | 'greedy'"
    assert all(p["range"] for p in params.values()), [n for n, p in params.items() if not p["range"]]
