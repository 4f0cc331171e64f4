"""The annotation REST API (app/server/panel/annotations_api.py) as a specification.

Conflicts (409 with the current document), bad input rejected with a clear 4xx and the file
untouched, atomic saves (a writer killed mid-save leaves the old file valid), concurrent saves
that never interleave, and prefill / interpolate / export / score on known numbers.
"""
from __future__ import annotations

import csv
import io
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from panotrack.app.server.main import create_app
from panotrack.pipeline.io.annotations import load_annotations
from panotrack.pipeline.scoring.evaluate import evaluate_files

from panel_fixtures import FRAMES, H, W, doc_with, make_video, person, settings_for, target_pixels, write_tracks

VIDEO = "clip.mp4"


@pytest.fixture(scope="module")
def video_bytes(tmp_path_factory) -> bytes:
    return make_video(tmp_path_factory.mktemp("v") / VIDEO).read_bytes()


@pytest.fixture
def env(tmp_path, video_bytes):
    settings = settings_for(tmp_path, max_annotation_bytes=200_000)
    (settings.data_dirs[0] / VIDEO).write_bytes(video_bytes)
    (settings.data_dirs[0] / "notes.txt").write_text("not a video")
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        yield client, settings


def ann_file(settings) -> Path:
    return settings.annotations_dir / "clip.json"


def put(client, doc, name=VIDEO):
    return client.put(f"/api/annotations/{name}", json=doc)


# -- videos and frames -----------------------------------------------------------------------


def test_lists_videos_in_the_data_dirs_only(env):
    client, _ = env
    names = [v["name"] for v in client.get("/api/videos").json()["videos"]]
    assert names == [VIDEO]


def test_video_metadata(env):
    client, _ = env
    meta = client.get(f"/api/videos/{VIDEO}").json()
    assert (meta["frames"], meta["width"], meta["height"], meta["fps"]) == (FRAMES, W, H, 10.0)
    assert meta["annotated"] is False and meta["tracks_file"] is None


def test_frame_is_the_right_frame_at_full_resolution(env):
    client, settings = env
    cap = cv2.VideoCapture(str(settings.data_dirs[0] / VIDEO))
    truth = []
    for _ in range(FRAMES):
        ok, f = cap.read()
        truth.append(f)
    for i in (17, 3, 4, 29, 0):  # seeks back and forth, and a sequential step
        r = client.get(f"/api/videos/{VIDEO}/frames/{i}.jpg")
        assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
        img = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
        assert img.shape == (H, W, 3)
        errs = [np.abs(img.astype(int) - t.astype(int)).mean() for t in truth]
        assert int(np.argmin(errs)) == i and errs[i] < 6


@pytest.mark.parametrize("frame", ["30", "-1", "1000000"])
def test_unknown_frame_is_404(env, frame):
    client, _ = env
    r = client.get(f"/api/videos/{VIDEO}/frames/{frame}.jpg")
    assert r.status_code == 404 and "frames 0..29" in r.json()["detail"]


def test_frame_that_is_not_a_number_is_422(env):
    client, _ = env
    assert client.get(f"/api/videos/{VIDEO}/frames/abc.jpg").status_code == 422


@pytest.mark.parametrize("name", ["..clip.mp4", "%2E%2E", "a..b.mp4", ".hidden.mp4", "..%5Cclip.mp4", "sub%5Cclip.mp4"])
def test_names_with_dots_or_backslashes_are_400(env, name):
    client, settings = env
    for url in (f"/api/videos/{name}", f"/api/annotations/{name}", f"/api/videos/{name}/frames/0.jpg"):
        r = client.get(url)
        assert r.status_code == 400, url
        assert "plain file name" in r.json()["detail"]
    r = client.put(f"/api/annotations/{name}", json=doc_with([]))
    assert r.status_code == 400
    assert not settings.annotations_dir.exists() or not any(settings.annotations_dir.glob("*.json"))


