"""Step 5: fuse the (translation-corrected) render groups with the real frame's detections.

Groups and real detections are paired one-to-one, best IoU first, when IoU >= ``fuse_iou``
(class-agnostic unless ``fuse_class_aware``; pairs of different classes are also refused where
either class is in ``fuse_class_aware_classes``, or the real one in ``untouched_real_classes``).
Only real detections with confidence >= ``fuse_min_conf`` are paired; the others pass through
unchanged (``kept_unfused``). Then:

- a pair becomes one box: score ``max(conf, purity)``, box ``(conf * real + purity * group) /
  (conf + purity)`` (``box_fusion="weighted"``) or the real box (``"real"``), class the group's
  (``relabel``) or the real one;
- a real detection of an ``untouched_real_classes`` class leaves unchanged, paired (``confirmed``:
  its group is used up) or not (``untouched``);
- a real detection with no group is removed (the paper), unless its confidence is at least
  ``keep_real_above`` (kept as is) or ``unsupported_scale > 0`` (kept at ``score * scale``);
- a group with no real detection is added (a recovered false negative) when it has at least
  ``add_min_members`` agreeing renders and purity ``>= add_min_purity``, with score
  ``purity x mean member score x added_score_scale`` (at most 1), unless it overlaps an output box
  of its class by ``>= add_suppress_iou`` (visited in descending new-score order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detections import Detections
from ..boxes import box_iou
from .geometry import greedy_match
from .params import SatSplatParams
from .voting import GroupSet


@dataclass(frozen=True, eq=False)
class Fused:
    """Output rows of step 5 (unsorted) and the fate of each group and real detection."""

    boxes: np.ndarray
    classes: np.ndarray
    scores: np.ndarray
    origin: tuple
    real_index: np.ndarray
    group_index: np.ndarray
    group_fate: tuple
    removed_real: tuple


def pairable(group_classes: np.ndarray, real: Detections, p: SatSplatParams) -> np.ndarray:
    """(G, R) which (group, real detection) pairs may fuse (before the IoU test)."""
    same = np.asarray(group_classes)[:, None] == real.classes[None, :]
    ok = same.copy() if p.fuse_class_aware else np.ones(same.shape, bool)
    if p.fuse_class_aware_classes:
        listed = np.isin(group_classes, p.fuse_class_aware_classes)[:, None] | \
            np.isin(real.classes, p.fuse_class_aware_classes)[None, :]
        ok &= same | ~listed
    ok &= same | ~np.isin(real.classes, p.untouched_real_classes)[None, :]
    ok &= (real.scores >= p.fuse_min_conf)[None, :]
    return ok


def fuse(real: Detections, gs: GroupSet, p: SatSplatParams) -> Fused:
    """Step 5 (see the module docstring)."""
    iou = box_iou(gs.boxes, real.boxes)
    untouched = np.isin(real.classes, p.untouched_real_classes)
    pairs = greedy_match(iou, p.fuse_iou, pairable(gs.classes, real, p))
    boxes, classes, scores, origin, ri, gi = [], [], [], [], [], []
    fate = ["unmatched"] * len(gs)
    matched_real = np.zeros(len(real), bool)
    for g, r in pairs:
        conf, pur = float(real.scores[r]), float(gs.purity[g])
        if untouched[r]:
            boxes.append(real.boxes[r])
            classes.append(int(real.classes[r]))
            scores.append(conf)
            origin.append("confirmed")
            ri.append(r)
            gi.append(g)
            fate[g] = "fused"
            matched_real[r] = True
            continue
        if p.box_fusion == "weighted" and conf + pur > 0:
            box = (conf * real.boxes[r] + pur * gs.boxes[g]) / (conf + pur)
        else:
            box = real.boxes[r]
        boxes.append(box)
        classes.append(int(gs.classes[g]) if p.relabel else int(real.classes[r]))
        scores.append(max(conf, pur))
        origin.append("fused")
        ri.append(r)
        gi.append(g)
        fate[g] = "fused"
        matched_real[r] = True
    removed = []
    for r in np.flatnonzero(~matched_real):
        conf = float(real.scores[r])
        if untouched[r]:
            kind, score = "untouched", conf
        elif conf < p.fuse_min_conf:
            kind, score = "kept_unfused", conf
        elif conf >= p.keep_real_above:
            kind, score = "kept_confident", conf
        elif p.unsupported_scale > 0:
            kind, score = "kept_downweighted", conf * p.unsupported_scale
        else:
            removed.append(int(r))
            continue
        boxes.append(real.boxes[r])
        classes.append(int(real.classes[r]))
        scores.append(score)
        origin.append(kind)
        ri.append(int(r))
        gi.append(-1)
    new_score = np.minimum(gs.purity * gs.score * p.added_score_scale, 1.0)
    cand = [g for g in range(len(gs)) if fate[g] == "unmatched"]
    for g in sorted(cand, key=lambda g: (-new_score[g], g)):
        if gs.n_agree[g] < p.add_min_members or gs.purity[g] < p.add_min_purity:
            fate[g] = "not_added_support"
            continue
        same = [k for k in range(len(boxes)) if classes[k] == gs.classes[g]]
        if same and box_iou(gs.boxes[g], np.asarray([boxes[k] for k in same])).max() >= p.add_suppress_iou:
            fate[g] = "not_added_duplicate"
            continue
        boxes.append(gs.boxes[g])
        classes.append(int(gs.classes[g]))
        scores.append(float(new_score[g]))
        origin.append("added")
        ri.append(-1)
        gi.append(g)
        fate[g] = "added"
    return Fused(np.asarray(boxes, np.float64).reshape(-1, 4), np.asarray(classes, np.int64),
                 np.asarray(scores, np.float64), tuple(origin), np.asarray(ri, np.int64), np.asarray(gi, np.int64),
                 tuple(fate), tuple(removed))
