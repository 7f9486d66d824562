"""The whole pipeline on a scene through the add-on's operators, with the outputs of `satsplat run`.

    python headless/pipeline.py --scene S [--model M] [--rig R --radius X --m N --frames F] --out OUT
    blender -b -P headless/pipeline.py -- --scene S --out OUT

poses -> model -> attention centre -> rig -> renders -> detections -> ensembles -> metrics and
report: OUT/real, OUT/rigs/<rig key>/{rig,renders,detections}, OUT/results.json, OUT/report.
The arguments are `satsplat run`'s (one rig: a Blender scene holds one). Exit code 0 on
success, 2 on a SatSplat error (message, no traceback), 1 otherwise.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    p = argparse.ArgumentParser(prog="pipeline.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _common.add_scene_arguments(p)
    return p


def body(args):
    import bpy

    if not args.out:
        raise _common.error_type()("give --out (the output folder)")
    _common.prepare_scene(args)
    _common.call(bpy.ops.satsplat.render_rig, device=args.device)
    _common.call(bpy.ops.satsplat.detect)
    bpy.context.scene.satsplat.write_report = True
    _common.call(bpy.ops.satsplat.ensemble)
    _common.print_summary()
    print(f"report -> {bpy.context.scene.satsplat.out_dir}/report/report.md")
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