@pytest.mark.parametrize("name", ["..%2Fclip.mp4", "data%2Fclip.mp4", "%2Fetc%2Fpasswd"])
def test_names_with_a_slash_never_reach_a_file(env, name):
    client, settings = env
    r = client.get(f"/api/annotations/{name}")
    assert r.status_code in (400, 404)
    r = client.put(f"/api/annotations/{name}", json=doc_with([]))
    assert r.status_code in (400, 404, 405)
    assert not any(settings.annotations_dir.glob("*.json")) if settings.annotations_dir.exists() else True


def test_a_symlink_out_of_the_data_dir_is_refused(env, tmp_path):
    client, settings = env
    outside = make_video(tmp_path / "outside" / "secret.mp4", frames=2)
    (settings.data_dirs[0] / "link.mp4").symlink_to(outside)
    assert client.get("/api/videos/link.mp4").status_code == 400
    assert client.get("/api/videos/link.mp4/frames/0.jpg").status_code == 400


def test_unknown_video_is_404(env):
    client, _ = env
    r = client.get("/api/videos/nope.mp4")
    assert r.status_code == 404 and "nope.mp4" in r.json()["detail"]
    assert client.put("/api/annotations/nope.mp4", json=doc_with([])).status_code == 404


def test_a_file_that_is_not_a_video_is_422(env):
    client, _ = env
    r = client.get("/api/videos/notes.txt")
    assert r.status_code == 422 and "cannot be opened as a video" in r.json()["detail"]


# -- documents, versions, conflicts ----------------------------------------------------------


def test_new_video_has_an_empty_document_at_version_0(env):
    client, settings = env
    d = client.get(f"/api/annotations/{VIDEO}").json()
    assert d["version"] == 0 and d["video"] == VIDEO and d["annotations"] == [] and d["images"] == []
    assert not ann_file(settings).exists()  # nothing written by a read


def test_save_bumps_the_version_and_a_stale_save_gets_409_with_the_current_document(env):
    client, settings = env
    r = put(client, doc_with([person(0, is_target=True)], target_track_id=1))
    assert r.status_code == 200 and r.json()["version"] == 1 and r.json()["changed"] is True
    on_disk = load_annotations(ann_file(settings))
    assert on_disk.version == 1 and on_disk.annotations[0].keypoints[0].tolist() == [320, 100, 2]

    r = put(client, doc_with([person(0, kp=(1, 2, 2, 3, 250, 2, 5, 250, 2))], version=1))
    assert r.status_code == 200 and r.json()["version"] == 2
    before = ann_file(settings).read_bytes()
    # a tab that still holds version 1
    r = put(client, doc_with([person(5)], version=1))
    assert r.status_code == 409
    body = r.json()
    assert "version 2" in body["detail"] and body["document"]["version"] == 2
    assert body["document"]["annotations"][0]["keypoints"][:2] == [1, 2]
    assert ann_file(settings).read_bytes() == before


def test_unchanged_document_is_not_rewritten(env):
    client, settings = env
    d = put(client, doc_with([person(0)])).json()
    mtime = ann_file(settings).stat().st_mtime_ns
    r = put(client, {**d, "version": 1})
    assert r.status_code == 200 and r.json()["version"] == 1 and r.json()["changed"] is False
    assert ann_file(settings).stat().st_mtime_ns == mtime


def test_a_restarted_server_serves_the_saved_document(env, tmp_path):
    client, settings = env
    put(client, doc_with([person(3, track=2)]))
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as fresh:
        d = fresh.get(f"/api/annotations/{VIDEO}").json()
    assert d["version"] == 1 and d["annotations"][0]["image_id"] == 3 and d["annotations"][0]["track_id"] == 2


