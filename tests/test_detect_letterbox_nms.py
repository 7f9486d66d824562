"""Letterbox vs ultralytics' recorded LetterBox and the textbook formula; NMS vs brute force."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from satsplat_addon.detect import batched_nms, box_iou, letterbox, letterbox_params, nms, read_rgb8

FIXTURE = Path(__file__).parent / "fixtures" / "ultralytics"


def test_letterbox_matches_recorded_ultralytics_letterbox():
    ref = json.loads((FIXTURE / "reference.json").read_text())["letterbox"]
    assert len(ref) >= 20
    for key, rec in ref.items():
        name, shape = key.split("@")
        new_hw = tuple(int(v) for v in shape.split("x"))
        rgb = read_rgb8(FIXTURE / "images" / name)
        boxed, lb = letterbox(rgb, new_hw)
        assert list(lb.resized_wh) == rec["new_unpad"], key
        assert (lb.top, lb.bottom, lb.left, lb.right) == (rec["top"], rec["bottom"], rec["left"], rec["right"]), key
        assert list(boxed.shape) == rec["shape"]
        bgr = np.ascontiguousarray(boxed[..., ::-1])
        assert hashlib.sha256(bgr.tobytes()).hexdigest() == rec["sha256_bgr"], key


def test_letterbox_textbook_formula_and_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(300):
        h, w = (int(v) for v in rng.integers(1, 2000, size=2))
        H, W = (int(v) * 32 for v in rng.integers(2, 25, size=2))
        lb = letterbox_params((h, w), (H, W))
        r = min(H / h, W / w)
        assert lb.resized_wh == (max(round(w * r), 1), max(round(h * r), 1))
        dw, dh = (W - lb.resized_wh[0]) / 2, (H - lb.resized_wh[1]) / 2
        assert (lb.left, lb.right, lb.top, lb.bottom) == (round(dw - 0.1), round(dw + 0.1),
                                                          round(dh - 0.1), round(dh + 0.1))
        assert lb.input_hw == (H, W)
        boxes = np.sort(rng.uniform(0, 1, size=(5, 2, 2)), axis=1).reshape(5, 4)[:, [0, 2, 1, 3]] * [w, h, w, h]
        np.testing.assert_allclose(lb.to_original(lb.to_input(boxes)), boxes, atol=1e-9)
    # no scale-up: a small image stays at its size; auto pads only to the stride
    lb = letterbox_params((100, 50), (640, 640), scaleup=False)
    assert lb.resized_wh == (50, 100) and lb.input_hw == (640, 640)
    lb = letterbox_params((480, 640), (640, 640), auto=True, stride=32)
    assert lb.resized_wh == (640, 480) and lb.input_hw == (480, 640)


def test_letterbox_pad_value_and_clipping():
    img = np.full((10, 40, 3), 7, np.uint8)
    boxed, lb = letterbox(img, (64, 64))
    assert lb.resized_wh == (64, 16) and lb.top == 24
    assert (boxed[:24] == 114).all() and (boxed[40:] == 114).all() and (boxed[24:40] == 7).all()
    out = lb.to_original(np.array([[-10, 0, 80, 64]]))
    np.testing.assert_allclose(out, [[0, 0, 40, 10]])


def _iou_ref(a, b):
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _nms_ref(boxes, scores, thr):
    """Brute force: visit by descending score; keep a box unless it overlaps a kept one by more than thr."""
    kept = []
    for i in sorted(range(len(boxes)), key=lambda k: (-scores[k], k)):
        if all(_iou_ref(boxes[i], boxes[j]) <= thr for j in kept):
            kept.append(i)
    return kept


def _random_boxes(rng, n):
    xy = rng.uniform(0, 100, size=(n, 2))
    return np.concatenate([xy, xy + rng.uniform(1, 40, size=(n, 2))], 1)


def test_box_iou_vs_loop():
    rng = np.random.default_rng(1)
    a, b = _random_boxes(rng, 7), _random_boxes(rng, 9)
    ref = np.array([[_iou_ref(x, y) for y in b] for x in a])
    np.testing.assert_allclose(box_iou(a, b), ref, atol=1e-12)
    assert box_iou(np.array([[1, 1, 1, 1.0]]), np.array([[1, 1, 1, 1.0]]))[0, 0] == 0.0


@pytest.mark.parametrize("thr", [0.3, 0.5, 0.7])
def test_nms_vs_brute_force(thr):
    rng = np.random.default_rng(int(thr * 10))
    for _ in range(30):
        n = int(rng.integers(0, 80))
        boxes, scores = _random_boxes(rng, n), rng.random(n)
        assert nms(boxes, scores, thr).tolist() == _nms_ref(boxes, scores, thr)


def test_batched_nms_is_per_class_and_sorted_by_score():
    rng = np.random.default_rng(5)
    for _ in range(20):
        n = int(rng.integers(1, 90))
        boxes, scores, cls = _random_boxes(rng, n), rng.random(n), rng.integers(0, 4, size=n)
        keep = batched_nms(boxes, scores, cls, 0.6)
        ref = []
        for c in range(4):
            idx = np.flatnonzero(cls == c)
            ref += [int(idx[k]) for k in _nms_ref(boxes[idx], scores[idx], 0.6)]
        assert sorted(keep.tolist()) == sorted(ref)
        assert np.all(np.diff(scores[keep]) <= 0)
        # ultralytics' trick: offset each class far apart, then one plain NMS
        offset = boxes + cls[:, None] * 1000.0
        assert keep.tolist() == nms(offset, scores, 0.6).tolist()


def test_nms_edge_cases_vs_brute_force():
    """What torchvision.ops.nms defines (it cannot load beside the CPU torch 2.13 here, so the
    float64 brute force stands in): IoU exactly at the threshold is kept (suppress only above it),
    equal scores keep input order, zero-area and identical boxes, empty input."""
    # IoU of box 0 with box 1 and with box 2 is 1/2 exactly; boxes 3, 4 have zero area (IoU 0)
    boxes = np.array([[0, 0, 2, 1], [0, 0, 1, 1], [0, 0, 4, 1], [5, 5, 5, 9], [5, 5, 5, 9], [0, 0, 2, 1.0]])
    scores = np.array([0.9, 0.8, 0.8, 0.5, 0.5, 0.9])
    for thr in (0.25, 0.5, 0.49, 0.0):
        assert nms(boxes, scores, thr).tolist() == _nms_ref(boxes, scores, thr), thr
    assert nms(boxes, scores, 0.5).tolist() == [0, 1, 2, 3, 4]  # the duplicate of box 0 goes; IoU 0.5 stays
    assert nms(boxes, scores, 0.49).tolist() == [0, 3, 4]
    assert nms(np.zeros((0, 4)), np.zeros(0), 0.5).tolist() == []
    rng = np.random.default_rng(11)
    for _ in range(20):  # many ties: scores on a coarse grid, boxes on an integer grid
        n = int(rng.integers(1, 60))
        xy = rng.integers(0, 20, size=(n, 2)).astype(float)
        b = np.concatenate([xy, xy + rng.integers(1, 8, size=(n, 2))], 1)
        sc = rng.integers(0, 4, size=n) / 4.0
        for thr in (0.2, 0.5):
            assert nms(b, sc, thr).tolist() == _nms_ref(b, sc, thr)