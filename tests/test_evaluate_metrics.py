"""Evaluator vs pycocotools (the oracle for AP) and vs hand-computed precision/recall."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from satsplat_addon.detections import CLASSES, Detections
from satsplat_addon.errors import SatSplatError
from satsplat_addon.evaluate import evaluate_detections, match_one
from satsplat_addon.evaluate.metrics import CONF_GRID, coco_ap, pr_curves

pycocotools = pytest.importorskip("pycocotools", reason="pycocotools is the test oracle (dev extra)")
from pycocotools.coco import COCO  # noqa: E402
from pycocotools.cocoeval import COCOeval  # noqa: E402


def _random_scene(rng, n_images=12, n_classes=5, empty_pred=(3,), no_gt_class=4):
    """Ground truth with jittered detections around it plus clutter; class ``no_gt_class`` has no GT."""
    gts, preds = {}, {}
    for i in range(n_images):
        w, h = int(rng.integers(200, 640)), int(rng.integers(150, 480))
        n = int(rng.integers(0, 9))
        xy = rng.uniform([0, 0], [w * 0.8, h * 0.8], size=(n, 2))
        wh = rng.uniform(8, 90, size=(n, 2))
        gboxes = np.concatenate([xy, xy + wh], 1)
        gcls = rng.integers(0, n_classes - 1, size=n)
        gts[f"im{i}"] = Detections(gboxes, gcls)
        if i in empty_pred:
            preds[f"im{i}"] = Detections.empty()
            continue
        # jittered copies (some duplicated, some with the wrong class), then random clutter
        k = rng.random(n) < 0.85
        jit = gboxes[k] + rng.normal(0, 6, size=(k.sum(), 4))
        pcls = np.where(rng.random(k.sum()) < 0.9, gcls[k], rng.integers(0, n_classes, size=k.sum()))
        dup = jit + rng.normal(0, 3, size=jit.shape)
        m = int(rng.integers(0, 8))
        cxy = rng.uniform([0, 0], [w * 0.8, h * 0.8], size=(m, 2))
        clutter = np.concatenate([cxy, cxy + rng.uniform(5, 80, size=(m, 2))], 1)
        boxes = np.concatenate([jit, dup, clutter])
        boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2] + 1)
        cls = np.concatenate([pcls, pcls, rng.integers(0, n_classes, size=m)])
        cls[cls == no_gt_class - 1] = np.where(rng.random((cls == no_gt_class - 1).sum()) < 0.2, no_gt_class,
                                               no_gt_class - 1)
        preds[f"im{i}"] = Detections(boxes, cls, rng.random(len(boxes)))
    return gts, preds


def _pycocotools(gts, preds, n_classes, max_dets=100):
    images, anns, res = [], [], []
    for i, (name, g) in enumerate(gts.items(), 1):
        images.append({"id": i, "file_name": name, "width": 640, "height": 480})
        for b, c in zip(g.boxes, g.classes):
            anns.append({"id": len(anns) + 1, "image_id": i, "category_id": int(c) + 1, "iscrowd": 0,
                         "bbox": [b[0], b[1], b[2] - b[0], b[3] - b[1]], "area": (b[2] - b[0]) * (b[3] - b[1])})
        p = preds.get(name)
        if p is not None:
            for b, c, s in zip(p.boxes, p.classes, p.scores):
                res.append({"image_id": i, "category_id": int(c) + 1, "score": float(s),
                            "bbox": [b[0], b[1], b[2] - b[0], b[3] - b[1]]})
    coco = COCO()
    coco.dataset = {"images": images, "annotations": anns,
                    "categories": [{"id": c + 1, "name": f"c{c}"} for c in range(n_classes)]}
    with contextlib.redirect_stdout(io.StringIO()):
        coco.createIndex()
        dt = coco.loadRes(res) if res else COCO()
        ev = COCOeval(coco, dt, "bbox")
        ev.params.maxDets = [1, max(1, max_dets // 2), max_dets]  # pycocotools sorts these; ours is last
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    prec = ev.eval["precision"][:, :, :, 0, 2]  # T, R, K at area 'all', maxDets[2]
    if max_dets == 100:  # pycocotools' own summary numbers exist only for its default 100
        assert ev.stats[1] == pytest.approx(np.mean(prec[0][prec[0] > -1]), abs=1e-15)
    per_class = []
    for k in range(n_classes):
        pk = prec[:, :, k]
        per_class.append((np.mean(pk[0][pk[0] > -1]) if np.any(pk[0] > -1) else np.nan,
                          np.mean(pk[pk > -1]) if np.any(pk > -1) else np.nan))
    return np.mean(prec[0][prec[0] > -1]), np.mean(prec[prec > -1]), per_class


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_map_matches_pycocotools(seed):
    rng = np.random.default_rng(seed)
    n_classes = 5
    gts, preds = _random_scene(rng, n_classes=n_classes)
    names = tuple(f"c{c}" for c in range(n_classes))
    res = evaluate_detections(preds, gts, names)
    map50, map5095, per_class = _pycocotools(gts, preds, n_classes)
    assert abs(res.map50 - map50) <= 1e-6
    assert abs(res.map50_95 - map5095) <= 1e-6
    for c, (ap50, ap) in zip(res.classes, per_class):
        if np.isnan(ap50):
            assert c.n_gt == 0 and np.isnan(c.ap50)  # class with detections but no GT: excluded like pycocotools
        else:
            assert abs(c.ap50 - ap50) <= 1e-6 and abs(c.ap50_95 - ap) <= 1e-6
    assert any(c.n_gt == 0 and c.n_pred > 0 for c in res.classes)


def test_max_dets_cap_matches_pycocotools():
    rng = np.random.default_rng(7)
    gts, preds = _random_scene(rng, n_images=6, n_classes=3, empty_pred=(), no_gt_class=2)
    res = evaluate_detections(preds, gts, ("a", "b", "c"), max_dets=3)
    map50, map5095, _ = _pycocotools(gts, preds, 3, max_dets=3)
    assert abs(res.map50 - map50) <= 1e-6 and abs(res.map50_95 - map5095) <= 1e-6


def test_class_with_gt_but_no_detections_scores_zero():
    gts = {"a": Detections([[0, 0, 10, 10], [20, 20, 30, 30]], [0, 1])}
    preds = {"a": Detections([[0, 0, 10, 10]], [0], [0.9])}
    res = evaluate_detections(preds, gts, CLASSES)
    by = {c.name: c for c in res.classes}
    assert by["antenna"].ap50 == pytest.approx(1.0) and by["body"].ap50 == 0.0
    assert res.map50 == pytest.approx(0.5)
    assert np.isnan(by["thruster"].ap50)  # no GT, no detections: not part of the mean


def test_matching_greedy_by_score_and_threshold():
    gt = np.array([[0, 0, 10, 10], [0, 0, 10, 9.0]])
    # the lower-scored detection overlaps gt 0 best, but the higher-scored one takes it first
    dets = np.array([[0, 0, 10, 10], [0, 0, 10, 9.5]])
    scores, tp = match_one(dets, np.array([0.9, 0.8]), gt, np.array([0.5, 0.95]))
    assert scores.tolist() == [0.9, 0.8]
    assert tp[:, 0].tolist() == [True, True]           # second takes gt 1 (IoU 0.947)
    assert tp[:, 1].tolist() == [True, False]          # at 0.95 only the exact one matches
    # IoU exactly at the threshold matches (pycocotools: not '< threshold')
    s, tp = match_one(np.array([[0, 0, 10, 10]]), np.array([1.0]), np.array([[0, 0, 10, 5.0]]), np.array([0.5]))
    assert tp[0, 0]


def test_ap_hand_computed():
    # 3 GT; detections by score: TP, FP, TP -> precision 1, 1/2, 2/3 at recall 1/3, 1/3, 2/3
    # monotone precision: 1 up to recall 1/3, 2/3 up to 2/3, then 0 -> 101-point mean
    ap = coco_ap(np.array([0.9, 0.8, 0.7]), np.array([True, False, True]), 3)
    r = np.linspace(0, 1, 101)
    expected = np.where(r <= 1 / 3 + 1e-12, 1.0, np.where(r <= 2 / 3 + 1e-12, 2 / 3, 0.0)).mean()
    assert ap == pytest.approx(expected, abs=1e-12)


def _interp_reference(c, scores, values, above):
    """Value of a score-sorted step sequence at confidence c, linear between neighbouring scores."""
    if c < scores[-1]:
        return values[-1]
    if c > scores[0]:
        return above
    for k in range(len(scores) - 1):
        if scores[k] >= c >= scores[k + 1]:
            t = (scores[k] - c) / (scores[k] - scores[k + 1])
            return values[k] + t * (values[k + 1] - values[k])
    return values[0]


def test_precision_recall_curves_interpolate_over_confidence():
    # one class, 4 GT; by score: TP, TP, FP, TP, FP
    scores = np.array([0.9, 0.8, 0.6, 0.3, 0.2])
    tp = np.array([1, 1, 0, 1, 0], dtype=bool)
    p, r = pr_curves(scores[::-1].copy(), tp[::-1].copy(), 4)  # any input order
    prec = np.array([1, 1, 2 / 3, 3 / 4, 3 / 5])
    rec = np.array([1, 2, 2, 3, 3]) / 4
    for j in range(0, len(CONF_GRID), 37):
        c = CONF_GRID[j]
        assert p[j] == pytest.approx(_interp_reference(c, scores, prec, 1.0), abs=1e-12)
        assert r[j] == pytest.approx(_interp_reference(c, scores, rec, 0.0), abs=1e-12)


def test_precision_recall_at_best_mean_f1():
    rng = np.random.default_rng(3)
    gts, preds = _random_scene(rng, n_images=8, n_classes=3, empty_pred=(2,), no_gt_class=2)
    res = evaluate_detections(preds, gts, ("a", "b", "c"))
    with_gt = [c for c in res.classes if c.n_gt]
    # brute force: mean F1 at every grid confidence from per-class curves, smoothed by a 101-wide box
    # filter with edge padding (10% of the 1000-point range), then the best index
    from satsplat_addon.evaluate import match_all

    m = match_all(preds, gts, [c.class_id for c in with_gt])
    curves = [pr_curves(m[c.class_id].scores, m[c.class_id].tp[:, 0], c.n_gt) for c in with_gt]
    f1 = np.mean([2 * p * r / (p + r + 1e-16) for p, r in curves], axis=0)
    padded = [f1[0]] * 50 + list(f1) + [f1[-1]] * 50
    smooth = [sum(padded[i:i + 101]) / 101 for i in range(1000)]
    best = int(np.argmax(smooth))
    assert res.conf_threshold == pytest.approx(CONF_GRID[best])
    for c, (p, r) in zip(with_gt, curves):
        assert c.precision == pytest.approx(p[best]) and c.recall == pytest.approx(r[best])
    assert res.precision == pytest.approx(np.mean([c.precision for c in with_gt]))
    # perfect predictions: P = R = 1 and mAP = 1
    perfect = {k: Detections(g.boxes, g.classes, np.linspace(0.9, 0.5, len(g))) for k, g in gts.items()}
    res = evaluate_detections(perfect, gts, ("a", "b", "c"))
    assert res.precision == pytest.approx(1.0) and res.recall == pytest.approx(1.0)
    assert res.map50 == pytest.approx(1.0) and res.map50_95 == pytest.approx(1.0)


def test_prediction_without_ground_truth_image_is_an_error():
    with pytest.raises(SatSplatError, match="no ground truth"):
        evaluate_detections({"b": Detections.empty()}, {"a": Detections.empty(with_scores=False)})


@pytest.mark.reference
def test_precision_recall_match_ultralytics_ap_per_class():
    metrics = pytest.importorskip("ultralytics.utils.metrics", reason="make test-reference installs ultralytics")
    from satsplat_addon.evaluate import match_all

    for seed in range(3):
        rng = np.random.default_rng(seed)
        gts, preds = _random_scene(rng, n_classes=4, no_gt_class=3)
        res = evaluate_detections(preds, gts, ("a", "b", "c", "d"))
        m = match_all(preds, gts, range(4))
        tp = np.concatenate([m[c].tp for c in range(4)])
        conf = np.concatenate([m[c].scores for c in range(4)])
        pred_cls = np.concatenate([np.full(len(m[c].scores), c) for c in range(4)])
        target_cls = np.concatenate([g.classes for g in gts.values()])
        out = metrics.ap_per_class(tp, conf, pred_cls, target_cls)
        p, r, classes = out[2], out[3], out[6]
        by = {c.class_id: c for c in res.classes}
        for k, c in enumerate(classes):
            assert by[int(c)].precision == pytest.approx(p[k], abs=1e-9)
            assert by[int(c)].recall == pytest.approx(r[k], abs=1e-9)
