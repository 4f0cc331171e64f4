"""Issue 16, item 7, on the Python side: a deleted session leaves nothing behind in the 3D view
(viser's scene nodes, its replay buffer for the next browser, click callbacks) nor in the server
(threads, sessions). Each session here tracks a person under a new id, so a node or a buffered
message left per session would add up; the soak (`-m soak`) measures resident memory."""
from __future__ import annotations

import dataclasses
import itertools
import threading

import pytest
from fastapi.testclient import TestClient

from panotrack.app.server.main import create_app

from panel_fixtures import settings_for
from server_support import FakeProcessor, extra_threads, wait_until, write_video


def new_id_factory():
    ids = itertools.count(1)

    class NewId(FakeProcessor):
        def __init__(self, strategy, params):
            super().__init__(strategy, params)
            self.tid = next(ids)

        def process(self, frame, index, t):
            r = super().process(frame, index, t)
            r.tracks[0].id = r.target_id = self.tid
            return r

    return NewId


def viser_counts(scene) -> dict:
    """What grows when a session leaves something in viser (its internals, viser 1.1)."""
    srv = scene.server
    return {"buffered": len(srv._websock_server._broadcast_buffer.message_from_id),
            "nodes": len(srv.scene._handle_from_node_name),
            "handlers": sum(len(v) for v in srv._websock_server._incoming_handlers.values()),
            "track_nodes": sorted(n for n in srv.scene._handle_from_node_name if n.startswith("/tracks/"))}


@pytest.mark.parametrize("sessions", [6])
def test_deleted_sessions_leave_no_scene_nodes_messages_callbacks_or_threads(tmp_path, sessions):
    before_threads = {t.ident for t in threading.enumerate()}
    s = dataclasses.replace(settings_for(tmp_path), enable_viser=True)
    write_video(s.data_dirs[0] / "walk.avi", n=6)
    with TestClient(create_app(s, processor_factory=new_id_factory()), base_url="http://127.0.0.1") as c:
        scene = c.app.state.scene
        counts = []
        for i in range(sessions):
            sid = c.post("/api/sessions", json={"source": "walk.avi", "realtime": False}).json()["id"]
            wait_until(lambda: c.get(f"/api/sessions/{sid}").json()["state"] == "ended", what="end")
            wait_until(lambda: scene.scene.last_frame == 5, what="3D view drawn")
            assert f"/tracks/{i + 1}/body" in scene.server.scene._handle_from_node_name  # drawn while shown
            assert c.delete(f"/api/sessions/{sid}").status_code == 204
            counts.append(viser_counts(scene))
        assert counts[0]["track_nodes"] == []  # the deleted session's person went with it
        assert all(x == counts[0] for x in counts), counts  # and nothing accumulates per session
        assert c.get("/api/sessions").json() == []
    assert extra_threads(before_threads) == []
