"""`--backend auto`: the accuracy check (hand-computed pairs), the per-machine + model cache,
the choice among measured candidates, and resolve's fallbacks."""
from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from panotrack.pipeline.detection import backend_choice as bc
from panotrack.pipeline.detection.backends import BackendUnavailable
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.types import Detection, Skeleton

W = 1920


def det(box, kp_shift=(0.0, 0.0), seen=1.0) -> Detection:
    u0, v0, u1, v1 = box
    kp = np.zeros((17, 3))
    kp[:, 0] = np.linspace(u0, u1, 17) + kp_shift[0]
    kp[:, 1] = np.linspace(v0, v1, 17) + kp_shift[1]
    kp[:, 2] = seen
    return Detection(Skeleton(kp, tuple(map(float, box)), 0.9), None, None, 0.0)


def moved(d: Detection, du: float, dv: float = 0.0) -> Detection:
    u0, v0, u1, v1 = d.box
    kp = d.keypoints.copy()
    kp[:, 0] += du
    kp[:, 1] += dv
    return Detection(Skeleton(kp, (u0 + du, v0 + dv, u1 + du, v1 + dv), 0.9), None, None, 0.0)


A = det((100, 300, 160, 480))
B = det((900, 320, 940, 420))


def test_identical_detections_agree_exactly():
    ag = bc.agreement([[A, B], [B]], [[B, A], [B]], W)  # order within a frame does not matter
    assert (ag.reference_detections, ag.paired, ag.same_detections) == (3, 3, True)
    assert ag.box_median_px == 0.0 and ag.keypoint_median_px == 0.0 and ag.passes()


def test_half_a_pixel_passes_and_two_pixels_fail():
    # every corner and joint moved by (0.3, 0.4): corner differences 0.3 and 0.4 -> median 0.35;
    # joint distance hypot(0.3, 0.4) = 0.5
    ag = bc.agreement([[A]], [[moved(A, 0.3, 0.4)]], W)
    assert ag.box_median_px == pytest.approx(0.35) and ag.keypoint_median_px == pytest.approx(0.5) and ag.passes()
    ag = bc.agreement([[A]], [[moved(A, 2.0)]], W)
    # u corners differ by 2, v corners by 0 -> median of [2, 0, 2, 0] = 1.0 (at the limit), joints 2.0
    assert ag.box_median_px == pytest.approx(1.0) and ag.keypoint_median_px == pytest.approx(2.0)
    assert not ag.passes()


def test_a_missed_or_extra_person_is_not_the_same_detections():
    ag = bc.agreement([[A, B]], [[A]], W)
    assert ag.paired == 1 and not ag.same_detections and not ag.passes()
    ag = bc.agreement([[A]], [[A, B]], W)
    assert not ag.same_detections and not ag.passes()
    # a box that overlaps the reference at IoU < 0.5 is another detection, not the same person
    ag = bc.agreement([[A]], [[moved(A, 40.0)]], W)  # 60 px wide box shifted by 40: IoU = 20/100
    assert ag.paired == 0 and not ag.passes()


def test_one_flipped_detection_in_fifty_passes_two_do_not():
    # reduced precision may flip a detection whose score sits at the threshold: the issue allows
    # recall to move by 2 points, so 49 of 50 paired (98 %) passes and 48 of 50 (96 %) does not
    people = [[det((40 * i, 300, 40 * i + 30, 480))] for i in range(50)]
    one_missing = people[:-1] + [[]]
    ag = bc.agreement(people, one_missing, W)
    assert (ag.paired, ag.candidate_detections, ag.match_rate) == (49, 49, 0.98)
    assert not ag.same_detections and ag.passes()
    ag = bc.agreement(people, people[:-2] + [[], []], W)
    assert ag.match_rate == 0.96 and not ag.passes()
    # an extra detection counts against the larger side: 50 paired of 52 found = 0.96
    extra = [[d[0], moved(d[0], 0, 200)] if i < 2 else d for i, d in enumerate(people)]
    ag = bc.agreement(people, extra, W)
    assert ag.candidate_detections == 52 and ag.match_rate == pytest.approx(50 / 52) and not ag.passes()


