"""The paper's Table on one satellite: every rig configuration, tuned on validation frames, scored on test frames.

For each rig (method x radius) the SatSplatYOLO thresholds (and, for fairness, the WBF ones) are
grid-searched on the validation frames of the orbit; the chosen parameters are scored once on the
disjoint test frames, beside the real frame alone and TTA on the same test frames. The best rig
configuration is also chosen on validation (highest validation mAP@0.5), never on test.

A satellite on which nothing may be tuned (the Sentinel-6 CAD model) takes the parameters and the
best rig chosen on another satellite's validation frames and is scored on all its frames
(:func:`score_transferred`).

Registration: a rig rendered with depth (``satsplat experiment --depth``) adds the choice of
registration, the 2D offset or depth (``ensemble.search.REGISTRATION_AXIS``), to its grid; its
frames' geometry is read from disk one rig at a time. ``search="staged"`` also tunes every other
option of SatSplatYOLO, one axis at a time after the grid (``ensemble.search.staged_search``).

Uncertainty, with rules fixed before any test number is seen: every row carries a 95 % block-
bootstrap interval of its test mAP@0.5 and a paired bootstrap test against the real frames on
the same test frames (``evaluate.bootstrap``, blocks of ``block`` frames). The guarded row uses
the tuned ensemble only where the lower bound of its paired validation gain over the real
frames is above 0. On orbits of at least four blocks the split leaves out the test frames next
to a validation frame (``gap`` 1, the orbit closed), so near-duplicate neighbours never
straddle validation and test.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ..ensemble import SatSplatParams, grid_search, make_ensembler, split_frames, staged_search
from ..ensemble.search import DEFAULT_GRID, REGISTRATION_AXIS, Split
from ..errors import SatSplatError
from ..evaluate.bootstrap import bootstrap_map50, paired_bootstrap
from ..evaluate.metrics import EvalResult, evaluate_detections
from .params_io import params_from_json, params_to_json
from .partmap_stage import fuse_detections
from .run import NO_RIG, SceneRun
from .search_cache import SEARCH_DIR, cached_search, search_data, search_fingerprint
from .stages import ground_truth

#: The row of SatSplatYOLO read literally (``SatSplatParams.paper()``: every safeguard off), its four
#: thresholds searched like the protected default's: the comparison shows what protects a known satellite.
PAPER = "satsplat-paper"

#: SatSplatYOLO behind a validation guard: the tuned ensemble where it beat the real frames on the
#: validation frames, the real frames unchanged where it did not (decided per rig, on validation only).
GUARDED = "satsplat-guarded"

#: SatSplatYOLO's output (the rig's tuned row) plus the part map's boxes it misses: the local rig
#: ensemble, then the whole orbit (runs with the ``partmap`` method only; nothing more is tuned).
WITH_PARTMAP = "satsplat+partmap"

#: Bootstrap replicates of every interval and paired test.
N_BOOT = 1000

#: WBF's two thresholds, searched on validation like SatSplatYOLO's.
WBF_GRID = {"iou_thr": (0.4, 0.5, 0.55, 0.6, 0.7), "skip_box_thr": (0.0, 0.1, 0.25)}


def _num(v) -> float | None:
    """A metric for strict JSON: NaN (nothing to measure) becomes null."""
    return None if v is None or not np.isfinite(v) else float(v)


def _method(label: str) -> str:
    return "satsplat" if label in (PAPER, GUARDED, WITH_PARTMAP) else label


def _with_partmap(preds: list, run: SceneRun, frames: list) -> list:
    return [fuse_detections(p, run.partmap[i]) for p, i in zip(preds, frames)]


def _evaluate(preds, gts) -> EvalResult:
    names = [str(i) for i in range(len(preds))]
    return evaluate_detections(dict(zip(names, preds)), dict(zip(names, gts)))


def map50(preds, gts) -> float:
    """The score the threshold search maximises: mAP@0.5 over the given frames."""
    return _evaluate(preds, gts).map50


@dataclass
class TableRow:
    rig: str  # rig key or '-'
    method: str
    test: EvalResult
    val_map50: float
    params: dict = field(default_factory=dict)
    ci: dict | None = None       # 95 % block-bootstrap interval of the test mAP@0.5
    vs_real: dict | None = None  # paired test against the real frames on the test frames

    def to_json(self) -> dict:
        t = self.test
        return {"rig": self.rig, "method": self.method, "precision": _num(t.precision), "recall": _num(t.recall),
                "map50": _num(t.map50), "map50_95": _num(t.map50_95), "val_map50": _num(self.val_map50),
                "ci95": self.ci, "vs_real": self.vs_real, "params": self.params}


@dataclass
class SatelliteTable:
    satellite: str
    split: Split | None  # None: nothing tuned here, every frame is a test frame
    rows: list[TableRow]
    best_rig: str | None  # chosen on validation
    tuned_on: str | None = None  # the satellite whose validation frames chose the parameters (None: this one)
    test_frames: tuple = ()
    partmap_skipped: str | None = None  # why the part-map rows are missing (a run that asked for them)

    def row(self, rig: str, method: str) -> TableRow:
        return next(r for r in self.rows if r.rig == rig and r.method == method)

    def to_json(self) -> dict:
        split = ({"val": list(self.split.val), "test": list(self.split.test)} if self.split is not None
                 else {"val": [], "test": list(self.test_frames)})
        out = {"satellite": self.satellite, "split": split, "tuned_on": self.tuned_on or self.satellite,
               "best_rig": self.best_rig, "rows": [r.to_json() for r in self.rows]}
        if self.partmap_skipped is not None:
            out["partmap_skipped"] = self.partmap_skipped
        return out


def _uncertainty(preds, real, gts, block: int) -> tuple[dict, dict]:
    """The row's test interval and its paired test against the real frames (same frames, same replicates)."""
    ci = bootstrap_map50(preds, gts, block=block, n_boot=N_BOOT, seed=0)
    return ci.to_json(), paired_bootstrap(real, preds, gts, block=block, n_boot=N_BOOT, seed=0).to_json()


