"""Step 1: group the render detections of one real frame by mutual IoU.

The detections of all ``m`` renders are pooled (:class:`RenderPool`) and grouped greedily,
class-agnostically (the class vote is step 2):

1. visit boxes in a canonical order: score descending, then x1, y1, x2, y2, class ascending
   (a key that does not involve the render index, so permuting the renders does not change
   the groups; only boxes identical in every field can swap, and those are interchangeable);
2. the first unassigned box seeds a group; the other unassigned boxes with IoU >= ``group_iou``
   with the seed are candidates, taken best IoU with the seed first (then canonical order);
3. a candidate joins when its render has no box in the group yet (``one_box_per_render``) and,
   for ``linkage="complete"``, its IoU with every member is >= ``group_iou`` (every pair of
   members overlaps: the literal 'mutual IoU'); for ``linkage="average"`` its mean IoU with the
   members is (a box may miss one member if it overlaps the others well); for ``linkage="seed"``
   overlapping the seed is enough. A box that does not join stays unassigned and may seed or
   join a later group.

Seeded by the real frame (``seeds``, the real detections best first): before step 2, each real
box seeds a group of its own, which render boxes join by the same rules, the real box counting as
a member for the linkage (complete: a joining box overlaps the real box and every render member)
but taking no vote and no part in the group's box. A real-seeded group that no render box joins
is dropped. The render boxes left over are then grouped as above. A small part whose render boxes
scatter around it (by a few pixels each way: they need not overlap one another by ``group_iou``)
still gathers them, as long as each overlaps the real box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..detections import Detections
from ..errors import SatSplatError
from ..boxes import box_iou


@dataclass(frozen=True, eq=False)
class RenderPool:
    """All render detections of one real frame, pooled, with what grouping needs precomputed.

    ``render[i]`` / ``index[i]``: which render and which of its detections pool box ``i`` is;
    ``m``: number of renders (including renders with no detection); ``iou``: pairwise IoU;
    ``order``: the canonical visiting order.
    """

    boxes: np.ndarray
    classes: np.ndarray
    scores: np.ndarray
    render: np.ndarray
    index: np.ndarray
    m: int
    iou: np.ndarray
    order: np.ndarray

    @classmethod
    def from_renders(cls, renders: Sequence[Detections]) -> "RenderPool":
        for k, det in enumerate(renders):
            if not isinstance(det, Detections):
                raise SatSplatError(f"render {k}: expected Detections, got {type(det).__name__}")
            if det.scores is None:
                raise SatSplatError(f"render {k}: detections have no scores (ground truth given as predictions?)")
        m = len(renders)
        if m:
            boxes = np.concatenate([d.boxes for d in renders], axis=0)
            classes = np.concatenate([d.classes for d in renders])
            scores = np.concatenate([d.scores for d in renders])
            render = np.concatenate([np.full(len(d), k, np.int64) for k, d in enumerate(renders)])
            index = np.concatenate([np.arange(len(d), dtype=np.int64) for d in renders])
        else:
            boxes, classes, scores = np.zeros((0, 4)), np.zeros(0, np.int64), np.zeros(0)
            render = index = np.zeros(0, np.int64)
        order = np.lexsort((classes, boxes[:, 3], boxes[:, 2], boxes[:, 1], boxes[:, 0], -scores))
        return cls(boxes, classes, scores, render, index, m, box_iou(boxes, boxes), order)

    def __len__(self) -> int:
        return len(self.boxes)

    @property
    def active_renders(self) -> int:
        """Renders with at least one detection."""
        return int(len(np.unique(self.render)))


LINKAGES = ("complete", "average", "seed")


def _grow(pool: RenderPool, seed_iou: np.ndarray, members: list[int], used: set, unassigned: np.ndarray,
          rank: np.ndarray, group_iou: float, linkage: str, one_box_per_render: bool,
          seed_in_members: bool) -> list[int]:
    """Add the unassigned candidates overlapping the seed (IoU row ``seed_iou``) to ``members`` by the
    linkage rule; a real seed (``seed_in_members`` False) counts as a member through ``seed_iou``."""
    cand = np.flatnonzero(unassigned & (seed_iou >= group_iou))
    cand = cand[np.lexsort((rank[cand], -seed_iou[cand]))]
    for c in cand:
        r = int(pool.render[c])
        if one_box_per_render and r in used:
            continue
        ious = pool.iou[c, members]
        if not seed_in_members:
            ious = np.append(ious, seed_iou[c])
        if linkage == "complete" and np.any(ious < group_iou):
            continue
        if linkage == "average" and ious.mean() < group_iou:
            continue
        members.append(int(c))
        used.add(r)
        unassigned[c] = False
    return members


def group_renders(pool: RenderPool, group_iou: float, linkage: str = "complete",
                  one_box_per_render: bool = True, seeds: np.ndarray | None = None) -> list[np.ndarray]:
    """Groups as arrays of pool indices (seed first, then members in joining order); with ``seeds``
    ((K, 4) real boxes, best first) the real-seeded groups come first (members in joining order).

    Every pool box ends in exactly one group (possibly a group of one).
    """
    if linkage not in LINKAGES:
        raise SatSplatError(f"linkage must be one of {', '.join(LINKAGES)}; got {linkage!r}")
    n = len(pool)
    rank = np.empty(n, np.int64)
    rank[pool.order] = np.arange(n)
    unassigned = np.ones(n, bool)
    groups: list[np.ndarray] = []
    if seeds is not None and len(seeds) and n:
        seed_iou = box_iou(np.asarray(seeds, np.float64).reshape(-1, 4), pool.boxes)
        for row in seed_iou:
            members = _grow(pool, row, [], set(), unassigned, rank, group_iou, linkage, one_box_per_render, False)
            if members:
                groups.append(np.asarray(members, dtype=np.int64))
    for seed in pool.order:
        if not unassigned[seed]:
            continue
        unassigned[seed] = False
        members = _grow(pool, pool.iou[seed], [int(seed)], {int(pool.render[seed])}, unassigned, rank, group_iou,
                        linkage, one_box_per_render, True)
        groups.append(np.asarray(members, dtype=np.int64))
    return groups
