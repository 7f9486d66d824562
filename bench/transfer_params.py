"""A never-tuned satellite's stored run scored with the parameters of *another* experiment.

    OMP_WAIT_POLICY=PASSIVE nice -n 10 .venv/bin/python bench/transfer_params.py \
        --out OUT --satellite sentinel-6 --scenes SCENES \
        --rigs spherical-random:1 spherical-fibonacci:1 circular-equidistant:0.5 --m 64 \
        --params-from results/experiment_reduced_depth/experiment.json --source unknown --source-m 8

A diagnostic, not a result: ``satsplat experiment`` scores a satellite that is never tuned on
(Sentinel-6) with the choices its source satellite made on validation *in the same experiment*.
This script asks what the same stored renders give with the choices the source made in another
experiment (e.g. the reduced setting's, m 8), to tell the effect of the number of renders from the
effect of the chosen thresholds. Nothing is chosen by it: the parameters are read as stored.

``--out`` is the experiment's output folder (``OUT/<satellite>`` holds the run); the run must be
complete (every stage cached), since the rigs, depth and detections are read back through
``pipeline.run.run_scene``. Rig keys of the source with ``_m<source-m>_`` are matched to this
run's ``_m<m>_``. Rows the source lacks (e.g. the part-map rows) are left out. Prints each row's
mAP@0.5 and its paired difference against the real frames over all frames (95 %, blocks of 6).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from satsplat_addon.assets import DEFAULT_DETECTOR  # noqa: E402
from satsplat_addon.detect import Detector  # noqa: E402
from satsplat_addon.detect.detector import DEFAULT_CONF, EVAL_CONF  # noqa: E402
from satsplat_addon.errors import SatSplatError  # noqa: E402
from satsplat_addon.io.atomic import read_json  # noqa: E402
from satsplat_addon.pipeline.experiment import EXPERIMENT_METHODS, SATELLITES, scene_folder  # noqa: E402
from satsplat_addon.pipeline.run import RunSettings, run_scene  # noqa: E402
from satsplat_addon.pipeline.scene import load_scene  # noqa: E402
from satsplat_addon.pipeline.stages import RigConfig  # noqa: E402
from satsplat_addon.pipeline.table import score_transferred  # noqa: E402

class StoredChoices:
    """``SatelliteTable.row(rig, method).params`` over another experiment's stored rows."""

    def __init__(self, table: dict, source_m: int, m: int):
        self.satellite = table["satellite"]
        self.best_rig = None
        self._rows = {(r["rig"].replace(f"_m{source_m}_", f"_m{m}_"), r["method"]): r
                      for r in table["rows"] if r["rig"] != "-"}

    def row(self, rig: str, method: str):
        if (rig, method) not in self._rows:
            raise StopIteration  # score_transferred leaves such rows out
        return SimpleNamespace(params=self._rows[(rig, method)]["params"])


def rig_arg(text: str) -> tuple[str, float]:
    method, _, radius = text.partition(":")
    return method, float(radius)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="the experiment's output folder")
    ap.add_argument("--satellite", default="sentinel-6", choices=list(SATELLITES))
    ap.add_argument("--scenes", type=Path, required=True)
    ap.add_argument("--rigs", nargs="+", type=rig_arg, required=True, help="METHOD:RADIUS ...")
    ap.add_argument("--m", type=int, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--params-from", type=Path, required=True, help="another experiment's experiment.json")
    ap.add_argument("--source", default="unknown", help="the satellite whose choices to take from it")
    ap.add_argument("--source-m", type=int, required=True)
    a = ap.parse_args(argv)
    try:
        tables = read_json(a.params_from).get("tables", {})
        if a.source not in tables:
            raise SatSplatError(f"{a.params_from} has no table for {a.source}")
        source = StoredChoices(tables[a.source], a.source_m, a.m)
        sat = SATELLITES[a.satellite]
        scene = load_scene(scene_folder(sat, a.scenes))
        settings = RunSettings(rigs=tuple(RigConfig(m, r, a.m, a.seed) for m, r in a.rigs), methods=EXPERIMENT_METHODS,
                               partmap_optional=True, frames=None, depth=True)
        # the experiment's detectors: real frames at the evaluation threshold, renders at the default
        run = run_scene(scene, Detector(DEFAULT_DETECTOR, conf=EVAL_CONF), settings, a.out / a.satellite,
                        render_detector=Detector(DEFAULT_DETECTOR, conf=DEFAULT_CONF))
        table = score_transferred(run, a.satellite, source)
    except SatSplatError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"| rig | method | mAP@0.5 | vs real [95 %] | p |\n|---|---|---:|---|---:|")
    for row in table.rows:
        v = row.vs_real
        print(f"| {row.rig} | {row.method} | {row.test.map50:.3f} | {v['estimate']:+.3f} [{v['low']:+.3f}, "
              f"{v['high']:+.3f}] | {v['p_value']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
