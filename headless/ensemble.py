"""Ensemble and evaluate the detections on disk, through the add-on's operators.

    python headless/ensemble.py --scene S --rig R --radius X --m N --out OUT [--methods real satsplat] [--no-report]
    blender -b -P headless/ensemble.py -- --open scene.blend --out OUT

Writes OUT/results.json (and OUT/report) as `satsplat run` does; prints the metrics when the
scene has ground truth. Run render.py and detect.py with the same arguments first.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    p = argparse.ArgumentParser(prog="ensemble.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _common.add_scene_arguments(p)
    p.add_argument("--no-report", action="store_true", help="skip OUT/report")
    return p


def body(args):
    import bpy

    _common.prepare_scene(args)
    bpy.context.scene.satsplat.write_report = not args.no_report
    _common.call(bpy.ops.satsplat.ensemble)
    _common.print_summary()
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
