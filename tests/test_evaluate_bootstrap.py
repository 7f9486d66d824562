"""Block-bootstrap intervals and paired tests of mAP@0.5 (evaluate/bootstrap.py)."""

import numpy as np
import pytest

from satsplat_addon.detections import Detections
from satsplat_addon.errors import SatSplatError
from satsplat_addon.evaluate.bootstrap import FrameMatches, bootstrap_map50, paired_bootstrap
from satsplat_addon.evaluate.metrics import evaluate_detections


def _frames(rng, n=24, noise=4.0, miss=0.3, fp=2):
    gts, preds = [], []
    for _ in range(n):
        k = int(rng.integers(1, 5))
        xy = rng.uniform(0, 200, (k, 2))
        wh = rng.uniform(8, 60, (k, 2))
        g = Detections(np.concatenate([xy, xy + wh], 1), rng.integers(0, 4, k))
        keep = rng.random(k) > miss
        b = g.boxes[keep] + rng.normal(0, noise, (int(keep.sum()), 4))
        extra = np.concatenate([rng.uniform(0, 200, (fp, 2)), rng.uniform(0, 200, (fp, 2)) + 20], 1)
        boxes = np.concatenate([b, extra])
        preds.append(Detections(boxes, np.concatenate([g.classes[keep], rng.integers(0, 4, fp)]),
                                rng.uniform(0.05, 1.0, len(boxes))))
        gts.append(g)
    return preds, gts


def test_frame_matches_reproduce_the_evaluator():
    preds, gts = _frames(np.random.default_rng(0))
    names = [f"f{i}" for i in range(len(gts))]
    want = evaluate_detections(dict(zip(names, preds)), dict(zip(names, gts))).map50
    fm = FrameMatches(preds, gts)
    assert fm.map50() == pytest.approx(want, abs=1e-12)
    # a multiset of frames scores like the evaluator on the frames copied under new names
    idx = [3, 3, 5, 0, 7, 7, 7]
    want = evaluate_detections({f"c{j}": preds[i] for j, i in enumerate(idx)},
                               {f"c{j}": gts[i] for j, i in enumerate(idx)}).map50
    assert fm.map50(idx) == pytest.approx(want, abs=1e-12)


def test_intervals_and_paired_tests():
    rng = np.random.default_rng(1)
    preds, gts = _frames(rng)
    ci = bootstrap_map50(preds, gts, block=4, n_boot=300, seed=2)
    assert ci.low <= ci.estimate <= ci.high and ci.high - ci.low > 0.01
    same = paired_bootstrap(preds, preds, gts, block=4, n_boot=100)
    assert same.estimate == 0 and same.low == 0 and same.high == 0 and same.p_value == 1.0
    # B = A plus every ground-truth box at top score: better on every replicate
    better = [Detections(np.concatenate([p.boxes, g.boxes]), np.concatenate([p.classes, g.classes]),
                         np.concatenate([p.scores, np.full(len(g), 2.0)])) for p, g in zip(preds, gts)]
    d = paired_bootstrap(preds, better, gts, block=4, n_boot=300, seed=3)
    assert d.estimate > 0.1 and d.low > 0 and d.p_value == 0.0
    # the same seed gives the same interval
    assert bootstrap_map50(preds, gts, block=4, n_boot=300, seed=2) == ci
    with pytest.raises(SatSplatError, match="block must be"):
        bootstrap_map50(preds, gts, block=0)
