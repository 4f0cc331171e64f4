"""Pose estimator: letterbox geometry, the real model on a real photo, batching, bad models."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from panotrack.pipeline.detection import model_store
from panotrack.pipeline.detection.pose import PoseEstimator, check_input_size, letterbox_geometry
from panotrack.pipeline.errors import InputError, ModelError
from panotrack.pipeline.types import KP

from fake_models import write_wrong_output_model


@pytest.fixture(scope="module")
def estimator():
    return PoseEstimator()  # raises ModelError (test fails, never skips) when the model is missing


@pytest.fixture(scope="module")
def bus():
    img = cv2.imread(str(model_store.assets_dir() / "bus.jpg"))
    assert img is not None, "bus.jpg missing: run `panotrack model fetch`"
    return img


def test_letterbox_geometry_by_hand():
    # 810x1080 into 640x640: r = min(640/810, 640/1080) = 0.5926 -> 480x640, 80 px grey each side.
    lb, nw, nh = letterbox_geometry(810, 1080, (640, 640))
    assert (nw, nh) == (480, 640)
    assert lb.pad_x == 80 and lb.pad_y == 0
    assert lb.scale == pytest.approx(640 / 1080)
    # 1920x960 into 640x320: exactly a third, no padding.
    lb, nw, nh = letterbox_geometry(1920, 960, (640, 320))
    assert (nw, nh, lb.pad_x, lb.pad_y) == (640, 320, 0, 0)
    # a 790x480 tile into 640x416: r = 0.810 -> 640x389, 13 px top.
    lb, nw, nh = letterbox_geometry(790, 480, (640, 416))
    assert (nw, nh, lb.pad_x, lb.pad_y) == (640, 389, 0, 13)


@pytest.mark.parametrize("size", [(640, 330), (0, 320), (-32, 64), ("a", 3), (640,)])
def test_input_size_must_be_multiples_of_32(size):
    with pytest.raises(InputError, match="input size"):
        check_input_size(size)


@pytest.mark.model
def test_bus_photo_gives_plausible_skeletons(estimator, bus):
    people = estimator.infer([bus], (480, 640))[0]
    # bus.jpg: four people standing in front of a bus (one cut by the left border).
    assert 3 <= len(people) <= 6
    assert all(p.score >= estimator.config.score_threshold for p in people)
    assert [p.score for p in people] == sorted((p.score for p in people), reverse=True)
    H, W = bus.shape[:2]
    for p in people:
        assert p.keypoints.shape == (17, 3)
        u0, v0, u1, v1 = p.box
        assert 0 <= u0 < u1 <= W and 0 <= v0 < v1 <= H
        seen = p.keypoints[p.keypoints[:, 2] > 0.5]
        margin = 0.15 * (v1 - v0)
        assert np.all((seen[:, 0] >= u0 - margin) & (seen[:, 0] <= u1 + margin))
        assert np.all((seen[:, 1] >= v0 - margin) & (seen[:, 1] <= v1 + margin))
    confident = [p for p in people if p.score > 0.8]
    assert len(confident) >= 3
    for p in confident:
        kp = p.keypoints
        neck_v = kp[[KP["left_shoulder"], KP["right_shoulder"]], 1].mean()
        ankle_v = kp[[KP["left_ankle"], KP["right_ankle"]], 1].mean()
        nose_v = kp[KP["nose"], 1]
        # standing people: head above neck above hips above ankles, ankles well below the neck
        assert nose_v < neck_v < kp[KP["left_hip"], 1] < ankle_v
        assert ankle_v - neck_v > 0.5 * (p.box[3] - p.box[1])


@pytest.mark.model
def test_keypoints_come_back_in_each_images_own_pixels(estimator, bus):
    # The same photo pasted at (300, 100) into a larger grey canvas: one batch of two different
    # sizes; every person must come back shifted by exactly that offset (within a few pixels).
    H, W = bus.shape[:2]
    canvas = np.full((H + 200, W + 600, 3), 114, np.uint8)
    canvas[100 : 100 + H, 300 : 300 + W] = bus
    plain, shifted = estimator.infer([bus, canvas], (640, 640))
    strong = [p for p in plain if p.score > 0.8]
    assert len(strong) >= 3
    for p in strong:
        neck = p.keypoints[5:7, :2].mean(axis=0) + (300, 100)
        dist = [np.linalg.norm(q.keypoints[5:7, :2].mean(axis=0) - neck) for q in shifted]
        assert min(dist) < 20


@pytest.mark.model
def test_batched_inference_equals_one_at_a_time(estimator, bus):
    zidane = cv2.imread(str(model_store.assets_dir() / "zidane.jpg"))
    together = estimator.infer([bus, zidane], (640, 480))
    alone = [estimator.infer([img], (640, 480))[0] for img in (bus, zidane)]
    for a, b in zip(together, alone):
        assert len(a) == len(b)
        for p, q in zip(a, b):
            assert np.allclose(p.keypoints, q.keypoints, atol=0.5)


@pytest.mark.model
def test_timing_is_split_into_stages(estimator, bus):
    timing: dict[str, float] = {}
    estimator.infer([bus], (480, 640), timing=timing)
    assert set(timing) == {"preprocess", "inference", "postprocess"}
    assert timing["inference"] > timing["postprocess"] >= 0


@pytest.mark.model
@pytest.mark.parametrize("image", [np.zeros((1, 1, 3), np.uint8), np.zeros((0, 10, 3), np.uint8), np.zeros((40, 40), np.uint8)])
def test_degenerate_images_are_input_errors(estimator, image):
    with pytest.raises(InputError):
        estimator.infer([image], (64, 64))


def test_missing_model_names_the_fetch_command(tmp_path):
    with pytest.raises(ModelError, match="panotrack model fetch"):
        PoseEstimator(tmp_path / "nope.onnx")


def test_corrupt_model_file_is_a_model_error(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"this is not a protobuf")
    with pytest.raises(ModelError, match="cannot be loaded"):
        PoseEstimator(bad)


@pytest.mark.parametrize("declared", ["c", 3])
def test_wrong_output_shape_model_is_rejected(tmp_path, declared):
    path = write_wrong_output_model(tmp_path / "wrong.onnx", declared)
    with pytest.raises(ModelError, match="expected \\[N, 56, anchors\\]"):
        PoseEstimator(path)


def test_corrupt_cached_model_asks_for_fetch_again(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    (cache / "models").mkdir(parents=True)
    (cache / "models" / model_store.ONNX_NAME).write_bytes(b"garbage")
    (cache / "models" / "manifest.json").write_text('{"onnx_sha256": "0000"}')
    monkeypatch.setenv("PANOTRACK_CACHE", str(cache))
    monkeypatch.delenv("PANOTRACK_MODEL", raising=False)
    with pytest.raises(ModelError, match="corrupt.*panotrack model fetch"):
        PoseEstimator()


# -- decoding the raw output (decode_output: array steps, no model needed) ----------------------


def _raw(anchors: list[tuple[float, float, float, float, float]]) -> np.ndarray:
    """[1, 56, A] output: per anchor (cx, cy, w, h, score); joint j at (cx + j, cy), score 0.5."""
    out = np.zeros((1, 56, len(anchors)), dtype=np.float32)
    for a, (cx, cy, w, h, s) in enumerate(anchors):
        out[0, :5, a] = (cx, cy, w, h, s)
        out[0, 5::3, a] = cx + np.arange(17)
        out[0, 6::3, a] = cy
        out[0, 7::3, a] = 0.5
    return out


def test_decode_by_hand_threshold_nms_order_clip():
    from panotrack.pipeline.detection.pose import Letterbox, decode_output

    lb = Letterbox(scale=0.5, pad_x=0, pad_y=20, width=200, height=120)  # input = image / 2 + (0, 20)
    out = _raw([
        (50, 60, 20, 40, 0.9),  # -> box (80, 40, 120, 120)
        (51, 60, 20, 40, 0.8),  # the same person shifted 1 px: IoU 0.9, suppressed
        (95, 30, 20, 20, 0.6),  # right edge past the image: u1 = 210 -> 200
        (30, 70, 10, 10, 0.1),  # below the threshold 0.25
        (10, 25, 10, 30, 0.7),  # top edge above the image: v0 = -20 -> 0
    ])
    [found] = decode_output(out, [lb], score_threshold=0.25, nms_iou=0.45, source="roi")
    assert [s.score for s in found] == pytest.approx([0.9, 0.7, 0.6])  # best first
    assert [s.box for s in found] == [(80.0, 40.0, 120.0, 120.0), (10.0, 0.0, 30.0, 40.0), (170.0, 0.0, 200.0, 40.0)]
    assert all(type(b) is float for s in found for b in s.box) and all(s.source == "roi" for s in found)
    kp = found[2].keypoints  # joints are not clipped: joint 16 at input x 95 + 16 -> u 222 > 200
    assert kp.shape == (17, 3) and kp.dtype == np.float64
    assert kp[16].tolist() == [222.0, 20.0, 0.5] and kp[0].tolist() == [190.0, 20.0, 0.5]


def test_decode_of_nothing_above_the_threshold_is_empty():
    from panotrack.pipeline.detection.pose import Letterbox, decode_output

    out = _raw([(50, 60, 20, 40, 0.2)])
    assert decode_output(np.concatenate([out, out]), [Letterbox(1.0, 0, 0, 640, 320)] * 2, 0.25, 0.45, ["a", "b"]) == [[], []]


def _decode_per_box(output, lb, thr, iou):
    """The decoding formula one box at a time (the reference the array version is held to)."""
    scores = output[4]
    keep = np.flatnonzero(scores >= thr)
    if keep.size == 0:
        return []
    cand = output[:, keep]
    cx, cy, bw, bh = cand[0], cand[1], cand[2], cand[3]
    xywh = np.stack([cx - bw / 2, cy - bh / 2, bw, bh], axis=1)
    sel = np.asarray(cv2.dnn.NMSBoxes(xywh.tolist(), cand[4].tolist(), thr, iou), dtype=int).reshape(-1)
    out = []
    for j in sel[np.argsort(-cand[4, sel])]:
        x, y, w, h = (float(v) for v in xywh[j])
        box = (min(max((x - lb.pad_x) / lb.scale, 0.0), lb.width), min(max((y - lb.pad_y) / lb.scale, 0.0), lb.height),
               min(max((x + w - lb.pad_x) / lb.scale, 0.0), lb.width), min(max((y + h - lb.pad_y) / lb.scale, 0.0), lb.height))
        kp = cand[5:, j].reshape(17, 3).astype(np.float64)
        kp[:, 0] = (kp[:, 0] - lb.pad_x) * (1.0 / lb.scale)
        kp[:, 1] = (kp[:, 1] - lb.pad_y) * (1.0 / lb.scale)
        out.append((box, kp, float(cand[4, j])))
    return out


def test_decode_equals_the_per_box_formula_on_random_outputs():
    from panotrack.pipeline.detection.pose import Letterbox, decode_output

    rng = np.random.default_rng(7)
    lbs = [Letterbox(1 / 3, 0, 0, 1920, 960), Letterbox(0.75, 16, 40, 768, 256)]
    for _ in range(30):
        out = np.empty((2, 56, 400), dtype=np.float32)
        out[:, 0] = rng.uniform(-20, 660, (2, 400))
        out[:, 1] = rng.uniform(-20, 340, (2, 400))
        out[:, 2:4] = rng.uniform(2, 120, (2, 2, 400))
        out[:, 4] = rng.uniform(0, 0.4, (2, 400))
        out[:, 5:] = rng.uniform(-50, 700, (2, 51, 400))
        got = decode_output(out, lbs, 0.25, 0.45, ["full", "roi"])
        for i, lb in enumerate(lbs):
            want = _decode_per_box(out[i], lb, 0.25, 0.45)
            assert len(got[i]) == len(want)
            for s, (box, kp, score) in zip(got[i], want):
                assert s.box == pytest.approx(box, rel=1e-15, abs=1e-12) and s.score == score
                assert np.array_equal(s.keypoints, kp)
