"""``satsplat experiment``: the paper's Table on our satellites.

Rows: the four rig methods x radii (fractions of the mean camera distance to the attention
centre, i.e. of the inspection range: 0.1, 0.5, 1.0 in the full setting), each with SatSplatYOLO
and WBF tuned on the validation frames, SatSplatYOLO plus the 3D part map (``satsplat+partmap``),
plus the real frames alone, image-space TTA, and the part map alone and fused with the frames
(``partmap``, ``partmap-fused``: the whole orbit's detections voted in the 3DGS model).
Columns: precision, recall, mAP@0.5, mAP@0.5:0.95 on the test frames, per satellite:

* ``known``      a known-family design (seed 777) that the detector never saw (its training
                 designs are seeds 0..99 of that family);
* ``known-train`` a known-family design the detector was trained on (:data:`KNOWN_TRAIN_DESIGN`
                 of its dataset, in the train split), on an orbit it never saw (the dataset had
                 10 random views of it): the paper's known satellite, seen in training;
* ``unknown``    the embedded default scene (unknown family, seed 6);
* ``sentinel-6`` the Sentinel-6 CAD orbit, when its CAD model is in the data folder
                 (``SATSPLAT_SHARED_DATA``; by default ``shared/data`` beside the checkout). No threshold is
                 ever tuned on it: it takes the parameters and the best rig chosen on the
                 unknown satellite's validation frames and is scored on all its frames.

Scenes and 3DGS models that are missing are made (Blender synth, then ``satsplat train``), so the
full setting is one resumable command; every stage below is cached.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..detect import Detector
from ..errors import SatSplatError
from ..io.atomic import write_json, write_text
from ..rig.rigs import METHODS
from .run import ALL_METHODS, NO_RIG, RunSettings, run_scene
from .scene import load_scene
from .stages import RigConfig
from .table import SatelliteTable, score_transferred, tune_and_score

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SCENE = REPO / "assets" / "default_scene"
SHARED_DATA = Path(os.environ.get("SATSPLAT_SHARED_DATA", REPO.parent / "shared" / "data"))


#: Every method of a run, the part map included.
EXPERIMENT_METHODS = ALL_METHODS + ("partmap",)

#: How the table names the rows without a rig.
NO_RIG_LABELS = {"real": "real frames", "tta": "image TTA", "partmap": "part map",
                 "partmap-fused": "part map + frames"}


@dataclass(frozen=True)
class Satellite:
    name: str
    folder: str  # scene folder under the scenes directory (or an absolute path)
    synth: dict | None = None  # scene_spec_from_options(...) arguments to build it when missing
    needs: Path | None = None  # a file that must exist (the CAD model)
    tune_on: str | None = None  # never tune on this one: take that satellite's validation choices


#: The shipped detector's dataset is ``satsplat synth dataset --family known --designs 100
#: --views-per-design 10 --seed 0`` (split by design: 80 train, 20 val); this design of it went to
#: the train split (4 antennas, 9 thrusters, 2 panels).
KNOWN_TRAIN_DESIGN = 0

SATELLITES = {
    "known": Satellite("known", "known_777", {"family": "known", "seed": 777}),
    "known-train": Satellite("known-train", f"known_train_d{KNOWN_TRAIN_DESIGN:05d}",
                             {"family": "known", "dataset_seed": 0, "design_index": KNOWN_TRAIN_DESIGN}),
    "unknown": Satellite("unknown", str(DEFAULT_SCENE)),  # always the embedded scene
    "sentinel-6": Satellite("sentinel-6", "sentinel6", {"cad": str(SHARED_DATA / "Sentinel-6.glb"),
                                                        "labels": str(SHARED_DATA / "sentinel6_labels.json")},
                            needs=SHARED_DATA / "Sentinel-6.glb", tune_on="unknown"),
}

QUICK_GRID = {"group_iou": (0.4, 0.6), "min_purity": (0.2, 0.4), "merge_iou": (0.6,), "fuse_iou": (0.4, 0.6)}


@dataclass(frozen=True)
class Setting:
    name: str
    frames: int | None
    m: int
    radii: tuple[float, ...]
    rig_methods: tuple[str, ...] = METHODS
    satellites: tuple[str, ...] = tuple(SATELLITES)
    grid: dict | None = None  # None: ensemble.search.DEFAULT_GRID
    depth: bool = False  # render the rigs with depth: the search then also chooses the registration
    search: str = "grid"  # 'staged': also every other SatSplatYOLO option, one at a time (table.SEARCHES)
    # satellite -> its rigs as (method, radius), instead of rig_methods x radii (see best_rigs)
    chosen_rigs: tuple | None = None

    def rigs_for(self, sat: "Satellite", seed: int) -> tuple:
        """The rig configurations of satellite ``sat`` (one never tuned on takes its source's)."""
        if self.chosen_rigs is None:
            return tuple(RigConfig(m, r, self.m, seed) for m in self.rig_methods for r in self.radii)
        chosen = dict(self.chosen_rigs)
        name = sat.tune_on or sat.name
        if name not in chosen:
            raise SatSplatError(f"no rigs were chosen for satellite {name} (chosen for: {', '.join(chosen) or 'none'})")
        return tuple(RigConfig(m, r, self.m, seed) for m, r in chosen[name])


SETTINGS = {
    "quick": Setting("quick", frames=12, m=4, radii=(0.1,), satellites=("unknown",), grid=QUICK_GRID),
    # the full setting cut to what a 2-core CPU renders in about an hour: every frame, m = 8
    "reduced": Setting("reduced", frames=None, m=8, radii=(0.1, 0.5, 1.0)),
    "full": Setting("full", frames=None, m=64, radii=(0.1, 0.5, 1.0)),
}


def best_rigs(experiment_json: str | Path, k: int) -> tuple:
    """Per satellite tuned in an earlier experiment (its ``experiment.json``): the (method, radius)
    of its ``k`` best SatSplatYOLO rows on validation (ties: the table's order), best first -- to
    run a larger setting (the full m = 64) for the configurations chosen on validation only."""
    from ..io.atomic import read_json

    if k < 1:
        raise SatSplatError(f"the number of rigs to take must be at least 1, got {k}")
    data = read_json(experiment_json)
    tables = data.get("tables") if isinstance(data, dict) else None
    if not isinstance(tables, dict):
        raise SatSplatError("not an experiment.json (no 'tables')", experiment_json)
    out = []
    for name, table in tables.items():
        if table.get("tuned_on", name) != name:
            continue  # scored with another satellite's choices: it takes that one's rigs
        rows = [r for r in table.get("rows", []) if r.get("method") == "satsplat" and r.get("val_map50") is not None]
        if not rows:
            raise SatSplatError(f"satellite {name} has no SatSplatYOLO row with a validation score", experiment_json)
        ranked = sorted(range(len(rows)), key=lambda i: (-rows[i]["val_map50"], i))[:k]
        configs = [RigConfig.from_key(rows[i]["rig"]) for i in ranked]
        out.append((name, tuple((c.method, c.radius) for c in configs)))
    return tuple(out)


def scene_folder(sat: Satellite, scenes_dir: Path) -> Path:
    """``folder`` under ``scenes_dir`` (an absolute ``folder`` stands for itself)."""
    return scenes_dir / sat.folder


def ensure_scene(sat: Satellite, scenes_dir: Path, log=print) -> Path:
    """The satellite's scene folder, built with the Blender synth when it is missing (resumable)."""
    folder = scene_folder(sat, scenes_dir)
    if (folder / "scene.json").exists() or (folder / "sparse").exists():
        return folder
    if sat.synth is None:
        raise SatSplatError(f"satellite {sat.name}: no scene at {folder} and no recipe to build one")
    from ..blender.synth.renderer import make_renderer
    from ..synth.options import scene_spec_from_options
    from ..synth.scene_builder import build_scene

    log(f"{sat.name}: building the scene {folder} (Blender/Cycles)")
    build_scene(scene_spec_from_options(**sat.synth), folder, make_renderer)
    return folder


def ensure_model(folder: Path, log=print) -> Path:
    """The scene's 3DGS model, trained with the default recipe when it is missing (resumable)."""
    ply = folder / "gaussians.ply"
    if not ply.exists():
        from ..train.trainer import train

        log(f"{folder.name}: training its 3DGS model (satsplat train defaults)")
        train(folder, ply, resume=(folder / "gaussians.ckpt.pt").exists())
    return ply


def available(setting: Setting, catalogue: dict[str, Satellite] | None = None, log=print) -> list[Satellite]:
    catalogue = SATELLITES if catalogue is None else catalogue
    out = []
    for name in setting.satellites:
        if name not in catalogue:
            raise SatSplatError(f"unknown satellite {name!r}; known: {', '.join(catalogue)}")
        sat = catalogue[name]
        if sat.needs is not None and not sat.needs.exists():
            log(f"{name}: skipped ({sat.needs} is not there)")
            continue
        out.append(sat)
    return out


@dataclass
class ExperimentResult:
    setting: Setting
    tables: dict[str, SatelliteTable] = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {"setting": self.setting.name, "tables": {k: t.to_json() for k, t in self.tables.items()}}
        if self.setting.chosen_rigs is not None:
            out["chosen_rigs"] = {name: [list(r) for r in rigs] for name, rigs in self.setting.chosen_rigs}
        return out


def _cell(v) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3f}"


