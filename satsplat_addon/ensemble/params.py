"""Parameters of the ensemble methods: frozen dataclasses, every threshold named, with a default.

Comparison rule for every SatSplatYOLO threshold: a value passes when it is ``>=`` the threshold
("IoU above 0.5" means ``iou >= 0.5``). WBF keeps its reference implementation's strict ``>``.

The defaults of :class:`SatSplatParams` are the *protected* configuration (safeguards on, see
``docs/ensemble.md``); :meth:`SatSplatParams.paper` is the issue's literal five steps with every
safeguard off.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, fields

import numpy as np

from ..detections import CLASS_ID
from ..errors import SatSplatError
from .grouping import LINKAGES
from .registration import EXTENTS

BODY = CLASS_ID["body"]


def _check_unit(obj, names: tuple[str, ...], upper: float = 1.0) -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not (0.0 <= float(v) <= upper):
            bound = "1" if upper == 1.0 else "inf"
            raise SatSplatError(f"{type(obj).__name__}.{name} must be a number in [0, {bound}], got {v!r}")
        object.__setattr__(obj, name, float(v))


def _check_choice(obj, name: str, choices: tuple[str, ...]) -> None:
    v = getattr(obj, name)
    if v not in choices:
        raise SatSplatError(f"{type(obj).__name__}.{name} must be one of {', '.join(choices)}; got {v!r}")


def _check_count(obj, names: tuple[str, ...]) -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0:
            raise SatSplatError(f"{type(obj).__name__}.{name} must be a non-negative integer, got {v!r}")
        object.__setattr__(obj, name, int(v))


def _check_bool(obj, names: tuple[str, ...]) -> None:
    for name in names:
        v = getattr(obj, name)
        if not isinstance(v, (bool, np.bool_)):
            raise SatSplatError(f"{type(obj).__name__}.{name} must be True or False, got {v!r}")
        object.__setattr__(obj, name, bool(v))


def _classes(obj, name: str) -> None:
    v = getattr(obj, name)
    try:
        if isinstance(v, (str, bytes)) or any(isinstance(c, (str, bytes, float)) for c in v):
            raise TypeError
        ids = tuple(int(c) for c in v)
    except (TypeError, ValueError):
        raise SatSplatError(f"{type(obj).__name__}.{name} must be a tuple of class ids, got {v!r}") from None
    if any(c < 0 for c in ids):
        raise SatSplatError(f"{type(obj).__name__}.{name} has a negative class id: {v!r}")
    object.__setattr__(obj, name, ids)


@dataclass(frozen=True)
class SatSplatParams:
    """Thresholds and choices of the SatSplatYOLO ensemble (steps 1-5 of issue 7, and the
    registration through depth of issue 12)."""

    # -- step 0: registration of the render boxes into the real frame -------------------------
    registration: str = "offset"
    """'offset': render boxes stay in their render's pixel frame and step 4 moves the groups by one
    2D shift per frame (the paper). 'depth': every render box is first mapped into the real frame
    through its render's depth (:mod:`.registration`; needs each frame's geometry: the real camera,
    each render's camera and depth map); step 4 then has nothing left to correct, except for boxes
    on pixels without depth, which fall back to the 2D offset 'offset' would apply."""
    depth_min_alpha: float = 0.5
    """'depth': a render pixel has depth where its accumulated alpha is at least this."""
    depth_extent: str = "points"
    """'depth': the mapped box is the box of the part's projected pixels ('points') or the render box
    moved with the part's centroid and scaled by the two cameras' depth ratio ('centre')."""
    depth_quantile: float = 0.25
    """'depth': the part's depth is this alpha-weighted quantile of the box's covered depths (low: the
    part is in front of what shows behind it inside its box)."""
    depth_band: float = 0.5
    """'depth': only pixels within this many box sizes (the box's longer side at the part's depth) of
    the part's depth are the part's."""

    # -- step 1: grouping of the render detections -------------------------------------------
    group_iou: float = 0.5
    """Two render boxes may share a group when their IoU is at least this (class-agnostic)."""
    linkage: str = "complete"
    """'complete': every pair of members overlaps by ``group_iou`` (the literal 'mutual IoU');
    'average': a box joins when its mean IoU with the members is at least ``group_iou``;
    'seed': every member overlaps the group's seed (highest-scoring box) by ``group_iou``."""
    one_box_per_render: bool = True
    """A render contributes at most one box to a group (its best-overlapping one), so a group's
    size counts renders that agree, not duplicate boxes of one render."""
    real_seeds: bool = False
    """Seed the first groups with the real frame's boxes (confidence >= ``real_seed_min_conf``, best
    first): render boxes join a real box's group by the linkage rule, the real box counting as a
    member (no vote, not in the group's box), so render boxes of a small part that scatter around it
    without overlapping one another are still gathered. The rest are grouped as usual."""
    real_seed_min_conf: float = 0.25
    """Real detections that seed groups (``real_seeds``) need at least this confidence."""

    # -- step 2: support, majority class, purity ---------------------------------------------
    min_members: int = 2
    """A group needs boxes from at least this many distinct renders."""
    purity_denominator: str = "renders"
    """Purity = renders voting for the majority class divided by 'renders' (m, all renders of the
    frame: purity is then a vote share) or by 'members' (the renders in the group: pure class
    agreement). With 'members' a 2-box group is 1.0 pure and would lift a matched real box to 1.0."""
    min_purity: float = 0.3
    """Groups whose purity is below this are dropped."""

    # -- step 3: merging -----------------------------------------------------------------------
    merge_iou: float = 0.6
    """Groups of the same majority class whose mean boxes overlap by at least this are merged."""

    # -- step 4: translation correction --------------------------------------------------------
    translation: bool = True
    """Estimate and remove the render-to-real offset (False: no correction)."""
    anchor_classes: tuple = (BODY,)
    """Classes whose (group, real) pairs measure the offset; the body is the usual anchor."""
    anchor_min_conf: float = 0.5
    """Real detections used as anchors need at least this confidence."""
    anchor_iou: float = 0.3
    """An anchor group and a real anchor of its class are paired when their IoU is at least this
    (loose, because the offset being measured lowers the IoU)."""
    offset_estimator: str = "median"
    """'median' (per-axis weighted median, robust) or 'mean' (weighted mean) of the centre offsets;
    weights = real confidence x group purity."""
    offset_fallback: str = "all"
    """Without an anchor pair: 'all' pairs of any class (same confidence rule), or 'none' (offset 0)."""
    untranslated_classes: tuple = (BODY,)
    """Groups of these classes are not moved: 'body predictions are not changed'."""

    # -- step 5: fusion with the real frame ----------------------------------------------------
    fuse_iou: float = 0.5
    """A (corrected) group coincides with a real detection when their IoU is at least this."""
    fuse_class_aware: bool = False
    """Only pair groups and real detections of the same class (False: any class; the fused box
    takes the group's class, as the issue says)."""
    fuse_class_aware_classes: tuple = ()
    """Class-aware only where these classes are involved: a group and a real detection of different
    classes pair only when neither class is listed (e.g. antenna and thruster: a small part's real
    box is never relabelled or moved by another class's group, nor does its group take another
    class's real box). Empty: as ``fuse_class_aware`` says."""
    fuse_min_conf: float = 0.0
    """Only real detections with at least this confidence take part in the fusion; the others are
    passed through as they are (origin 'kept_unfused'): a low-confidence real box can neither take
    a group from a confident one nor be lifted to the group's purity."""
    untouched_real_classes: tuple = ()
    """Real detections of these classes leave the fusion as they came (box, class and score), with
    or without a group; a group pairs with one only when of the same class, and is then used up
    (origin 'confirmed'). (BODY,): 'body predictions are not changed', in the fusion too."""
    relabel: bool = True
    """A fused box takes the group's class (True, the paper) or keeps the real one."""
    box_fusion: str = "weighted"
    """'weighted': fused box = (conf * real + purity * group) / (conf + purity) (the paper);
    'real': keep the real box, use the group only to confirm it."""
    keep_real_above: float = 0.8
    """SAFEGUARD: a real detection without a group is kept at its score when its confidence is at
    least this (inf: never, the paper). Protects the known satellite, whose real detections are
    good where renders of a blurry model miss small parts."""
    unsupported_scale: float = 0.5
    """SAFEGUARD: a real detection without a group (below ``keep_real_above``) is demoted to
    ``score * this`` instead of removed; 0 removes it (the paper's suppressed false positive).
    Demoting keeps its recall at the tail of the ranking, where a false positive costs little AP."""
    add_min_members: int = 3
    """SAFEGUARD: a group with no real detection becomes a new detection only with at least this
    many agreeing renders (0: any group that survived step 2, the paper)."""
    add_min_purity: float = 0.3
    """SAFEGUARD: ... and at least this purity (0: the paper)."""
    add_suppress_iou: float = 0.5
    """SAFEGUARD: a new detection is not added when it overlaps an output box of its class by at
    least this (a duplicate of a real detection the group failed to match); > 1 turns it off."""
    added_score_scale: float = 1.0
    """Score of a new detection = purity x mean score of its agreeing members x this."""
    min_active_renders: float = 0.5
    """SAFEGUARD: the frame is passed through unchanged when fewer than this fraction of its
    renders have any detection (blank or failed renders would otherwise erase the real frame)."""

    def __post_init__(self) -> None:
        _check_unit(self, ("group_iou", "min_purity", "merge_iou", "anchor_min_conf", "anchor_iou", "fuse_iou",
                           "add_min_purity", "min_active_renders", "depth_min_alpha", "depth_quantile",
                           "real_seed_min_conf", "fuse_min_conf"))
        _check_unit(self, ("depth_band",), upper=float("inf"))
        _check_choice(self, "registration", ("offset", "depth"))
        _check_choice(self, "depth_extent", EXTENTS)
        if self.depth_min_alpha <= 0:
            raise SatSplatError("SatSplatParams.depth_min_alpha must be above 0 (alpha 0 is no depth at all)")
        _check_unit(self, ("keep_real_above", "add_suppress_iou", "unsupported_scale", "added_score_scale"),
                    upper=float("inf"))
        _check_count(self, ("min_members", "add_min_members"))
        _check_bool(self, ("one_box_per_render", "translation", "fuse_class_aware", "relabel", "real_seeds"))
        _check_choice(self, "linkage", LINKAGES)
        _check_choice(self, "purity_denominator", ("renders", "members"))
        _check_choice(self, "offset_estimator", ("median", "mean"))
        _check_choice(self, "offset_fallback", ("all", "none"))
        _check_choice(self, "box_fusion", ("weighted", "real"))
        _classes(self, "anchor_classes")
        _classes(self, "untranslated_classes")
        _classes(self, "fuse_class_aware_classes")
        _classes(self, "untouched_real_classes")

    @classmethod
    def paper(cls, **overrides) -> "SatSplatParams":
        """The issue's five steps taken literally: no safeguard (every unsupported real detection
        is removed, every surviving group without a real detection is added)."""
        literal = dict(keep_real_above=float("inf"), unsupported_scale=0.0, add_min_members=0,
                       add_min_purity=0.0, add_suppress_iou=float("inf"), min_active_renders=0.0)
        literal.update(overrides)
        return cls(**literal)