def test_a_person_on_the_seam_is_paired_across_it():
    ref = det((1900, 300, 1940, 480))  # u1 past W: the box wraps
    cand = moved(ref, -1920.0 + 0.5)  # the same person with u0 reported as -19.5 (+0.5 px)
    ag = bc.agreement([[ref]], [[cand]], W)
    assert ag.same_detections and ag.box_median_px == pytest.approx(0.25)  # [0.5, 0, 0.5, 0]
    # joints: u 1919.8 vs 0.3 (wrapped) are 0.5 px apart, not 1919.5
    assert ag.keypoint_median_px == pytest.approx(0.5)


def test_unseen_joints_do_not_count():
    far = det((100, 300, 160, 480), kp_shift=(50.0, 0.0), seen=0.1)  # all joints below 0.3
    ag = bc.agreement([[A]], [[far]], W)
    assert ag.keypoint_median_px == 0.0 and ag.box_median_px == 0.0


def test_frames_must_correspond():
    with pytest.raises(ValueError):
        bc.agreement([[A]], [[A], [B]], W)


# -- the cache ----------------------------------------------------------------------------------

ID = bc.machine_identity("ab" * 32, 2, cpu="Test CPU", versions={"onnxruntime": "1", "openvino": "2"})


def measured(**ms):
    out = []
    for key, v in ms.items():
        be, prec = key.split("_")
        passes = not isinstance(v, str)
        out.append(bc.Measured(be, prec, v if passes else 1.0, passes=passes and v > 0, error="" if passes else v))
    return out


def test_the_key_changes_with_cpu_cores_model_and_runtimes():
    keys = {bc.cache_key(ID)}
    for other in (bc.machine_identity("ab" * 32, 4, cpu="Test CPU", versions=ID["runtimes"]),
                  bc.machine_identity("ab" * 32, 2, cpu="Test CPU", versions=ID["runtimes"], int8="0123456789abcdef"),
                  bc.machine_identity("ab" * 32, 2, cpu="Other CPU", versions=ID["runtimes"]),
                  bc.machine_identity("cd" * 32, 2, cpu="Test CPU", versions=ID["runtimes"]),
                  bc.machine_identity("ab" * 32, 2, cpu="Test CPU", versions={"onnxruntime": "1", "openvino": "3"})):
        keys.add(bc.cache_key(other))
    assert len(keys) == 6
    assert bc.cache_key(dict(ID)) == bc.cache_key(ID)  # stable


def test_a_choice_round_trips_through_the_cache_and_only_for_its_identity(tmp_path):
    choice = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_bf16=40.0), frames=4)
    path = bc.choice_path(ID, tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(choice.to_json()))
    back = bc.load_choice(ID, tmp_path)
    assert back is not None and back.best() == ("openvino", "bf16")
    assert json.loads(path.read_text())["choice"] == ["openvino", "bf16"]
    other = bc.machine_identity("ab" * 32, 16, cpu="Test CPU", versions=ID["runtimes"])
    assert bc.load_choice(other, tmp_path) is None
    path.write_text("{not json")
    assert bc.load_choice(ID, tmp_path) is None  # a damaged cache measures again


def test_best_is_the_fastest_that_passes():
    ch = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_fp32=80.0, openvino_bf16=-1.0), 4)
    assert ch.best() == ("openvino", "fp32")  # bf16 failed the accuracy check (passes=False)
    ch = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_fp32="compile failed"), 4)
    assert ch.best() == ("onnxruntime", "fp32")
    ch = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_fp32=80.0, openvino_bf16=40.0), 4)
    assert ch.best("fp32") == ("openvino", "fp32") and ch.best("bf16") == ("openvino", "bf16")
    assert bc.Choice(ID, [], 4).best() == bc.REFERENCE


# -- resolve ------------------------------------------------------------------------------------


@pytest.fixture
def fake_identity(monkeypatch):
    monkeypatch.setattr(bc, "identity_for", lambda model: ID)
    monkeypatch.delenv("PANOTRACK_BACKEND", raising=False)
    bc.say_once.cache_clear()


