"""Confidence intervals for mAP@0.5 over frames, and paired tests of one method against another.

Frames of an orbit are not independent (neighbours are nearly the same picture), so resampling
is by contiguous **blocks** of frames (the moving-block idea, with fixed blocks): each bootstrap
replicate draws as many blocks as there are, with replacement, and scores the frames they hold.

The score of a replicate is computed from each frame's matches, made once: COCO matching is per
image and class (``match_one``), and AP sorts all the kept detections of a class by score, so
the mAP@0.5 of any multiset of frames is the AP of the concatenation of their match lists --
for the frames in their own order exactly ``evaluate_detections(...).map50``.

``bootstrap_map50`` gives the estimate and the percentile interval; ``paired_bootstrap`` the
difference of two methods on the same frames with the same replicates, its interval and the
one-sided p-value of "B is no better than A" (the fraction of replicates with a difference <= 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from .matching import match_one
from .metrics import coco_ap


class FrameMatches:
    """Per frame and class: kept detection scores, their true-positive flags at IoU 0.5, GT count."""

    def __init__(self, preds: list[Detections], gts: list[Detections], n_classes: int = len(CLASSES),
                 max_dets: int = 100):
        if len(preds) != len(gts):
            raise SatSplatError(f"{len(preds)} prediction frames but {len(gts)} ground-truth frames")
        self.n_classes = n_classes
        self.frames = []
        for p, g in zip(preds, gts):
            if p.scores is None:
                raise SatSplatError("predictions need scores")
            per = []
            for c in range(n_classes):
                s, tp = match_one(p.boxes[p.classes == c], p.scores[p.classes == c], g.boxes[g.classes == c],
                                  np.array([0.5]), max_dets)
                per.append((s, tp[:, 0], int(np.sum(g.classes == c))))
            self.frames.append(per)

    def __len__(self) -> int:
        return len(self.frames)

    def map50(self, frames=None) -> float:
        """mAP@0.5 (mean over classes with ground truth) of the frames ``frames`` (indices, repeats allowed)."""
        idx = range(len(self.frames)) if frames is None else frames
        aps = []
        for c in range(self.n_classes):
            parts = [self.frames[i][c] for i in idx]
            n_gt = sum(p[2] for p in parts)
            if n_gt == 0:
                continue
            scores = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0)
            tp = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0, bool)
            aps.append(coco_ap(scores, tp, n_gt))
        return float(np.mean(aps)) if aps else float("nan")


def _blocks(n: int, block: int) -> list[np.ndarray]:
    if block < 1:
        raise SatSplatError(f"bootstrap block must be >= 1 frame, got {block}")
    return [np.arange(s, min(s + block, n)) for s in range(0, n, block)]


def _replicates(n: int, block: int, n_boot: int, seed: int) -> list[np.ndarray]:
    if n_boot < 1:
        raise SatSplatError(f"bootstrap replicates must be >= 1, got {n_boot}")
    blocks = _blocks(n, block)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(blocks), size=(n_boot, len(blocks)))
    return [np.concatenate([blocks[k] for k in row]) for row in picks]


@dataclass(frozen=True)
class Interval:
    estimate: float
    low: float
    high: float
    level: float
    p_value: float | None = None   # paired tests: P(difference <= 0) over the replicates

    def to_json(self) -> dict:
        d = {"estimate": self.estimate, "low": self.low, "high": self.high, "level": self.level}
        if self.p_value is not None:
            d["p_value"] = self.p_value
        return d

    def __str__(self) -> str:
        return f"{self.estimate:.3f} [{self.low:.3f}, {self.high:.3f}]"


def bootstrap_map50(preds: list[Detections], gts: list[Detections], block: int = 6, n_boot: int = 1000,
                    seed: int = 0, level: float = 0.95) -> Interval:
    fm = FrameMatches(preds, gts)
    reps = np.array([fm.map50(r) for r in _replicates(len(fm), block, n_boot, seed)])
    a = (1 - level) / 2
    return Interval(fm.map50(), float(np.nanquantile(reps, a)), float(np.nanquantile(reps, 1 - a)), level)


def paired_bootstrap(preds_a: list[Detections], preds_b: list[Detections], gts: list[Detections], block: int = 6,
                     n_boot: int = 1000, seed: int = 0, level: float = 0.95) -> Interval:
    """mAP@0.5 of B minus A on the same frames and replicates, its interval and one-sided p-value."""
    fa, fb = FrameMatches(preds_a, gts), FrameMatches(preds_b, gts)
    diffs = np.array([fb.map50(r) - fa.map50(r) for r in _replicates(len(fa), block, n_boot, seed)])
    a = (1 - level) / 2
    return Interval(fb.map50() - fa.map50(), float(np.nanquantile(diffs, a)), float(np.nanquantile(diffs, 1 - a)),
                    level, float(np.mean(diffs <= 0)))
