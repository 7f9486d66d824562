"""Threshold search: splits, tuning on validation only, reporting on test, with a test-local AP."""

import numpy as np
import pytest

from satsplat_addon.detections import Detections
from satsplat_addon.ensemble import (SatSplatParams, Split, WBFParams, ensemble_frames, grid_search, satsplat_yolo,
                                     split_by_group, split_frames)
from satsplat_addon.errors import SatSplatError


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def ap50(preds, gts):
    """Tiny reference: per-class all-point AP at IoU 0.5 (greedy by score), mean over GT classes."""
    aps = []
    for c in sorted({int(k) for g in gts for k in g.classes}):
        dets, n_gt = [], 0
        for f, (p, g) in enumerate(zip(preds, gts)):
            n_gt += int(np.sum(g.classes == c))
            dets += [(s, f, b) for b, k, s in zip(p.boxes, p.classes, p.scores) if k == c]
        dets.sort(key=lambda t: -t[0])
        used, tp = set(), []
        for s, f, b in dets:
            cands = [(iou(b, gb), j) for j, (gb, k) in enumerate(zip(gts[f].boxes, gts[f].classes)) if k == c]
            best = max(cands, default=(0.0, -1))
            ok = best[0] >= 0.5 and (f, best[1]) not in used
            if ok:
                used.add((f, best[1]))
            tp.append(ok)
        tp = np.array(tp, float)
        if len(tp) == 0:
            aps.append(0.0)
            continue
        rec = np.cumsum(tp) / n_gt
        prec = np.cumsum(tp) / np.arange(1, len(tp) + 1)
        prec = np.maximum.accumulate(prec[::-1])[::-1]
        aps.append(float(np.sum(np.diff(np.concatenate([[0], rec])) * prec)))
    return float(np.mean(aps))


PARTS = np.array([[100, 100, 300, 250], [320, 120, 360, 160], [20, 100, 90, 250], [150, 60, 175, 90]], float)
CLS = np.array([1, 0, 2, 3])


def synthetic(n_frames=24, m=6, seed=0):
    """Real detector misses parts 40% of the time and fires a false positive; renders see most parts."""
    rng = np.random.default_rng(seed)
    reals, renders, gts = [], [], []
    for _ in range(n_frames):
        shift = rng.normal(0, 2, 2)
        gt = PARTS + np.r_[shift, shift]
        gts.append(Detections(gt, CLS))
        seen = rng.random(4) < 0.6
        seen[0] = True
        boxes = gt[seen] + rng.normal(0, 1.5, (seen.sum(), 4))
        fp = rng.uniform(400, 600, 2)
        reals.append(Detections(np.vstack([boxes, np.r_[fp, fp + 20]]), np.r_[CLS[seen], 3],
                                np.r_[rng.uniform(0.4, 0.95, seen.sum()), 0.45]))
        rs = []
        ghost = rng.uniform(0, 500, 2)  # a render artefact some renders report
        for _ in range(m):
            see = rng.random(4) < 0.8
            cls = np.where(rng.random(see.sum()) < 0.8, CLS[see], rng.integers(0, 4, see.sum()))
            boxes = gt[see] + rng.normal(0, 4, (see.sum(), 4))
            if rng.random() < 0.4:
                boxes, cls = np.vstack([boxes, np.r_[ghost, ghost + 30]]), np.r_[cls, 0]
            rs.append(Detections(boxes, cls, rng.uniform(0.3, 0.9, len(cls))))
        renders.append(rs)
    return reals, renders, gts