@dataclass(frozen=True)
class WBFParams:
    """Weighted-boxes fusion (Solovyev et al.), the semantics of ensemble-boxes 1.0.9."""

    iou_thr: float = 0.55
    """A box joins a cluster whose fused box overlaps it (same class) by strictly more than this."""
    skip_box_thr: float = 0.0
    """Boxes scoring below this are ignored."""
    conf_type: str = "avg"
    """'avg': cluster score = mean weighted score x min(models, boxes) / sum(weights);
    'max': the highest weighted score / max(weights)."""
    render_weight: float = 1.0
    """Weight of each render's detections."""
    real_weight: float = 0.0
    """Weight of the real frame's detections; 0 leaves the real frame out (WBF over renders)."""

    def __post_init__(self) -> None:
        _check_unit(self, ("iou_thr",))
        _check_unit(self, ("skip_box_thr", "render_weight", "real_weight"), upper=float("inf"))
        _check_choice(self, "conf_type", ("avg", "max"))
        if self.render_weight <= 0:
            raise SatSplatError("WBFParams.render_weight must be positive")


@dataclass(frozen=True)
class TTAParams:
    """Image-space test-time augmentation as YOLOv5 / ultralytics do it."""

    scales: tuple = (1.0, 0.83, 0.67)
    """Image scale of each pass (ultralytics: 1, 0.83, 0.67)."""
    flips: tuple = ("none", "lr", "none")
    """Flip of each pass: 'none', 'lr' (left-right) or 'ud' (up-down) (ultralytics: none, lr, none)."""
    nms_iou: float = 0.7
    """Class-aware NMS over the concatenated passes (ultralytics predict default 0.7)."""
    max_det: int = 300
    """At most this many boxes are kept (ultralytics default)."""
    stride: int = 32
    """Grid size gs: with canvas 'stride' a scaled image is padded to a multiple of it."""
    canvas: str = "original"
    """Where a scaled image is placed: 'original' pads it (bottom/right) back to the original size, so
    a detector that letterboxes every input to a fixed size sees the content at the reduced scale;
    'stride' pads to the next stride multiple as ultralytics does on its network tensor (right for
    a detector that runs at the size it is given)."""
    pad_value: int = 114
    """Padding grey (ultralytics pads with 0.447 = 114/255)."""
    descale: str = "actual"
    """Undo the scale with the actual resize ratio per axis (int(w*s)/w) ('actual') or with the
    nominal s as ultralytics does ('nominal')."""
    reuse_real: bool = True
    """Use the real frame's detections for the unaugmented pass (scale 1, no flip) instead of
    running the detector again."""

    def __post_init__(self) -> None:
        if len(self.scales) == 0 or len(self.scales) != len(self.flips):
            raise SatSplatError("TTAParams.scales and .flips must be non-empty and of the same length")
        if any(not (0.0 < float(s) <= 4.0) for s in self.scales):
            raise SatSplatError(f"TTAParams.scales must be in (0, 4], got {self.scales!r}")
        for f in self.flips:
            if f not in ("none", "lr", "ud"):
                raise SatSplatError(f"TTAParams.flips entries must be 'none', 'lr' or 'ud', got {f!r}")
        object.__setattr__(self, "scales", tuple(float(s) for s in self.scales))
        object.__setattr__(self, "flips", tuple(self.flips))
        _check_unit(self, ("nms_iou",))
        _check_count(self, ("max_det", "stride"))
        _check_bool(self, ("reuse_real",))
        if self.stride < 1:
            raise SatSplatError("TTAParams.stride must be at least 1")
        _check_choice(self, "canvas", ("original", "stride"))
        _check_choice(self, "descale", ("actual", "nominal"))
        if not (0 <= int(self.pad_value) <= 255):
            raise SatSplatError("TTAParams.pad_value must be in 0..255")


def field_names(params_type) -> tuple[str, ...]:
    """Names of the fields of a params dataclass (for grid validation)."""
    return tuple(f.name for f in fields(params_type))
