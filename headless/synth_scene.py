"""Build a synthetic satellite scene headless, through the ``satsplat.synth_scene`` operator.

    python headless/synth_scene.py --out DIR [options]           (the bpy module)
    blender -b -P headless/synth_scene.py -- --out DIR [options]  (a Blender binary)

The options are those of ``satsplat synth scene`` (``--help``). Exits 0 on success, 2 on bad
arguments or when the operator fails (the error on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def operator_kwargs(args: argparse.Namespace) -> dict:
    """CLI options -> operator properties (None -> the operator's 'default' sentinel)."""
    o = _common.core("cli.synth").scene_options(args)
    if o["dataset_seed"] is not None and o["design_index"] is None:
        raise _common.error_type()("--dataset-seed picks a detector dataset: give the design with --design-index")
    kw = {
        "out_dir": str(Path(args.out).resolve()),
        "from_scene": str(Path(args.from_scene).resolve()) if args.from_scene else "",
        "family": o["family"] or "DEFAULT", "seed": -1 if o["seed"] is None else o["seed"],
        "design_index": -1 if o["design_index"] is None else o["design_index"],
        "dataset_seed": o["dataset_seed"] or 0, "dataset_designs": o["dataset_designs"],
        "dataset_val_fraction": o["dataset_val_fraction"],
        "cad_path": o["cad"] or "", "labels_path": o["labels"] or "", "design_path": o["design"] or "",
        "range_m": o["range_m"] or 0.0, "samples": o["samples"] or 0,
        "sun_strength": -1.0 if o["sun_strength"] is None else o["sun_strength"],
        "earth_albedo": -1.0 if o["earth_albedo"] is None else o["earth_albedo"],
    }
    if o["family"] is None and o["seed"] is not None:
        kw["family"] = _common.core("synth.scene_spec").DEFAULT_FAMILY
    for key in ("trajectory", "frames", "fov", "width", "height", "denoise", "threads", "sun", "stars", "noise",
                "motion_blur", "points_per_frame", "scene_seed", "elevation_amplitude", "yaw_step", "altitude_km"):
        kw[key] = o[key]
    rules, light = _common.core("synth.labels").LabelRules(), _common.core("synth.lighting").Lighting()
    for key, default in (("sun_azimuth", light.sun_azimuth_deg), ("sun_elevation", light.sun_elevation_deg),
                         ("min_visible", rules.min_visible_fraction), ("min_size", rules.min_size_px)):
        kw[key] = default if o[key] is None else o[key]
    return kw


def parser():
    p = argparse.ArgumentParser(prog="synth_scene.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    _common.core("cli.synth").add_scene_arguments(p)
    return p


def body(args):
    import bpy

    _common.call(bpy.ops.satsplat.synth_scene, **operator_kwargs(args))


if __name__ == "__main__":
    _common.main(parser, body)
