"""MOTA / IDF1 (motmetrics) and HOTA (trackeval) on tiny cases with hand-computed values."""
import pytest

from panotrack.pipeline.scoring.evaluate import evaluate_files

from scoring_cases import frame_line, person, track, write_annotations, write_tracks

A, B = (2.0, 0.0), (0.0, 2.0)


def _eval(tmp_path, frames, lines):
    people = [p for f in frames for p in (person(f, 1, *A, target=True), person(f, 2, *B))]
    a = write_annotations(tmp_path / "ann.json", people, frames)
    return evaluate_files(write_tracks(tmp_path / "t.jsonl", lines), a, "exact")


def test_one_id_switch_perfect_positions(tmp_path):
    # A is tracked by id 1 in frames 0-1 and id 3 in frames 2-3; B by id 9 throughout; all at d = 0.
    lines = [frame_line(f, [track(1 if f < 2 else 3, *A, target=True), track(9, *B)]) for f in range(4)]
    m = _eval(tmp_path, range(4), lines).mot
    # motmetrics counts the switching match as a SWITCH, not a MATCH
    assert m["num_objects"] == 8 and m["num_matches"] == 7 and m["num_switches"] == 1 and m["num_misses"] == 0
    assert m["mota"] == pytest.approx(1 - 1 / 8)  # 1 - (FN + FP + IDSW) / GT
    assert m["motp"] == pytest.approx(0.0)
    # IDF1: A<->1 (2 frames), B<->9 (4): IDTP 6, IDFN 2, IDFP 2 -> 12 / 16
    assert m["idf1"] == pytest.approx(0.75)
    # HOTA: DetA = 8/8; AssA = mean over TPs of TPA/(TPA+FNA+FPA) = (4 * 2/4 + 4 * 4/4) / 8 = 0.75
    assert m["DetA"] == pytest.approx(1.0)
    assert m["AssA"] == pytest.approx(0.75)
    assert m["HOTA"] == pytest.approx(0.75 ** 0.5)


def test_miss_false_positive_and_gate(tmp_path):
    # Frame 1: B's track wanders 1 m off at 2 m (out of the 0.5 m range gate): one miss + one FP.
    lines = [
        frame_line(0, [track(1, 2.1, 0.0, target=True), track(2, 0.0, 2.1)]),
        frame_line(1, [track(1, 2.1, 0.0, target=True), track(2, 0.0, 3.0)]),
        frame_line(2, [track(1, 2.2, 0.0, target=True), track(2, 0.0, 2.1)]),
    ]
    m = _eval(tmp_path, range(3), lines).mot
    assert (m["num_objects"], m["num_matches"], m["num_misses"], m["num_false_positives"], m["num_switches"]) == (6, 5, 1, 1, 0)
    assert m["mota"] == pytest.approx(1 - 2 / 6)
    assert m["motp"] == pytest.approx((0.1 * 4 + 0.2) / 5)  # metres
    # IDF1: A<->1 3 frames, B<->2 2 frames: IDTP 5, IDFN 1, IDFP 1 -> 10 / 12
    assert m["idf1"] == pytest.approx(10 / 12)
    assert 0 < m["HOTA"] < 1


def test_unconfirmed_tracks_are_not_hypotheses(tmp_path):
    lines = [frame_line(0, [track(1, *A, target=True), track(2, *B), track(5, 5.0, 5.0, confirmed=False)])]
    m = _eval(tmp_path, [0], lines).mot
    assert m["num_false_positives"] == 0 and m["mota"] == pytest.approx(1.0)


def test_single_person_has_no_mot(tmp_path):
    a = write_annotations(tmp_path / "a.json", [person(0, 1, *A, target=True)], [0])
    e = evaluate_files(write_tracks(tmp_path / "t.jsonl", [frame_line(0, [])]), a, "exact")
    assert e.mot is None


def test_all_people_form_of_eq_7_to_9(tmp_path):
    # A: tracked by 1 then 3 (Frag 2), errors 0.1; B: tracked by 9 in frames 0 and 2 only, error 0.2.
    lines = [frame_line(f, [track(1 if f < 2 else 3, 2.1, 0.0, target=True)] + ([track(9, 0.0, 2.2)] if f != 1 else []))
             for f in range(4)]
    p = _eval(tmp_path, range(4), lines).mot["all_people"]
    assert p["per_person"][1] == {"annotated_frames": 4, "tracked_frames": 4, "M1": 1.0, "M2": 0.5, "M3": pytest.approx(0.1)}
    assert p["per_person"][2]["M1"] == pytest.approx(3 / 4) and p["per_person"][2]["M2"] == 1.0
    assert p["M1"] == pytest.approx((1 + 0.75) / 2) and p["M2"] == pytest.approx(0.75)
    assert p["M3"] == pytest.approx((0.1 + 0.2) / 2)
