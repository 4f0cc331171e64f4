"""Handing the target over (POST /api/sessions/{id}/target), and changes that act on the frame
shown: a recorded session shown at an earlier frame goes back there and tracks again, from a
checkpoint of the processor's state, so the frames after it follow the operator's choice.

The processor is a stand-in with two people (ids 1 and 2, the target 1 until handed over) and a
`steps` counter in its state: how many frames its state's history holds. After a going back to
frame n, frame n + 1 must have n + 2 steps; a processor that merely carried on would have more.
"""
from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from panotrack.app.server.main import create_app
from panotrack.app.server.sessions.recorded_session import CHECKPOINT_EVERY
from panotrack.app.server.settings import Settings

from server_support import FakeFactory, HandOverFake, wait_until, write_video

FRAMES = 60


@pytest.fixture()
def client(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    write_video(data / "walk.avi", n=FRAMES)
    s = Settings(data_dirs=(data,), annotations_dir=tmp_path / "ann", open_default_session=False, enable_viser=False)
    factory = FakeFactory(kind=HandOverFake)
    with TestClient(create_app(s, processor_factory=factory), base_url="http://127.0.0.1") as c:
        yield c, factory


def info_when(c, sid, pred, what):
    return wait_until(lambda: (lambda j: j if pred(j) else None)(c.get(f"/api/sessions/{sid}").json()), 10, what=what)


def lines(c, sid):
    return [json.loads(x) for x in c.get(f"/api/sessions/{sid}/tracks.jsonl").text.splitlines()]


def test_hand_over_at_the_newest_frame_applies_to_the_next_frames_and_the_jsonl(client):
    c, factory = client
    sid = c.post("/api/sessions", json={"source": "walk.avi", "autoplay": False}).json()["id"]
    info_when(c, sid, lambda j: j["frame"] == 0, "first frame")
    c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 5})
    info_when(c, sid, lambda j: j["frame"] == 5, "frame 5")
    r = c.post(f"/api/sessions/{sid}/target", json={"track_id": 2})
    assert r.status_code == 200 and r.json()["handover"] == {"track_id": 2, "after_frame": 5}
    c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 9})
    info_when(c, sid, lambda j: j["frame"] == 9, "frame 9")
    got = lines(c, sid)
    assert [x["target_id"] for x in got] == [1] * 6 + [2] * 4
    assert got[6]["target_handover"] == {"from": 1, "to": 2}
    assert all("target_handover" not in x for x in got[:6] + got[7:])
    assert [t["id"] for t in got[7]["tracks"] if t["is_target"]] == [2]
    assert [x["steps"] for x in got] == list(range(1, 11))  # nothing tracked twice
    # the seek bar's timeline marks it
    events = c.get(f"/api/sessions/{sid}/timeline").json()["events"]
    assert {"frame": 6, "kind": "handover", "from": 1, "to": 2} in events
    # released: no target from the next frame on
    assert c.post(f"/api/sessions/{sid}/target", json={"track_id": None}).status_code == 200
    c.post(f"/api/sessions/{sid}/control", json={"action": "step"})
    info_when(c, sid, lambda j: j["frame"] == 10, "frame 10")
    assert lines(c, sid)[10]["target_id"] is None and lines(c, sid)[10]["target_handover"] == {"from": 2, "to": None}


def test_hand_over_at_an_earlier_frame_tracks_again_from_there(client):
    c, factory = client
    sid = c.post("/api/sessions", json={"source": "walk.avi", "realtime": False}).json()["id"]
    info_when(c, sid, lambda j: j["state"] == "ended", "the end")
    assert len(lines(c, sid)) == FRAMES
    back = CHECKPOINT_EVERY + 7  # past a checkpoint: restored from it, then 7 frames run again
    c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": back})
    info_when(c, sid, lambda j: j["frame"] == back, "seek back")
    assert c.post(f"/api/sessions/{sid}/target", json={"track_id": 2}).status_code == 200
    info = info_when(c, sid, lambda j: j["cached"] == back + 1 and j["state"] == "paused", "the frames after it dropped")
    assert any(e["state"] == "retracking" and e["message"] == f"re-tracking from frame {back + 1}" for e in info["events"])
    c.post(f"/api/sessions/{sid}/control", json={"action": "play"})
    info_when(c, sid, lambda j: j["state"] == "ended", "the end again")
    got = lines(c, sid)
    assert [x["frame"] for x in got] == list(range(FRAMES))
    assert [x["target_id"] for x in got] == [1] * (back + 1) + [2] * (FRAMES - back - 1)
    assert got[back + 1]["target_handover"] == {"from": 1, "to": 2}
    assert [x["steps"] for x in got] == list(range(1, FRAMES + 1))  # the state went back: one history


def test_new_settings_track_the_frame_shown_again_and_earlier_frames_say_theirs(client):
    c, factory = client
    sid = c.post("/api/sessions", json={"source": "walk.avi", "realtime": False, "strategy": "tiles"}).json()["id"]
    info_when(c, sid, lambda j: j["state"] == "ended", "the end")
    c.post(f"/api/sessions/{sid}/control", json={"action": "seek", "value": 10})
    info_when(c, sid, lambda j: j["frame"] == 10, "seek back")
    r = c.patch(f"/api/sessions/{sid}/config", json={"strategy": "roi", "params": {"score_threshold": 0.4}})
    assert r.status_code == 200
    info = info_when(c, sid, lambda j: j["cached"] == 11 and j["state"] == "paused", "frame 10 tracked again")
    got = lines(c, sid)
    assert [x["strategy"] for x in got] == ["tiles"] * 10 + ["roi"]  # the frame shown agrees with the controls
    assert got[10]["steps"] == 11
    assert info["settings_runs"] == [[0, 9, 0], [10, 10, 1]]
    assert info["settings"][1] == {"strategy": "roi", "params": {"score_threshold": 0.4}, "from_frame": 10}
    assert factory.made[0].params == {"score_threshold": 0.4}


def test_hand_over_mistakes_are_422_naming_the_field(client):
    c, _ = client
    sid = c.post("/api/sessions", json={"source": "walk.avi", "autoplay": False}).json()["id"]
    info_when(c, sid, lambda j: j["frame"] == 0, "first frame")
    for body in ({"track_id": 7}, {"track_id": "two"}, {}, {"track_id": 1.5}):
        r = c.post(f"/api/sessions/{sid}/target", json=body)
        assert r.status_code == 422, (body, r.text)
        assert "track_id" in r.text
    assert "frame 0 has 1, 2" in c.post(f"/api/sessions/{sid}/target", json={"track_id": 7}).json()["detail"]
    assert c.post("/api/sessions/nope/target", json={"track_id": 1}).status_code == 404


def test_a_person_clicked_in_the_3d_view_reaches_the_pages_not_the_robots(client):
    c, _ = client
    sid = c.post("/api/sessions", json={"source": "walk.avi", "autoplay": False}).json()["id"]
    info_when(c, sid, lambda j: j["frame"] == 0, "first frame")
    session = c.app.state.sessions.get(sid)
    with c.websocket_connect(f"ws://127.0.0.1/ws/tracks?session={sid}&ui=1&status=0") as page, \
            c.websocket_connect(f"ws://127.0.0.1/ws/tracks?session={sid}&status=0") as robot:
        assert page.receive_json()["type"] == "frame" and robot.receive_json()["type"] == "frame"  # the frame shown
        session.broadcaster.publish(("select", 2))  # what SceneView does on a click
        session.broadcaster.publish(("closed", None))
        assert page.receive_json() == {"type": "select", "track_id": 2}
        assert robot.receive_json()["type"] == "error"  # the close: no select message before it