def test_a_named_backend_is_taken_as_it_is(fake_identity, tmp_path):
    assert bc.resolve("openvino", "fp32", None, cache=tmp_path) == ("openvino", "fp32")
    assert bc.resolve("onnxruntime", "auto", None, cache=tmp_path) == ("onnxruntime", "auto")


def test_int8_runs_on_openvino_where_provisioned_and_is_a_clear_error_elsewhere(fake_identity, tmp_path, monkeypatch):
    monkeypatch.setattr(bc, "int8_tag", lambda model: None)  # not provisioned
    for backend in ("auto", "openvino"):
        with pytest.raises(BackendUnavailable, match="int8 is not provisioned.*`panotrack model check` quantises it"):
            bc.resolve(backend, "int8", None, cache=tmp_path)
    with pytest.raises(BackendUnavailable, match="onnxruntime runs fp32 only, not int8"):
        bc.resolve("onnxruntime", "int8", None, cache=tmp_path)
    monkeypatch.setattr(bc, "int8_tag", lambda model: "0123456789abcdef")  # provisioned
    assert bc.resolve("auto", "int8", None, cache=tmp_path) == ("openvino", "int8")
    assert bc.resolve("openvino", "int8", None, cache=tmp_path) == ("openvino", "int8")


def test_auto_never_takes_int8_even_when_it_passes_and_is_fastest():
    # int8 lost 6-8 recall points on far people in scene-recall: only an explicit request gets it
    ch = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_bf16=40.0, openvino_int8=35.0), 4)
    assert ch.best() == ("openvino", "bf16")
    assert ch.best("int8") == ("openvino", "int8")
    ch = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_bf16=40.0, openvino_int8=45.0), 4)
    assert ch.best() == ("openvino", "bf16")  # slower: not chosen
    ch = bc.Choice(ID, measured(onnxruntime_fp32=100.0, openvino_bf16=40.0, openvino_int8=-30.0), 4)
    assert ch.best() == ("openvino", "bf16")  # faster but failed the accuracy check
    assert ch.best("int8") == bc.REFERENCE


def test_auto_without_a_choice_is_onnxruntime_said_once(fake_identity, tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="panotrack.backend"):
        assert bc.resolve("auto", "auto", None, cache=tmp_path) == bc.REFERENCE
        assert bc.resolve("auto", "auto", None, cache=tmp_path) == bc.REFERENCE
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and "using onnxruntime" in lines[0] and "model check" in lines[0]


def test_auto_measures_once_then_reads_the_cache(fake_identity, tmp_path, monkeypatch):
    calls = []

    def fake_measure(model, frames, threads, **kw):
        calls.append(len(frames))
        return measured(onnxruntime_fp32=90.0, openvino_bf16=30.0)

    monkeypatch.setattr(bc, "measure", fake_measure)
    frames_fn = lambda: [np.zeros((8, 16, 3), np.uint8)] * 2  # noqa: E731
    assert bc.resolve("auto", "auto", None, frames_fn=frames_fn, cache=tmp_path) == ("openvino", "bf16")
    assert bc.resolve("auto", "auto", None, frames_fn=frames_fn, cache=tmp_path) == ("openvino", "bf16")
    assert calls == [2]  # measured once
    assert bc.choice_path(ID, tmp_path).is_file()
    # auto backend with a named precision: the fastest at that precision
    assert bc.resolve("auto", "fp32", None, cache=tmp_path) == ("onnxruntime", "fp32")


def test_panotrack_backend_decides_auto(fake_identity, tmp_path, monkeypatch):
    monkeypatch.setenv("PANOTRACK_BACKEND", "openvino")
    assert bc.resolve("auto", "auto", None, cache=tmp_path) == ("openvino", "auto")
    monkeypatch.setenv("PANOTRACK_BACKEND", "tensorrt")
    with pytest.raises(InputError, match=r"\$PANOTRACK_BACKEND must be one of auto, onnxruntime, openvino"):
        bc.resolve("auto", "auto", None, cache=tmp_path)
