"""SatSplatYOLO: ensemble the detections of a real frame with those of its m renders.

The five steps of issue 7, each in its own module, after an optional registration (issue 12):

0. :mod:`.registration` (``registration="depth"``) map every render box into the real frame
   through its render's depth; boxes on pixels without depth keep the 2D offset of step 4;
1. :mod:`.grouping`    group the pooled render detections by mutual IoU;
2. :mod:`.voting`      majority class, purity, drop small or impure groups;
3. :mod:`.voting`      merge same-class groups whose mean boxes overlap;
4. :mod:`.translation` estimate the render-to-real offset on anchors (body) and remove it;
5. :mod:`.fusion`      fuse with the real detections, add recovered parts, remove unsupported ones.

:func:`prepare` pools a frame's renders once (boxes, pairwise IoU, canonical order) and keeps a
per-frame cache of steps 0-4 keyed by the parameters they read (:data:`REGISTRATION_FIELDS`,
:data:`GROUP_FIELDS`, :data:`VOTE_FIELDS`, :data:`TRANSLATION_FIELDS`), so a threshold search
re-runs only the steps whose parameters changed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np

from ..detections import Detections
from ..errors import SatSplatError
from .fusion import fuse
from .geometry import translate
from .grouping import RenderPool, group_renders
from .params import SatSplatParams
from .registration import FrameGeometry, check_geometry, register_renders
from .result import EnsembleResult, passthrough, sorted_by_score
from .translation import Offset, apply_offset, estimate_offset
from .voting import filter_groups, merge_groups, summarise_groups

#: Parameters read by step 0 (a change re-registers the render boxes).
REGISTRATION_FIELDS = ("registration", "depth_min_alpha", "depth_extent", "depth_quantile", "depth_band")
#: Parameters read by steps 1 and the vote of step 2 (a change re-groups).
GROUP_FIELDS = ("group_iou", "linkage", "one_box_per_render", "real_seeds", "real_seed_min_conf",
                "purity_denominator")
#: Parameters read by the filter of step 2 and by step 3 (a change re-filters and re-merges).
VOTE_FIELDS = ("min_members", "min_purity", "merge_iou")
#: Parameters read by step 4 (a change re-estimates the offset).
TRANSLATION_FIELDS = ("translation", "anchor_classes", "anchor_min_conf", "anchor_iou", "offset_estimator",
                      "offset_fallback", "untranslated_classes")


@dataclass(frozen=True, eq=False)
class PreparedFrame:
    """A real frame's detections and its pooled render detections (``pool``: as given, in the renders'
    own pixel frames), the frame's geometry for ``registration="depth"`` (or None), and the
    steps-0-4 cache."""

    real: Detections
    pool: RenderPool
    renders: tuple = ()
    geometry: FrameGeometry | None = None
    cache: dict = field(default_factory=dict)


def prepare(real: Detections, renders: Sequence[Detections], geometry: FrameGeometry | None = None) -> PreparedFrame:
    """Pool the renders of one frame (checks the inputs: detections with scores). ``geometry``: the
    real camera and each render's camera and depth, needed by ``registration="depth"`` only."""
    if not isinstance(real, Detections) or real.scores is None:
        raise SatSplatError("real-frame detections must be Detections with scores")
    renders = tuple(renders)
    if geometry is not None and not isinstance(geometry, FrameGeometry):
        raise SatSplatError(f"frame geometry must be FrameGeometry, got {type(geometry).__name__}")
    return PreparedFrame(real, RenderPool.from_renders(list(renders)), renders, geometry)


def _registered(frame: PreparedFrame, p: SatSplatParams) -> tuple[tuple, RenderPool, dict]:
    """Step 0: (cache key, the pool the later steps group, a record for ``info``)."""
    if p.registration == "offset":
        return ("offset",), frame.pool, {"method": "offset"}
    k0 = ("mapped",) + tuple(getattr(p, f) for f in REGISTRATION_FIELDS)
    if k0 not in frame.cache:
        geometry = check_geometry(frame.geometry, frame.pool.m, p.depth_min_alpha)
        frame.cache[k0] = register_renders([d.boxes for d in frame.renders], geometry, p.depth_min_alpha,
                                           p.depth_extent, p.depth_quantile, p.depth_band)
    boxes, mapped = frame.cache[k0]
    ok = np.concatenate(mapped) if mapped else np.zeros(0, bool)
    if ok.all():
        key, offset = k0, None
    else:  # the boxes without depth take the 2D offset that registration 'offset' would apply
        key = k0 + tuple(getattr(p, f) for f in GROUP_FIELDS + VOTE_FIELDS + TRANSLATION_FIELDS)
        offset = _stages(frame, replace(p, registration="offset"))[2][0]
    if ("pool",) + key not in frame.cache:
        moved = []
        for b, m, det in zip(boxes, mapped, frame.renders):
            if not m.all():
                shift = translate(b, (offset.dx, offset.dy))
                fixed = np.isin(det.classes, p.untranslated_classes)
                b = np.where((m | fixed)[:, None], b, shift)
            moved.append(Detections(b, det.classes, det.scores))
        fallback = [[int(r), int(i)] for r, i, k in zip(frame.pool.render, frame.pool.index, ok) if not k]
        record = {"method": "depth", "mapped": int(ok.sum()), "fallback": fallback,
                  "fallback_offset": None if offset is None else offset.to_json()}
        frame.cache[("pool",) + key] = (RenderPool.from_renders(moved), record)
    pool, record = frame.cache[("pool",) + key]
    return key, pool, record