BAD_BODIES = {
    "not json": (b"{images: [", "not valid JSON"),
    "no version": (json.dumps({"images": [], "annotations": []}).encode(), "'version'"),
    "keypoints too short": (doc_with([person(0, kp=(1, 2, 2, 3, 4, 2, 5, 6))]), "'keypoints' must be 9 numbers"),
    "keypoint is text": (doc_with([person(0, kp=(1, 2, 2, 3, 4, 2, 5, "6", 2))]), "'keypoints' must be 9 numbers"),
    "negative u": (doc_with([person(0, kp=(-5, 100, 2, 0, 0, 0, 0, 0, 0))]), "neck (-5.0, 100.0) is outside the 640x320 image"),
    "v below the image": (doc_with([person(0, kp=(10, 100, 2, 10, 321, 2, 0, 0, 0))]), "left_ankle"),
    "u far past the seam": (doc_with([person(0, kp=(1300, 100, 2, 0, 0, 0, 0, 0, 0))]), "outside the 640x320 image"),
    "visibility 3": (doc_with([person(0, kp=(1, 2, 3, 0, 0, 0, 0, 0, 0))]), "visibility of neck must be 0, 1 or 2"),
    "unknown frame": (doc_with([person(30)]), "frame 30 is past the end of the video"),
    "image not listed": ({"version": 0, "images": [], "annotations": [person(2)]}, "image_id 2 is not in 'images'"),
    "wrong image size": (doc_with([person(0)], width=1920, height=960), "is 1920x960 but the video is 640x320"),
    "other video": (doc_with([person(0)], video="other.mp4"), "field 'video' is 'other.mp4'"),
    "track twice in a frame": (doc_with([person(0), person(0)]), "track 1 is annotated twice in frame 0"),
    "annotations not a list": ({"version": 0, "images": [], "annotations": {}}, "'annotations' must be a list"),
    "stale-looking version": (doc_with([person(0)], version=-1), "'version' must be a non-negative integer"),
}


