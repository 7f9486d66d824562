"""Threshold search: tune on a validation split, report once on a disjoint test split.

:func:`grid_search` scores every combination of a grid on the validation frames only, picks the
best (ties: the first in grid order), and scores that one combination, and the real frame alone,
on the test frames. No test number is ever used to choose.

The four SatSplatYOLO thresholds searched by default (:data:`DEFAULT_GRID`, 5 x 4 x 5 x 5 = 500
combinations): ``group_iou`` (step 1), ``min_purity`` (step 2), ``merge_iou`` (step 3) and
``fuse_iou`` (step 5). Any other fields of the method's params dataclass may be put in a grid.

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


def grid_search(real_per_frame: Sequence[Detections], renders_per_frame: Sequence[Sequence[Detections]],
                gt_per_frame: Sequence[Detections], score_fn: ScoreFn, split: Split,
                grid: Mapping[str, Sequence] | None = None, base=None, method: str = "satsplat",
                progress: ProgressCallback | None = None) -> SearchResult:
    """Tune ``grid`` (default :data:`DEFAULT_GRID`) over ``base`` params on ``split.val``; report the
    chosen combination and the real frame alone on ``split.test``. Methods: 'satsplat' (steps 1-3
    cached per frame, so a 500-combination grid re-groups once per grouping value) or 'wbf'."""
    n = len(real_per_frame)
    if not (len(renders_per_frame) == len(gt_per_frame) == n):
        raise SatSplatError(f"{n} real frames, {len(renders_per_frame)} render sets, {len(gt_per_frame)} ground truths")
    if max(split.val + split.test) >= n:
        raise SatSplatError(f"the split names frame {max(split.val + split.test)} but there are {n} frames")
    if method not in ("satsplat", "wbf"):
        raise SatSplatError(f"grid search supports 'satsplat' and 'wbf', not {method!r}")
    params_type = PARAMS_TYPE[method]
    base = params_type() if base is None else base
    if not isinstance(base, params_type):
        raise SatSplatError(f"base params for {method!r} must be {params_type.__name__}")
    grid = DEFAULT_GRID if grid is None else grid
    combos = _combos(grid, params_type)
    val, test = list(split.val), list(split.test)
    gt_val, gt_test = [gt_per_frame[i] for i in val], [gt_per_frame[i] for i in test]

    prepared = {i: prepare(real_per_frame[i], renders_per_frame[i]) for i in val + test} if method == "satsplat" else {}

    def run(p, idx: list[int]) -> list[Detections]:
        if method == "satsplat":
            return [run_prepared(prepared[i], p, trace=False).detections for i in idx]
        ens = make_ensembler(method, p)
        return [ens(real_per_frame[i], renders_per_frame[i]).detections for i in idx]

    table, best_k, best_s = [], -1, -np.inf
    for k, combo in enumerate(track(combos, total=len(combos), desc=f"grid search ({method})", callback=progress)):
        s = float(score_fn(run(replace(base, **combo), val), gt_val))
        table.append({**combo, "val_score": s})
        if np.isfinite(s) and s > best_s:
            best_k, best_s = k, s
    if best_k < 0:
        raise SatSplatError("the score function returned no finite validation score for any combination")
    chosen = replace(base, **combos[best_k])
    return SearchResult(method, chosen, dict(combos[best_k]), best_s, float(score_fn(run(chosen, test), gt_test)),
                        float(score_fn([real_per_frame[i] for i in val], gt_val)),
                        float(score_fn([real_per_frame[i] for i in test], gt_test)), table, split)