def table_markdown(result: ExperimentResult) -> str:
    sats = list(result.tables)
    head = "| rig | radius | method | " + " | ".join(f"{s} P | {s} R | {s} mAP@0.5 | {s} mAP@.5:.95" for s in sats) + " |"
    lines = [head, "|" + "---|" * (3 + 4 * len(sats))]
    keys = []
    for t in result.tables.values():
        for r in t.rows:
            if (r.rig, r.method) not in keys:
                keys.append((r.rig, r.method))
    order = list(NO_RIG_LABELS)
    keys.sort(key=lambda k: (k[0] != NO_RIG, k[0], order.index(k[1]) if k[1] in order else len(order), k[1]))
    for rig, method in keys:
        cells = []
        for s in sats:
            try:
                r = result.tables[s].row(rig, method)
                cells += [_cell(r.test.precision), _cell(r.test.recall), _cell(r.test.map50), _cell(r.test.map50_95)]
            except StopIteration:
                cells += ["-"] * 4
        if rig == NO_RIG:
            label, radius = NO_RIG_LABELS.get(method, method), "-"
        else:
            label, radius = rig.split("_r")[0], rig.split("_r")[1].split("_")[0]
        lines.append(f"| {label} | {radius} | {method} | " + " | ".join(cells) + " |")
    best = ", ".join(f"{s}: `{t.best_rig}`" for s, t in result.tables.items())
    lines += ["", f"Best SatSplatYOLO rig per satellite, chosen on validation frames: {best}."]
    for s, t in result.tables.items():
        if t.tuned_on is not None:
            lines.append(f"{s}: nothing tuned on it; parameters and best rig from {t.tuned_on}'s validation "
                         f"frames, scored on all {len(t.test_frames)} frames.")
        else:
            lines.append(f"{s}: tuned on {len(t.split.val)} validation frames, scored on {len(t.split.test)} "
                         f"disjoint test frames.")
        if t.partmap_skipped is not None:
            lines.append(f"{s}: no part-map rows: {t.partmap_skipped}")
    return "\n".join(lines)