@pytest.mark.parametrize("case", sorted(BAD_BODIES))
def test_bad_bodies_get_422_naming_the_field_and_the_file_is_untouched(env, case):
    client, settings = env
    put(client, doc_with([person(0)]))
    before = ann_file(settings).read_bytes()
    body, message = BAD_BODIES[case]
    if isinstance(body, dict):
        body = {**body, "version": body.get("version", 1) if case != "stale-looking version" else -1}
        body = json.dumps(body).encode()
    r = client.put(f"/api/annotations/{VIDEO}", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    assert message in r.json()["detail"]
    assert ann_file(settings).read_bytes() == before


def test_body_too_large_is_413_and_the_file_is_untouched(env):
    client, settings = env
    put(client, doc_with([person(0)]))
    before = ann_file(settings).read_bytes()
    big = doc_with([person(f % FRAMES, track=f) for f in range(3000)], version=1)
    r = put(client, big)
    assert r.status_code == 413 and "limit" in r.json()["detail"]
    # also without a Content-Length (chunked): counted as it arrives
    def chunks():
        data = json.dumps(big).encode()
        for i in range(0, len(data), 65536):
            yield data[i : i + 65536]

    r = client.put(f"/api/annotations/{VIDEO}", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    assert ann_file(settings).read_bytes() == before


def test_coordinates_past_the_seam_are_stored_modulo_the_width(env):
    client, settings = env
    r = put(client, doc_with([person(0, kp=(650, 100, 2, 630, 250, 2, 645, 250, 2))]))
    assert r.status_code == 200
    kp = load_annotations(ann_file(settings)).annotations[0].keypoints
    assert kp[:, 0].tolist() == [10, 630, 5]


# -- concurrency and atomicity ---------------------------------------------------------------


def test_simultaneous_saves_on_one_version_let_exactly_one_through(env):
    client, settings = env
    barrier = threading.Barrier(8)
    codes = []

    def save(i):
        barrier.wait()
        codes.append(put(client, doc_with([person(i)])).status_code)

    threads = [threading.Thread(target=save, args=(i,)) for i in range(8)]
    [t.start() for t in threads]
    [t.join(30) for t in threads]
    assert sorted(codes) == [200] + [409] * 7
    assert load_annotations(ann_file(settings)).version == 1


def test_two_tabs_saving_concurrently_never_lose_or_corrupt_anything(env):
    """Each "tab" adds its own people with retry-on-409, as the panel does; all survive."""
    client, settings = env
    per_tab = 12

    def tab(track):
        doc = client.get(f"/api/annotations/{VIDEO}").json()
        for f in range(per_tab):
            while True:
                mine = [a for a in doc["annotations"] if not (a["track_id"] == track and a["image_id"] == f)]
                mine.append(person(f, track=track))
                doc = {**doc, "annotations": mine, "images": [{"id": i, "width": W, "height": H} for i in range(per_tab)]}
                r = put(client, doc)
                if r.status_code == 200:
                    doc = r.json()
                    break
                assert r.status_code == 409
                doc = r.json()["document"]  # reload, then re-apply the unsaved change

    threads = [threading.Thread(target=tab, args=(t,)) for t in (1, 2)]
    [t.start() for t in threads]
    [t.join(60) for t in threads]
    final = load_annotations(ann_file(settings))
    got = sorted((a.track_id, a.image_id) for a in final.annotations)
    assert got == sorted((t, f) for t in (1, 2) for f in range(per_tab))
    assert final.version == 2 * per_tab


WRITER = r"""
import os, sys, time
from pathlib import Path
from panotrack.app.server.panel.annotation_store import AnnotationStore
from panotrack.pipeline.io.annotations import parse_annotations
real_fsync = os.fsync
def slow_fsync(fd):  # a slow disk: the temp file is written but not yet renamed for 0.3 s
    print("in fsync", flush=True)
    real_fsync(fd); time.sleep(0.3)
os.fsync = slow_fsync
store = AnnotationStore(Path(sys.argv[1]))
version = store.load("clip", "clip.mp4").version
anns = [{"image_id": f % 30, "track_id": f, "keypoints": [10, 10, 2, 20, 200, 2, 30, 200, 1]} for f in range(3000)]
doc = {"video": "clip.mp4", "images": [{"id": i, "width": 640, "height": 320} for i in range(30)], "annotations": anns}
while True:
    print("saving", version, flush=True)
    anns[0]["keypoints"][0] = version % 600  # a real change: an unchanged document is not rewritten
    store.save("clip", parse_annotations(dict(doc, version=version)), version)
    version += 1
"""


def test_a_writer_killed_mid_save_leaves_the_old_file_valid(tmp_path):
    """SIGKILL a process that keeps saving a big document, ten times: half of them while it is
    inside a write (its temp file written, not yet renamed), half at random moments."""
    from panotrack.app.server.panel.annotation_store import AnnotationStore
    from panotrack.pipeline.io.annotations import parse_annotations

    store = AnnotationStore(tmp_path)
    store.save("clip", parse_annotations({"video": "clip.mp4", "version": 0, "images": [], "annotations": []}), 0)
    rng = random.Random(7)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[4])}
    last_version, leftovers = 1, set()
    for i in range(10):
        p = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE, env=env, text=True)
        try:
            assert p.stdout.readline().startswith("saving")
            if i % 2 == 0:
                while not p.stdout.readline().startswith("in fsync"):
                    pass
            else:
                time.sleep(rng.uniform(0.0, 1.0))
        finally:
            p.send_signal(signal.SIGKILL)
            p.wait(10)
            p.stdout.close()
        doc = load_annotations(tmp_path / "clip.json")  # raises if the file were half-written
        assert doc.version >= last_version
        assert len(doc.annotations) in (0, 3000)
        last_version = doc.version
        leftovers |= {p.name for p in tmp_path.glob(".clip.json.*.tmp")}
    assert len(leftovers) >= 5, "the kills inside a write left no temp file: the test did not test anything"
    # the store carries on after the crashes
    cur = store.load("clip", "clip.mp4")
    base = cur.version
    cur.target_track_id = 99
    assert store.save("clip", cur, base).changed
    assert load_annotations(tmp_path / "clip.json").version == base + 1