SEARCHES = ("grid", "staged")


def _predict(ens, run: SceneRun, renders, geometry, frames) -> list:
    return [ens(run.real[i], renders[i], geometry=None if geometry is None else geometry[i]).detections
            for i in frames]


def tune_and_score(run: SceneRun, satellite: str, val_fraction: float = 0.5, block: int = 6, seed: int = 0,
                   grid: dict | None = None, progress=None, search: str = "grid", cache: bool = True,
                   log=None) -> SatelliteTable:
    """The satellite's table from ``run``: every rig's searches on the validation frames (each
    stored under ``run.out/search`` and reused while its inputs are the same, unless ``cache`` is
    False), the chosen parameters scored once on the test frames; ``log`` gets a line per search."""
    if search not in SEARCHES:
        raise SatSplatError(f"search must be one of {', '.join(SEARCHES)}; got {search!r}")
    gts = ground_truth(run.scene, run.frames)
    n = len(run.frames)
    split = split_frames(n, val_fraction, block, seed, gap=1 if n >= 4 * block else 0, circular=True)
    val, test = list(split.val), list(split.test)
    gt_val, gt_test = [gts[i] for i in val], [gts[i] for i in test]
    real_all = [r.detections for r in run.results[(NO_RIG, "real")]]
    real_val, real_test = [real_all[i] for i in val], [real_all[i] for i in test]
    rows = []
    for (rig, method), results in run.results.items():
        if rig != NO_RIG:
            continue
        preds = [r.detections for r in results]
        tp = [preds[i] for i in test]
        rows.append(TableRow(rig, method, _evaluate(tp, gt_test), map50([preds[i] for i in val], gt_val), {},
                             *_uncertainty(tp, real_test, gt_test, block)))
    for rig in run.rigs:
        renders = run.renders[rig]
        geometry = run.geometry(rig)
        thresholds = {**(grid or DEFAULT_GRID), **(REGISTRATION_AXIS if geometry is not None else {})}
        data = search_data(run.real, renders, gts) if cache else {}
        # the literal row stays the paper's method: the 2D offset, its four thresholds tuned
        for label, g in (("satsplat", thresholds), (PAPER, grid or DEFAULT_GRID), ("wbf", WBF_GRID)):
            method = _method(label)
            if (rig, method) not in run.results:
                continue
            base = SatSplatParams.paper() if label == PAPER else None
            geo = geometry if label == "satsplat" else None
            kind = "staged" if label == "satsplat" and search == "staged" else "grid"
            searched = (partial(staged_search, run.real, renders, gts, map50, split, g, progress=progress, geometry=geo)
                        if kind == "staged" else
                        partial(grid_search, run.real, renders, gts, map50, split, g, base=base, method=method,
                                progress=progress, geometry=geo))
            fp = search_fingerprint(data, split, g, base, method, kind,
                                    run.out / "rigs" / rig / "renders" if geo is not None else None)
            t = time.perf_counter()
            s, hit = cached_search(run.out / SEARCH_DIR / f"{rig}__{label}.json" if cache else None, fp, searched)
            if log is not None:
                log(f"  {rig} {label}: {kind} search, validation mAP@0.5 {s.val_score:.3f} "
                    f"({'stored' if hit else f'{time.perf_counter() - t:.0f} s'})")
            ens = make_ensembler(method, s.params)
            preds = _predict(ens, run, renders, geo, test)
            rows.append(TableRow(rig, label, _evaluate(preds, gt_test), s.val_score,
                                 {"chosen": s.best, "all": params_to_json(s.params)},
                                 *_uncertainty(preds, real_test, gt_test, block)))
            if label == "satsplat":
                # the rule, fixed before any test number: the ensemble only where its paired
                # validation gain over the real frames has a 95 % lower bound above 0
                val_preds = _predict(ens, run, renders, geo, val)
                gain = paired_bootstrap(real_val, val_preds, gt_val, block=block, n_boot=N_BOOT, seed=0)
                use = gain.low > 0
                guarded = preds if use else real_test
                rows.append(TableRow(rig, GUARDED, _evaluate(guarded, gt_test),
                                     s.val_score if use else s.baseline_val,
                                     {"chosen": s.best, "all": params_to_json(s.params),
                                      "applied": bool(use), "val_gain": gain.to_json()},
                                     *_uncertainty(guarded, real_test, gt_test, block)))
                if run.partmap is not None:
                    fused = _with_partmap(preds, run, test)
                    rows.append(TableRow(rig, WITH_PARTMAP, _evaluate(fused, gt_test),
                                         map50(_with_partmap(val_preds, run, val), gt_val),
                                         {"chosen": s.best, "all": params_to_json(s.params)},
                                         *_uncertainty(fused, real_test, gt_test, block)))
    sat_rows = [r for r in rows if r.method == "satsplat" and np.isfinite(r.val_map50)]
    best = max(sat_rows, key=lambda r: r.val_map50).rig if sat_rows else None
    return SatelliteTable(satellite, split, rows, best, test_frames=tuple(test), partmap_skipped=run.partmap_skipped)