def _seeds(real: Detections, p: SatSplatParams) -> np.ndarray | None:
    """The real boxes that seed groups (``real_seeds``), best first (ties: input order)."""
    if not p.real_seeds:
        return None
    keep = np.flatnonzero(real.scores >= p.real_seed_min_conf)
    return real.boxes[keep[np.argsort(-real.scores[keep], kind="stable")]]


def _stages(frame: PreparedFrame, p: SatSplatParams):
    """Steps 0-4, each taken from the frame's cache when its parameters were seen before."""
    k0, pool, _ = _registered(frame, p)
    k1 = ("groups",) + k0 + tuple(getattr(p, f) for f in GROUP_FIELDS)
    if k1 not in frame.cache:
        groups = group_renders(pool, p.group_iou, p.linkage, p.one_box_per_render, _seeds(frame.real, p))
        frame.cache[k1] = summarise_groups(pool, groups, p.purity_denominator)
    k2 = ("voted",) + k1[1:] + tuple(getattr(p, f) for f in VOTE_FIELDS)
    if k2 not in frame.cache:
        kept, dropped = filter_groups(frame.cache[k1], p.min_members, p.min_purity)
        frame.cache[k2] = (merge_groups(pool, kept, p.merge_iou, p.purity_denominator), dropped)
    k3 = ("moved",) + k2[1:] + tuple(getattr(p, f) for f in TRANSLATION_FIELDS)
    if k3 not in frame.cache:
        merged = frame.cache[k2][0]
        if p.registration == "depth":  # the boxes are in the real frame already
            offset = Offset(0.0, 0.0, "registered", 0)
            frame.cache[k3] = (offset, merged)
        else:
            offset = estimate_offset(merged, frame.real, p)
            frame.cache[k3] = (offset, apply_offset(merged, offset, p.untranslated_classes))
    return frame.cache[k1], frame.cache[k2], frame.cache[k3]


def run_prepared(frame: PreparedFrame, params: SatSplatParams | None = None, trace: bool = True) -> EnsembleResult:
    """SatSplatYOLO on a prepared frame; ``trace=False`` skips building the per-group record."""
    p = SatSplatParams() if params is None else params
    pool, real = frame.pool, frame.real
    active = pool.active_renders
    if pool.m == 0 or active < p.min_active_renders * pool.m:
        reason = f"{active} of {pool.m} renders have detections (min_active_renders={p.min_active_renders})"
        return passthrough(real, info={"method": "satsplat", "m": pool.m, "passthrough": reason})
    formed, (merged, dropped), (offset, corrected) = _stages(frame, p)
    _, pool, registration = _registered(frame, p)
    f = fuse(real, corrected, p)
    info = {"method": "satsplat", "m": pool.m, "active_renders": active, "passthrough": None,
            "registration": registration, "offset": offset.to_json(), "removed_real": list(f.removed_real)}
    if trace:
        info["groups_formed"] = len(formed)
        info["groups_dropped"] = {"members": sum(v == "members" for v in dropped.values()),
                                  "purity": sum(v == "purity" for v in dropped.values())}
        info["groups"] = [{"class": int(corrected.classes[g]), "box": corrected.boxes[g].tolist(),
                           "render_box": merged.boxes[g].tolist(), "purity": float(corrected.purity[g]),
                           "n_members": int(corrected.n_members[g]), "n_agree": int(corrected.n_agree[g]),
                           "score": float(corrected.score[g]), "merged_from": list(corrected.source[g]),
                           "members": corrected.member_records(pool, g), "fate": f.group_fate[g]}
                          for g in range(len(corrected))]
    det = Detections(f.boxes, f.classes, f.scores)
    return sorted_by_score(EnsembleResult(det, f.origin, f.real_index, f.group_index, info))


def satsplat_yolo(real: Detections, renders: Sequence[Detections], params: SatSplatParams | None = None,
                  trace: bool = True, geometry: FrameGeometry | None = None) -> EnsembleResult:
    """SatSplatYOLO for one real frame: ``real`` detections and one Detections per render
    (render boxes in the render's pixel frame; ``len(renders)`` is m, renders without a detection
    included). ``geometry`` (``registration="depth"``): the real camera and each render's camera and
    depth. Returns the corrected detections with a per-box trace."""
    return run_prepared(prepare(real, renders, geometry), params, trace)