# -- interpolation, prefill, export, score ---------------------------------------------------


def test_interpolate_fills_the_gap_across_the_seam_and_saves_nothing(env):
    client, settings = env
    a = person(0, kp=(630, 100, 2, 620, 250, 2, 630, 250, 1))
    b = person(10, kp=(10, 120, 2, 0, 260, 2, 10, 260, 2))
    r = client.post(f"/api/annotations/{VIDEO}/interpolate", json=doc_with([a, b]))
    assert r.status_code == 200
    out = r.json()
    mid = next(x for x in out["annotations"] if x["image_id"] == 5)
    assert mid["keyframe"] is False
    # neck: 630 -> 10 the short way (+20 px): halfway is 640 = column 0
    assert mid["keypoints"] == [0.0, 110.0, 2, 630.0, 255.0, 2, 0.0, 255.0, 1]
    assert sorted(x["image_id"] for x in out["annotations"]) == list(range(11))
    assert not ann_file(settings).exists()


def test_prefill_comes_from_the_tracks_file(env):
    client, settings = env
    r = client.get(f"/api/annotations/{VIDEO}/prefill/3")
    assert r.status_code == 404 and "panotrack track" in r.json()["detail"]
    write_tracks(settings.annotations_dir / "clip.tracks.jsonl", range(0, 20), lost={4})
    r = client.get(f"/api/annotations/{VIDEO}/prefill/3").json()
    (nu, nv), (au, av) = target_pixels(3)
    [p] = r["people"]
    assert p["track_id"] == 7 and p["is_target"] and p["keyframe"] is False
    assert p["keypoints"] == pytest.approx([nu, nv, 2, au + 4, av, 2, au - 4, av, 2], abs=0.01)
    assert client.get(f"/api/annotations/{VIDEO}/prefill/4").json()["people"] == []
    r = client.get(f"/api/annotations/{VIDEO}/prefill/25").json()
    assert r["in_tracks"] is False and r["people"] == []
    assert client.get(f"/api/annotations/{VIDEO}/prefill/30").status_code == 404
    assert client.get(f"/api/videos/{VIDEO}").json()["tracks_file"] == "clip.tracks.jsonl"


def test_csv_export_gives_hand_computed_ground_positions(env):
    """Ankles at v = 240 on a 640x320 frame: phi = -45 deg, rho = (1.2 - 0.1) / tan 45 = 1.1 m.

    At u = 320 (theta = 0) that is (1.1, 0); at u = 160 (theta = 90 deg, left) it is (0, 1.1).
    Neck on the horizon (v = 160): neck height = camera height 1.2 m.
    """
    client, _ = env
    put(client, doc_with([
        person(0, kp=(320, 160, 2, 316, 240, 2, 324, 240, 2), is_target=True),
        person(2, kp=(160, 160, 2, 160, 240, 1, 0, 0, 0), is_target=True),
        person(4, kp=(0, 0, 0, 0, 0, 0, 0, 0, 0), out_of_view=True, is_target=True),
    ], target_track_id=1))
    rows = list(csv.DictReader(io.StringIO(client.get(f"/api/annotations/{VIDEO}/export/csv").text)))
    assert [r["frame"] for r in rows] == ["0", "2", "4"]
    assert (float(rows[0]["x"]), float(rows[0]["y"]), float(rows[0]["neck_height"])) == pytest.approx((1.1, 0.0, 1.2), abs=1e-4)
    assert (float(rows[1]["x"]), float(rows[1]["y"])) == pytest.approx((0.0, 1.1), abs=1e-4)
    assert rows[1]["right_ankle_u"] == "" and rows[2]["x"] == "" and rows[2]["out_of_view"] == "1"