def score_transferred(run: SceneRun, satellite: str, source: SatelliteTable, block: int = 6) -> SatelliteTable:
    """Score every frame of ``run`` with the parameters ``source`` chose on its own validation frames.

    Nothing is tuned on this satellite: each rig's SatSplatYOLO and WBF rows use the source's
    parameters for the same rig (rigs the source lacks are left out), and the best rig is the
    source's. ``val_map50`` is NaN throughout; every row carries its 95 % block-bootstrap interval
    and the paired test against the real frames over all the frames (blocks of ``block`` frames).
    """
    gts = ground_truth(run.scene, run.frames)
    frames = list(range(len(run.frames)))
    real = [run.real[i] for i in frames]
    rows = []
    for (rig, method), results in run.results.items():
        if rig == NO_RIG:
            preds = [r.detections for r in results]
            rows.append(TableRow(rig, method, _evaluate(preds, gts), float("nan"), {},
                                 *_uncertainty(preds, real, gts, block)))
    for rig in run.rigs:
        geometry = None
        # (method, its parameters) -> predictions: the guarded and part-map rows reuse SatSplatYOLO's
        predicted: dict[tuple[str, str], list] = {}
        for label in ("satsplat", GUARDED, WITH_PARTMAP, PAPER, "wbf"):
            try:
                chosen = source.row(rig, label).params
            except StopIteration:
                continue
            if label == WITH_PARTMAP and run.partmap is None:
                continue
            params = params_from_json(_method(label), chosen["all"])
            ens = make_ensembler(_method(label), params)
            if getattr(params, "registration", "offset") == "depth" and geometry is None:
                geometry = run.geometry(rig)
                if geometry is None:
                    raise SatSplatError(f"{satellite}: {source.satellite}'s parameters for {rig} register through "
                                        f"depth, but this satellite's rig was rendered without it (--depth)")
            if chosen.get("applied", True):
                key = (_method(label), repr(params))
                if key not in predicted:
                    predicted[key] = _predict(ens, run, run.renders[rig],
                                              geometry if _method(label) == "satsplat" else None, frames)
                preds = predicted[key]
            else:
                preds = real
            if label == WITH_PARTMAP:
                preds = _with_partmap(preds, run, frames)
            rows.append(TableRow(rig, label, _evaluate(preds, gts), float("nan"),
                                 {**chosen, "from": source.satellite}, *_uncertainty(preds, real, gts, block)))
    return SatelliteTable(satellite, None, rows, source.best_rig, tuned_on=source.satellite,
                          test_frames=tuple(frames), partmap_skipped=run.partmap_skipped)
