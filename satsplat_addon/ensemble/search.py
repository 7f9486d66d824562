"""Threshold search: tune on a validation split, report once on a disjoint test split.

:func:`grid_search` scores every combination of a grid on the validation frames only, picks the
best (ties: the first in grid order), and scores that one combination, and the real frame alone,
on the test frames. No test number is ever used to choose.

The four SatSplatYOLO thresholds searched by default (:data:`DEFAULT_GRID`, 5 x 4 x 5 x 5 = 500
combinations): ``group_iou`` (step 1), ``min_purity`` (step 2), ``merge_iou`` (step 3) and
``fuse_iou`` (step 5). Any other fields of the method's params dataclass may be put in a grid.
Frames that come with their geometry (``geometry=``: the cameras and render depth) add the
registration choice, offset or depth (:data:`REGISTRATION_AXIS`), to the default grid.

:func:`staged_search` searches the rest of the options too (:data:`OPTION_AXES`: linkage,
real-seeded groups, purity denominator, fusion confidence, class-aware classes, untouched
classes; :data:`DEPTH_AXES` when depth registration was chosen), one axis at a time after the
grid, each on the validation frames only (a full product would be 500 x 2^k combinations): an
axis's value is kept when it beats the validation score so far.

Splits: :func:`split_frames` deals contiguous blocks of frames (neighbouring orbit frames are
nearly the same picture, so single-frame splitting would leak) to validation and test with a
seeded permutation; :func:`split_by_group` splits by scene (or any label).

The metric is a callable ``score_fn(pred_per_frame, gt_per_frame) -> float`` (mAP@0.5 from the
evaluator); higher is better.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from ..detections import Detections
from ..errors import SatSplatError
from ..io.progress import ProgressCallback, track
from ..detections import CLASS_ID
from .methods import PARAMS_TYPE, make_ensembler
from .params import field_names
from .satsplat_yolo import prepare, run_prepared

ScoreFn = Callable[[list, list], float]

DEFAULT_GRID: dict[str, tuple] = {
    "group_iou": (0.3, 0.4, 0.5, 0.6, 0.7),
    "min_purity": (0.1, 0.2, 0.3, 0.5),
    "merge_iou": (0.4, 0.5, 0.6, 0.7, 0.8),
    "fuse_iou": (0.3, 0.4, 0.5, 0.6, 0.7),
}

#: Registration of the render boxes (issue 12), added to the default grid when there is geometry.
REGISTRATION_AXIS: dict[str, tuple] = {"registration": ("offset", "depth")}

_SMALL = (CLASS_ID["antenna"], CLASS_ID["thruster"])

#: The grouping and fusion options (issue 12), searched one at a time after the grid (:func:`staged_search`).
OPTION_AXES: dict[str, tuple] = {
    "linkage": ("complete", "average", "seed"),
    "real_seeds": (False, True),
    "purity_denominator": ("renders", "members"),
    "fuse_min_conf": (0.0, 0.1, 0.25),
    "fuse_class_aware_classes": ((), _SMALL),
    "untouched_real_classes": ((), (CLASS_ID["body"],)),
}

#: The depth mapping's options, searched after :data:`OPTION_AXES` when registration 'depth' was chosen.
DEPTH_AXES: dict[str, tuple] = {
    "depth_extent": ("points", "centre"),
    "depth_quantile": (0.1, 0.25, 0.5),
    "depth_band": (0.5, 1.0),
}


def default_grid(geometry: bool = False) -> dict[str, tuple]:
    """:data:`DEFAULT_GRID`, with :data:`REGISTRATION_AXIS` when the frames have their geometry."""
    return {**DEFAULT_GRID, **REGISTRATION_AXIS} if geometry else dict(DEFAULT_GRID)


@dataclass(frozen=True)
class Split:
    """Frame indices for tuning (``val``) and for reporting (``test``); disjoint, both non-empty."""

    val: tuple
    test: tuple

    def __post_init__(self) -> None:
        val, test = tuple(int(i) for i in self.val), tuple(int(i) for i in self.test)
        if not val or not test:
            raise SatSplatError("a split needs at least one validation and one test frame")
        if set(val) & set(test):
            raise SatSplatError(f"validation and test frames overlap: {sorted(set(val) & set(test))}")
        object.__setattr__(self, "val", val)
        object.__setattr__(self, "test", test)


def split_frames(n_frames: int, val_fraction: float = 0.5, block: int = 8, seed: int = 0, gap: int = 0,
                 circular: bool = False) -> Split:
    """Contiguous blocks of ``block`` frames, dealt to validation (``val_fraction`` of the blocks,
    rounded, at least one) and test (the rest, at least one) by a permutation seeded with ``seed``.

    ``gap`` frames on the test side of every validation/test boundary are left out of both
    splits, so near-duplicate neighbours never straddle them; ``circular`` (a closed orbit)
    makes the last frame a neighbour of the first."""
    if block < 1 or not (0.0 < val_fraction < 1.0) or gap < 0:
        raise SatSplatError("split_frames needs block >= 1, 0 < val_fraction < 1 and gap >= 0")
    if gap:
        plain = split_frames(n_frames, val_fraction, block, seed)
        val = np.array(plain.val)
        dist = np.abs(np.asarray(plain.test)[:, None] - val[None, :])
        if circular:
            dist = np.minimum(dist, n_frames - dist)
        test = tuple(int(t) for t, d in zip(plain.test, dist.min(axis=1)) if d > gap)
        if not test:
            raise SatSplatError(f"a gap of {gap} frames leaves no test frame (blocks of {block})")
        return Split(plain.val, test)
    starts = np.arange(0, n_frames, block)
    if len(starts) < 2:
        raise SatSplatError(f"{n_frames} frames in blocks of {block} cannot be split into validation and test")
    perm = np.random.default_rng(seed).permutation(len(starts))
    n_val = min(max(1, int(round(val_fraction * len(starts)))), len(starts) - 1)

    def frames(blocks) -> tuple:
        return tuple(sorted(i for b in blocks for i in range(starts[b], min(starts[b] + block, n_frames))))

    return Split(frames(perm[:n_val]), frames(perm[n_val:]))


def split_by_group(labels: Sequence[str], val_labels: Sequence[str] | None = None, val_fraction: float = 0.5,
                   seed: int = 0) -> Split:
    """Frames split by their label (e.g. scene name): those whose label is in ``val_labels`` tune,
    the others test; without ``val_labels``, a seeded ``val_fraction`` of the distinct labels tunes."""
    names = sorted(set(labels))
    if val_labels is None:
        if len(names) < 2:
            raise SatSplatError("splitting by label needs at least two distinct labels")
        perm = np.random.default_rng(seed).permutation(len(names))
        n_val = min(max(1, int(round(val_fraction * len(names)))), len(names) - 1)
        val_labels = [names[i] for i in perm[:n_val]]
    chosen = set(val_labels)
    return Split(tuple(i for i, s in enumerate(labels) if s in chosen),
                 tuple(i for i, s in enumerate(labels) if s not in chosen))


@dataclass(frozen=True)
class SearchResult:
    """The chosen parameters, their validation and test scores, the real-frame baseline on both
    splits, and one row per combination (its values and validation score)."""

    method: str
    params: object
    best: dict
    val_score: float
    test_score: float
    baseline_val: float
    baseline_test: float
    table: list
    split: Split

    def to_json(self) -> dict:
        return {"method": self.method, "params": asdict(self.params), "best": self.best,
                "val_score": self.val_score, "test_score": self.test_score, "baseline_val": self.baseline_val,
                "baseline_test": self.baseline_test, "table": self.table,
                "split": {"val": list(self.split.val), "test": list(self.split.test)}}


def _combos(grid: Mapping[str, Sequence], params_type) -> list[dict]:
    names = field_names(params_type)
    for k, values in grid.items():
        if k not in names:
            raise SatSplatError(f"grid key {k!r} is not a parameter of {params_type.__name__}")
        if len(values) == 0:
            raise SatSplatError(f"grid key {k!r} has no values")
    keys = list(grid)
    return [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]


class _Evaluator:
    """Runs one method's parameters on chosen frames (SatSplatYOLO: each frame prepared once, so its
    steps 0-4 are cached across every combination tried)."""

    def __init__(self, method, real_per_frame, renders_per_frame, gt_per_frame, split, geometry, base):
        n = len(real_per_frame)
        if not (len(renders_per_frame) == len(gt_per_frame) == n):
            raise SatSplatError(f"{n} real frames, {len(renders_per_frame)} render sets, "
                                f"{len(gt_per_frame)} ground truths")
        if geometry is not None and len(geometry) != n:
            raise SatSplatError(f"{n} real frames but the geometry of {len(geometry)}")
        if max(split.val + split.test) >= n:
            raise SatSplatError(f"the split names frame {max(split.val + split.test)} but there are {n} frames")
        if method not in ("satsplat", "wbf"):
            raise SatSplatError(f"grid search supports 'satsplat' and 'wbf', not {method!r}")
        self.method, self.params_type = method, PARAMS_TYPE[method]
        self.base = self.params_type() if base is None else base
        if not isinstance(self.base, self.params_type):
            raise SatSplatError(f"base params for {method!r} must be {self.params_type.__name__}")
        self.real, self.renders, self.gts = real_per_frame, renders_per_frame, gt_per_frame
        self.geometry = [None] * n if geometry is None else list(geometry)
        self.val, self.test = list(split.val), list(split.test)
        self.prepared = ({i: prepare(self.real[i], self.renders[i], self.geometry[i]) for i in self.val + self.test}
                         if method == "satsplat" else {})

    def run(self, p, idx: list[int]) -> list[Detections]:
        if self.method == "satsplat":
            return [run_prepared(self.prepared[i], p, trace=False).detections for i in idx]
        ens = make_ensembler(self.method, p)
        return [ens(self.real[i], self.renders[i]).detections for i in idx]

    def val_scores(self, combos: list[dict], base, score_fn: ScoreFn, progress, desc: str) -> list[float]:
        gt_val = [self.gts[i] for i in self.val]
        return [float(score_fn(self.run(replace(base, **c), self.val), gt_val))
                for c in track(combos, total=len(combos), desc=desc, callback=progress)]

    def result(self, chosen, best: dict, val_score: float, table: list, split: Split, score_fn: ScoreFn):
        """The one look at the test frames: the chosen parameters and the real frames alone."""
        gt_val, gt_test = [self.gts[i] for i in self.val], [self.gts[i] for i in self.test]
        return SearchResult(self.method, chosen, best, val_score, float(score_fn(self.run(chosen, self.test), gt_test)),
                            float(score_fn([self.real[i] for i in self.val], gt_val)),
                            float(score_fn([self.real[i] for i in self.test], gt_test)), table, split)


def _best(scores: list[float]) -> int:
    """Index of the best finite score (ties: the first); -1 when none is finite."""
    best_k, best_s = -1, -np.inf
    for k, s in enumerate(scores):
        if np.isfinite(s) and s > best_s:
            best_k, best_s = k, s
    return best_k


def grid_search(real_per_frame: Sequence[Detections], renders_per_frame: Sequence[Sequence[Detections]],
                gt_per_frame: Sequence[Detections], score_fn: ScoreFn, split: Split,
                grid: Mapping[str, Sequence] | None = None, base=None, method: str = "satsplat",
                progress: ProgressCallback | None = None, geometry: Sequence | None = None) -> SearchResult:
    """Tune ``grid`` (default :func:`default_grid`: :data:`DEFAULT_GRID`, plus the registration
    choice when ``geometry`` is given) over ``base`` params on ``split.val``; report the chosen
    combination and the real frame alone on ``split.test``. Methods: 'satsplat' (steps 0-4 cached
    per frame, so a 500-combination grid re-groups once per grouping value) or 'wbf'.
    ``geometry[i]``: frame i's :class:`.registration.FrameGeometry` (``registration="depth"``)."""
    ev = _Evaluator(method, real_per_frame, renders_per_frame, gt_per_frame, split, geometry, base)
    grid = default_grid(geometry is not None) if grid is None else grid
    combos = _combos(grid, ev.params_type)
    scores = ev.val_scores(combos, ev.base, score_fn, progress, f"grid search ({method})")
    best_k = _best(scores)
    if best_k < 0:
        raise SatSplatError("the score function returned no finite validation score for any combination")
    table = [{**c, "val_score": s} for c, s in zip(combos, scores)]
    return ev.result(replace(ev.base, **combos[best_k]), dict(combos[best_k]), scores[best_k], table, split, score_fn)