def test_coco_export(env):
    client, _ = env
    put(client, doc_with([person(1, kp=(635, 100, 2, 630, 250, 2, 5, 250, 2))]))
    r = client.get(f"/api/annotations/{VIDEO}/export/coco")
    assert "attachment" in r.headers["content-disposition"]
    coco = r.json()
    assert coco["images"] == [{"id": 1, "file_name": "clip_000001.jpg", "width": 640, "height": 320, "frame_id": 1}]
    [a] = coco["annotations"]
    assert a["category_id"] == 1 and a["keypoints"][:3] == [635, 100, 2] and a["num_keypoints"] == 3
    assert a["bbox"] == [630, 100, 15, 150]  # across the seam: from 630 to 645 (= 5 + W)
    assert coco["categories"][0]["keypoints"] == ["neck", "left_ankle", "right_ankle"]


def test_score_runs_the_scorer_on_the_saved_file(env):
    client, settings = env
    assert client.post(f"/api/annotations/{VIDEO}/score").status_code == 404  # no tracks yet
    write_tracks(settings.annotations_dir / "clip.tracks.jsonl", range(FRAMES), lost={10})
    assert client.post(f"/api/annotations/{VIDEO}/score").status_code == 422  # nothing annotated
    anns = []
    for f in (0, 5, 10, 15):
        (nu, nv), (au, av) = target_pixels(f)
        anns.append(person(f, kp=(nu, nv, 2, au + 4, av, 2, au - 4, av, 2), is_target=True))
    put(client, doc_with(anns, target_track_id=1))
    r = client.post(f"/api/annotations/{VIDEO}/score")
    assert r.status_code == 200, r.text
    s = r.json()
    # 4 annotated frames, the target lost in frame 10, one track id: M1 = 3/4, M2 = 1
    assert (s["annotated_frames"], s["tracked_frames"], s["M1"], s["M2"]) == (4, 3, 0.75, 1.0)
    assert s["M3"] < 0.02  # the annotations sit on the tracked pixels (2-decimal rounding)
    assert [m["status"] == "tracked" for m in s["sequence"]] == [True, True, False, True]
    assert s["error_by_distance"] and s["annotations_version"] == 1
    ref = evaluate_files(settings.annotations_dir / "clip.tracks.jsonl", ann_file(settings)).to_json()
    assert (s["M1"], s["M2"], s["M3"]) == (ref["M1"], ref["M2"], ref["M3"])


# -- the "Track" action ------------------------------------------------------------------------


class _SlowCounter:
    """A stand-in processor: one empty frame result per frame, 20 ms each (tests the job, not the tracker)."""

    def __init__(self, strategy):
        self.strategy = strategy

    def process(self, frame, index, t):
        from panotrack.pipeline.types import FrameResult

        time.sleep(0.02)
        return FrameResult(index, t, (frame.shape[1], frame.shape[0]), self.strategy, None, [])


