"""Step 4: translation correction between the render groups and the real frame.

Render boxes live in each render's own pixel frame; for small camera offsets aimed at the same
attention point that frame is the real one up to a consistent shift. The shift is measured on
anchors and removed:

1. anchor pairs: groups of an anchor class (default: body) and real detections of the same
   class with confidence >= ``anchor_min_conf``, matched one-to-one by IoU >= ``anchor_iou``
   (best IoU first);
2. offset = per-axis weighted median (or mean) of ``centre(real) - centre(group)`` over the pairs,
   weights = real confidence x group purity;
3. without anchor pairs: ``offset_fallback="all"`` repeats 1-2 with every class, ``"none"`` gives 0;
4. every group *not* of an ``untranslated_classes`` class (default: body) is moved by the offset;
   body groups keep their boxes ("body predictions are not changed").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detections import Detections
from ..boxes import box_iou
from .geometry import centres, greedy_match, translate, weighted_median
from .params import SatSplatParams
from .voting import GroupSet


@dataclass(frozen=True)
class Offset:
    """The estimated render-to-real shift ``(dx, dy)`` in pixels, and how it was found
    (``source``: 'anchor', 'all', 'none' (no pair), 'off' (correction disabled) or 'registered' (the
    boxes were mapped into the real frame through depth: nothing to correct))."""

    dx: float
    dy: float
    source: str
    pairs: int

    def to_json(self) -> dict:
        return {"dx": self.dx, "dy": self.dy, "source": self.source, "pairs": self.pairs}


def _pairs(gs: GroupSet, real: Detections, p: SatSplatParams, classes: tuple | None):
    g_ok = np.ones(len(gs), bool) if classes is None else np.isin(gs.classes, classes)
    r_ok = real.scores >= p.anchor_min_conf
    if classes is not None:
        r_ok &= np.isin(real.classes, classes)
    allowed = g_ok[:, None] & r_ok[None, :] & (gs.classes[:, None] == real.classes[None, :])
    return greedy_match(box_iou(gs.boxes, real.boxes), p.anchor_iou, allowed)


def estimate_offset(gs: GroupSet, real: Detections, p: SatSplatParams) -> Offset:
    """The consistent shift from the groups to the real frame (see the module docstring)."""
    if not p.translation:
        return Offset(0.0, 0.0, "off", 0)
    source, pairs = "anchor", _pairs(gs, real, p, p.anchor_classes)
    if not pairs and p.offset_fallback == "all":
        source, pairs = "all", _pairs(gs, real, p, None)
    if not pairs:
        return Offset(0.0, 0.0, "none", 0)
    gi = np.array([a for a, _ in pairs])
    ri = np.array([b for _, b in pairs])
    d = centres(real.boxes[ri]) - centres(gs.boxes[gi])
    w = real.scores[ri] * gs.purity[gi]
    if w.sum() <= 0:
        w = np.ones_like(w)
    if p.offset_estimator == "median":
        dx, dy = weighted_median(d[:, 0], w), weighted_median(d[:, 1], w)
    else:
        dx, dy = (w[:, None] * d).sum(axis=0) / w.sum()
    return Offset(float(dx), float(dy), source, len(pairs))


def apply_offset(gs: GroupSet, offset: Offset, untranslated_classes: tuple) -> GroupSet:
    """Groups moved by the offset, except those of ``untranslated_classes``."""
    moved = translate(gs.boxes, (offset.dx, offset.dy))
    keep = np.isin(gs.classes, untranslated_classes)
    return gs.with_boxes(np.where(keep[:, None], gs.boxes, moved))