def staged_search(real_per_frame: Sequence[Detections], renders_per_frame: Sequence[Sequence[Detections]],
                  gt_per_frame: Sequence[Detections], score_fn: ScoreFn, split: Split,
                  grid: Mapping[str, Sequence] | None = None, axes: Mapping[str, Sequence] | None = None,
                  base=None, progress: ProgressCallback | None = None,
                  geometry: Sequence | None = None) -> SearchResult:
    """SatSplatYOLO tuned in stages on ``split.val``: the ``grid`` (as :func:`grid_search`), then each
    of ``axes`` in turn (default :data:`OPTION_AXES`, then :data:`DEPTH_AXES` when the chosen
    registration is 'depth'), every value of one axis over the parameters chosen so far, a value
    kept only when it beats the validation score so far. The chosen parameters and the real frames
    alone are scored once on ``split.test``. The table has every row tried, with its ``stage``."""
    ev = _Evaluator("satsplat", real_per_frame, renders_per_frame, gt_per_frame, split, geometry, base)
    grid = default_grid(geometry is not None) if grid is None else grid
    combos = _combos(grid, ev.params_type)
    scores = ev.val_scores(combos, ev.base, score_fn, progress, "staged search: grid")
    k = _best(scores)
    if k < 0:
        raise SatSplatError("the score function returned no finite validation score for any combination")
    table = [{**c, "stage": "grid", "val_score": s} for c, s in zip(combos, scores)]
    best, current, score = dict(combos[k]), replace(ev.base, **combos[k]), scores[k]
    stages = dict(OPTION_AXES if axes is None else axes)
    if axes is None and current.registration == "depth":
        stages.update(DEPTH_AXES)
    for name, values in stages.items():
        axis = _combos({name: values}, ev.params_type)
        vals = ev.val_scores(axis, current, score_fn, progress, f"staged search: {name}")
        table += [{**c, "stage": name, "val_score": s} for c, s in zip(axis, vals)]
        j = _best(vals)
        if j >= 0 and vals[j] > score:
            best.update(axis[j])
            current, score = replace(current, **axis[j]), vals[j]
    return ev.result(current, best, score, table, split, score_fn)