def test_split_frames_blocks_are_disjoint_cover_everything_and_are_seeded():
    s = split_frames(80, val_fraction=0.5, block=8, seed=3)
    assert sorted(s.val + s.test) == list(range(80)) and not set(s.val) & set(s.test)
    assert len(s.val) == 40
    for part in (s.val, s.test):  # whole blocks only
        assert all(sum(1 for i in part if i // 8 == b) == 8 for b in {i // 8 for i in part})
    assert split_frames(80, 0.5, 8, 3) == s
    assert split_frames(80, 0.5, 8, 4) != s
    with pytest.raises(SatSplatError):
        split_frames(5, block=8)


def test_split_by_group():
    labels = ["known", "known", "unknown", "cad", "unknown"]
    s = split_by_group(labels, val_labels=["unknown"])
    assert s.val == (2, 4) and s.test == (0, 1, 3)
    auto = split_by_group(labels, seed=1)
    assert sorted(auto.val + auto.test) == list(range(5))
    assert {labels[i] for i in auto.val}.isdisjoint({labels[i] for i in auto.test})
    with pytest.raises(SatSplatError, match="overlap"):
        Split((0, 1), (1, 2))


def test_grid_search_tunes_on_validation_only_and_reports_on_test():
    reals, renders, gts = synthetic()
    split = split_frames(len(reals), 0.5, block=4, seed=0)
    calls = []

    def score(preds, gt):
        calls.append(tuple(id(g) for g in gt))
        return ap50(preds, gt)

    grid = {"group_iou": (0.3, 0.7), "min_purity": (0.2, 0.6), "merge_iou": (0.5,), "fuse_iou": (0.3, 0.5)}
    res = grid_search(reals, renders, gts, score, split, grid)
    test_ids = {id(gts[i]) for i in split.test}
    val_ids = tuple(id(gts[i]) for i in split.val)
    touching_test = [c for c in calls if test_ids & set(c)]
    assert len(touching_test) == 2  # the chosen combination and the baseline, nothing else
    assert sum(c == val_ids for c in calls) == 8 + 1  # every combination + the baseline
    assert len(res.table) == 8
    best = max(res.table, key=lambda r: r["val_score"])
    assert res.val_score == best["val_score"]
    assert {k: res.best[k] for k in grid} == {k: best[k] for k in grid}
    chosen = ensemble_frames([reals[i] for i in split.test], [renders[i] for i in split.test], res.params)
    assert res.test_score == pytest.approx(ap50([r.detections for r in chosen], [gts[i] for i in split.test]))
    assert res.baseline_test == pytest.approx(ap50([reals[i] for i in split.test], [gts[i] for i in split.test]))
    # the renders see what the real frame misses: the ensemble must help on this data
    assert res.val_score > res.baseline_val + 0.1 and res.test_score > res.baseline_test + 0.1
    assert res.to_json()["split"]["val"] == list(split.val)


def test_grid_ties_go_to_the_first_combination():
    reals, renders, gts = synthetic(8)
    res = grid_search(reals, renders, gts, lambda p, g: 1.0, split_frames(8, block=2), {"fuse_iou": (0.4, 0.5, 0.6)})
    assert res.best == {"fuse_iou": 0.4}


def test_grid_search_for_wbf_and_bad_grids():
    reals, renders, gts = synthetic(8)
    split = split_frames(8, block=2)
    res = grid_search(reals, renders, gts, ap50, split, {"iou_thr": (0.4, 0.6)}, method="wbf")
    assert isinstance(res.params, WBFParams) and len(res.table) == 2
    with pytest.raises(SatSplatError, match="not a parameter"):
        grid_search(reals, renders, gts, ap50, split, {"nonsense": (1,)})
    with pytest.raises(SatSplatError, match="must be a number"):
        grid_search(reals, renders, gts, ap50, split, {"group_iou": (2.0,)})
    with pytest.raises(SatSplatError, match="finite"):
        grid_search(reals, renders, gts, lambda p, g: float("nan"), split, {"fuse_iou": (0.5,)})


def test_ensemble_frames_methods_agree_with_direct_calls():
    reals, renders, gts = synthetic(4)
    p = SatSplatParams(fuse_iou=0.4)
    out = ensemble_frames(reals, renders, p, method="satsplat")
    for r, real, rs in zip(out, reals, renders):
        np.testing.assert_array_equal(r.detections.boxes, satsplat_yolo(real, rs, p).detections.boxes)
    same = ensemble_frames(reals, renders, method="real")
    assert all(np.array_equal(a.detections.boxes, b.boxes) for a, b in zip(same, reals))
    assert len(ensemble_frames(reals, renders, method="wbf")) == 4
    with pytest.raises(SatSplatError, match="unknown ensemble method"):
        ensemble_frames(reals, renders, method="vote")
    with pytest.raises(SatSplatError, match="takes SatSplatParams"):
        ensemble_frames(reals, renders, WBFParams(), method="satsplat")
    with pytest.raises(SatSplatError, match="render detections"):
        ensemble_frames(reals, renders[:2])


def toy_world(kind, n=30, m=8, seed=0):
    """'known': a good real detector, renders of a blurry model that mostly miss the small parts;
    'unknown': a poor real detector (misses, false positives), renders that each see most parts."""
    rng = np.random.default_rng(seed)
    small = np.array([False, True, False, True])
    reals, renders, gts = [], [], []
    for _ in range(n):
        gt = PARTS + rng.normal(0, 2, 4)
        gts.append(Detections(gt, CLS))
        rec, conf, n_fp = (0.95, 0.8, 0.3) if kind == "known" else (0.5, 0.5, 1.5)
        seen = rng.random(4) < rec
        fp = rng.uniform(380, 600, (rng.poisson(n_fp), 2))
        scores = np.r_[rng.normal(conf, 0.1, seen.sum()), rng.normal(0.45, 0.1, len(fp))]
        reals.append(Detections(np.vstack([gt[seen] + rng.normal(0, 1.5, (seen.sum(), 4)), np.hstack([fp, fp + 25])]),
                                np.r_[CLS[seen], rng.integers(0, 4, len(fp))], np.clip(scores, 0.05, 0.99)))
        vis = np.where(small, 0.15, 0.9) if kind == "known" else np.full(4, 0.75)
        rs = []
        for _ in range(m):
            see = rng.random(4) < vis
            rs.append(Detections(gt[see] + rng.normal(0, 3, (see.sum(), 4)), CLS[see],
                                 rng.uniform(0.4, 0.8, see.sum())))
        renders.append(rs)
    return reals, renders, gts


def test_safeguards_protect_the_known_satellite_and_keep_the_unknown_gain():
    gains = {}
    for kind in ("known", "unknown"):
        reals, renders, gts = toy_world(kind)
        base = ap50(reals, gts)
        for name, p in (("paper", SatSplatParams.paper()), ("protected", SatSplatParams())):
            gains[kind, name] = ap50([r.detections for r in ensemble_frames(reals, renders, p)], gts) - base
    # the literal method erases the small parts the renders miss; the safeguards keep them
    assert gains["known", "paper"] < -0.1
    assert gains["known", "protected"] >= -0.01
    assert gains["unknown", "protected"] >= 0.05 and gains["unknown", "paper"] >= 0.05


def test_split_gap_keeps_neighbours_of_validation_frames_out_of_test():
    plain = split_frames(84, 0.5, block=6, seed=0)
    gapped = split_frames(84, 0.5, block=6, seed=0, gap=1, circular=True)
    assert gapped.val == plain.val and set(gapped.test) < set(plain.test)
    val = set(gapped.val)
    for t in gapped.test:  # no test frame touches a validation frame, across the orbit's seam too
        assert (t - 1) % 84 not in val and (t + 1) % 84 not in val
    dropped = set(plain.test) - set(gapped.test)
    assert all(((t - 1) % 84 in val) or ((t + 1) % 84 in val) for t in dropped)
