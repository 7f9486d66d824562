"""Weighted-boxes fusion against hand-computed fusions (and ensemble-boxes 1.0.9 when present).

The reference check loads only ``ensemble_boxes_wbf.py`` from an installed ``ensemble-boxes``
(its package ``__init__`` imports numba, which the project does not need); without the package it
is skipped. Install it for the check with ``pip install --no-deps ensemble-boxes==1.0.9``.
"""

import importlib.util
import os

import numpy as np
import pytest

from satsplat_addon.detections import Detections
from satsplat_addon.ensemble import WBFParams, wbf_renders, weighted_boxes_fusion


def det(boxes, classes, scores):
    return Detections(np.asarray(boxes, float).reshape(-1, 4), classes, scores)


b0, b1 = [0, 0, 10, 10], [1, 1, 11, 11]  # IoU 81/119 = 0.68


def test_two_models_fuse_into_the_score_weighted_mean():
    out, n = weighted_boxes_fusion([det([b0], [0], [0.9]), det([b1], [0], [0.6])], iou_thr=0.55)
    np.testing.assert_allclose(out.boxes, [[0.4, 0.4, 10.4, 10.4]])
    assert out.scores[0] == pytest.approx(0.75)  # mean 0.75 x min(2, 2) / 2
    assert n.tolist() == [2]


def test_model_weights_enter_coordinates_and_score():
    out, _ = weighted_boxes_fusion([det([b0], [0], [0.9]), det([b1], [0], [0.6])], weights=[2, 1])
    np.testing.assert_allclose(out.boxes[0], (1.8 * np.array(b0) + 0.6 * np.array(b1)) / 2.4)
    assert out.scores[0] == pytest.approx(1.2 * 2 / 3)
    out, _ = weighted_boxes_fusion([det([b0], [0], [0.9]), det([b1], [0], [0.6])], weights=[2, 1], conf_type="max")
    assert out.scores[0] == pytest.approx(1.8 / 2)


def test_a_box_seen_by_one_of_three_models_is_discounted():
    out, _ = weighted_boxes_fusion([det([b0], [0], [0.9]), Detections.empty(), Detections.empty()])
    assert out.scores[0] == pytest.approx(0.3)
    np.testing.assert_allclose(out.boxes[0], b0)


def test_classes_never_fuse_and_threshold_is_strict():
    out, _ = weighted_boxes_fusion([det([b0], [0], [0.9]), det([b1], [1], [0.6])])
    assert sorted(out.classes.tolist()) == [0, 1]
    half = [0, 0, 10, 5]  # IoU with b0 exactly 0.5
    out, _ = weighted_boxes_fusion([det([b0], [0], [0.9]), det([half], [0], [0.6])], iou_thr=0.5)
    assert len(out) == 2
    out, _ = weighted_boxes_fusion([det([b0], [0], [0.9]), det([half], [0], [0.6])], iou_thr=0.49)
    assert len(out) == 1


def test_matching_uses_the_running_fused_box():
    # c overlaps a by 0.52 (< 0.55) but overlaps the fusion of a and b by more: it joins
    a, b, c = [0, 0, 10, 10], [2, 0, 12, 10], [3.1, 0, 13.1, 10]
    out, n = weighted_boxes_fusion([det([a], [0], [0.9]), det([b], [0], [0.9]), det([c], [0], [0.5])])
    assert n.tolist() == [3]


def test_skip_box_thr_and_zero_area():
    out, _ = weighted_boxes_fusion([det([b0, [5, 5, 5, 9]], [0, 0], [0.2, 0.9])], skip_box_thr=0.3)
    assert len(out) == 0


def test_wbf_renders_baseline_with_and_without_the_real_frame():
    renders = [det([b0], [0], [0.8]), det([b1], [0], [0.6]), Detections.empty()]
    real = det([[0, 0, 10, 10]], [0], [1.0])
    r = wbf_renders(real, renders, WBFParams())
    assert r.info["models"] == 3 and r.detections.scores[0] == pytest.approx(0.7 * 2 / 3)
    r = wbf_renders(real, renders, WBFParams(real_weight=2.0))
    assert r.info["models"] == 4 and r.info["cluster_size"] == [3]
    # weighted scores 2.0, 0.8, 0.6: mean 3.4/3 x min(4, 3) / 5
    assert r.detections.scores[0] == pytest.approx(3.4 / 3 * 3 / 5)
    assert r.origin == ("wbf",)


def _reference():
    spec = importlib.util.find_spec("ensemble_boxes")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = os.path.join(list(spec.submodule_search_locations)[0], "ensemble_boxes_wbf.py")
    if not os.path.exists(path):
        return None
    mod_spec = importlib.util.spec_from_file_location("_ensemble_boxes_wbf_reference", path)
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    return mod.weighted_boxes_fusion


@pytest.mark.reference
def test_matches_ensemble_boxes_reference():
    ref = _reference()
    if ref is None:
        pytest.skip("ensemble-boxes is not installed: make test-reference installs it")
    for seed in range(40):
        _compare(ref, np.random.default_rng(seed))


def _compare(ref, rng):
    centres = rng.uniform(0.15, 0.85, (5, 2))
    models, weights = [], rng.uniform(0.5, 2.0, 4)
    for _ in range(4):
        k = rng.integers(0, 6)
        pick = rng.integers(0, 5, k)
        wh = rng.uniform(0.05, 0.2, (k, 2))
        c = centres[pick] + rng.normal(0, 0.02, (k, 2))
        boxes = np.clip(np.hstack([c - wh / 2, c + wh / 2]), 0, 1)
        models.append(det(boxes, rng.integers(0, 2, k), rng.uniform(0.05, 1.0, k)))
    for conf_type in ("avg", "max"):
        mine, _ = weighted_boxes_fusion(models, weights, iou_thr=0.5, skip_box_thr=0.1, conf_type=conf_type)
        rb, rs, rl = ref([m.boxes for m in models], [m.scores for m in models], [m.classes for m in models],
                         weights=list(weights), iou_thr=0.5, skip_box_thr=0.1, conf_type=conf_type)
        assert len(mine) == len(rb)
        order_ref = np.lexsort((rb[:, 0], -np.round(rs, 6)))
        order_mine = np.lexsort((mine.boxes[:, 0], -np.round(mine.scores, 6)))
        np.testing.assert_allclose(mine.boxes[order_mine], rb[order_ref], atol=1e-6)  # float32 in the reference
        np.testing.assert_allclose(mine.scores[order_mine], rs[order_ref], atol=1e-6)
        np.testing.assert_array_equal(mine.classes[order_mine], rl[order_ref].astype(int))