def run_experiment(setting: Setting, out: str | Path, detector_path: str | Path, scenes_dir: str | Path,
                   seed: int = 0, device=None, conf: float = 0.001, render_conf: float = 0.25,
                   catalogue: dict[str, Satellite] | None = None, log=print, executor=None) -> ExperimentResult:
    """Every satellite of ``setting`` (looked up in ``catalogue``, default :data:`SATELLITES`), each
    with its rigs (:meth:`Setting.rigs_for`); ``executor`` (:mod:`..render.executors`, default in
    process) renders the rigs."""
    out, scenes_dir = Path(out), Path(scenes_dir)
    detector = Detector(detector_path, conf=conf)
    render_detector = Detector(detector_path, conf=render_conf)
    result = ExperimentResult(setting)
    sats = available(setting, catalogue, log)
    names = {s.name for s in sats}
    for sat in sats:
        if sat.tune_on is not None and sat.tune_on not in names:
            raise SatSplatError(f"satellite {sat.name} is never tuned on: it takes {sat.tune_on!r}'s validation "
                                f"choices, so add {sat.tune_on} to the experiment's satellites")
    for sat in sorted(sats, key=lambda s: s.tune_on is not None):  # the tuned ones first
        folder = ensure_scene(sat, scenes_dir, log)
        ensure_model(folder, log)
        scene = load_scene(folder)
        settings = RunSettings(rigs=setting.rigs_for(sat, seed), methods=EXPERIMENT_METHODS, partmap_optional=True,
                               frames=setting.frames, device=device, depth=setting.depth)
        run = run_scene(scene, detector, settings, out / sat.name, log=log, render_detector=render_detector,
                        executor=executor)
        if sat.tune_on is None:
            result.tables[sat.name] = tune_and_score(run, sat.name, grid=setting.grid, seed=seed,
                                                     search=setting.search, log=log)
        else:
            result.tables[sat.name] = score_transferred(run, sat.name, result.tables[sat.tune_on])
        write_json(out / "experiment.json", result.to_json())
        log(f"{sat.name}: done ({run.timings['total']:.0f} s)")
    write_text(out / "table.md", f"# SatSplatYOLO experiment ({setting.name} setting)\n\n" + table_markdown(result) + "\n")
    return result