def _wait_state(client, url, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        info = client.get(url).json()
        if info["state"] != "running":
            return info
        time.sleep(0.05)
    raise AssertionError("tracking job did not finish")


def test_track_job_writes_the_tracks_file_only_when_complete(tmp_path, video_bytes):
    settings = settings_for(tmp_path)
    (settings.data_dirs[0] / VIDEO).write_bytes(video_bytes)
    app = create_app(settings, processor_factory=lambda strategy, params: _SlowCounter(strategy))
    out = settings.annotations_dir / "clip.tracks.jsonl"
    with TestClient(app, base_url="http://127.0.0.1") as client:
        assert client.get(f"/api/videos/{VIDEO}/track").json() == {"state": "idle"}
        assert client.post(f"/api/videos/{VIDEO}/track?strategy=magic").status_code == 422
        r = client.post(f"/api/videos/{VIDEO}/track?strategy=tiles")
        assert r.status_code == 202 and r.json()["state"] == "running"
        assert not out.exists()  # nothing under the final name while running
        info = _wait_state(client, f"/api/videos/{VIDEO}/track")
        assert info["state"] == "done" and info["done"] == FRAMES
        lines = [json.loads(x) for x in out.read_text().splitlines()]
        assert [x["frame"] for x in lines] == list(range(FRAMES)) and lines[0]["strategy"] == "tiles"
        assert client.get(f"/api/videos/{VIDEO}").json()["tracks_file"] == "clip.tracks.jsonl"
        # cancelled half-way: the finished file stays as it was, no partial file is left
        before = out.read_bytes()
        client.post(f"/api/videos/{VIDEO}/track?strategy=roi")
        time.sleep(0.1)
        assert client.delete(f"/api/videos/{VIDEO}/track").json()["state"] == "cancelled"
        assert out.read_bytes() == before
        assert not [p for p in settings.annotations_dir.iterdir() if "partial" in p.name]


@pytest.mark.model
def test_track_job_runs_the_real_tracker(tmp_path, video_bytes):
    from panotrack.pipeline.detection.model_store import check_model

    check_model(None)  # fails (not skips) when the model is missing
    settings = settings_for(tmp_path)
    (settings.data_dirs[0] / VIDEO).write_bytes(video_bytes)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        client.post(f"/api/videos/{VIDEO}/track?strategy=full")
        info = _wait_state(client, f"/api/videos/{VIDEO}/track", timeout=120)
    assert info["state"] == "done", info
    lines = [json.loads(x) for x in (settings.annotations_dir / "clip.tracks.jsonl").read_text().splitlines()]
    assert len(lines) == FRAMES and lines[0]["image_size"] == [W, H]
    assert all(x["tracks"] == [] for x in lines)  # a synthetic checkerboard has nobody in it


class _TargetEverywhere:
    """A stand-in processor reporting the fixture's target in every frame (tests the plumbing)."""

    def __init__(self, strategy):
        self.strategy = strategy

    def process(self, frame, index, t):
        from panotrack.pipeline.io.tracks_jsonl import parse_tracks

        from panel_fixtures import track_line

        fr = parse_tracks([json.dumps(track_line(index))]).frames[index]
        return fr


def test_prefill_from_a_server_session_playing_the_video(tmp_path, video_bytes):
    settings = settings_for(tmp_path)
    (settings.data_dirs[0] / VIDEO).write_bytes(video_bytes)
    app = create_app(settings, processor_factory=lambda strategy, params: _TargetEverywhere(strategy))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        assert client.get(f"/api/annotations/{VIDEO}/prefill/2").status_code == 404
        r = client.post("/api/sessions", json={"source": VIDEO, "strategy": "tiles", "realtime": False})
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        assert client.get(f"/api/videos/{VIDEO}").json()["session"] == sid
        deadline = time.time() + 60
        while time.time() < deadline:
            p = client.get(f"/api/annotations/{VIDEO}/prefill/2").json()
            if p["in_tracks"]:
                break
            time.sleep(0.05)
        (nu, nv), (au, av) = target_pixels(2)
        assert p["tracks_file"] == f"session {sid}"
        [person_] = p["people"]
        assert person_["keypoints"][:2] == pytest.approx([nu, nv], abs=0.01)
        # the neck comes from the track's `neck`; TrackOutput from a session carries no keypoints here,
        # so both ankles sit on the ankle midpoint
        assert person_["keypoints"][3:5] == pytest.approx([au, av], abs=0.01)
        client.delete(f"/api/sessions/{sid}")


def test_the_file_is_the_document_one_entry_per_line(env):
    client, settings = env
    saved_doc = put(client, doc_with([person(0), person(0, track=2), person(3)])).json()
    text = ann_file(settings).read_text()
    on_disk = json.loads(text)
    assert on_disk == {k: v for k, v in saved_doc.items() if k != "changed"}
    assert on_disk["format"] == "panotrack-annotations" and list(on_disk)[:2] == ["format", "version"]
    lines = text.splitlines()
    assert sum(1 for line in lines if '"image_id"' in line) == 3  # each annotation on its own line
