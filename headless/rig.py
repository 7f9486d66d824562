"""Poses -> attention centre -> rig, through the add-on's operators.

python headless/rig.py --poses P --method M --radius R [--radius-unit distance|world] --m M --seed S --out DIR [--blend OUT]
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    rigs, rig = _common.core("rig.rigs"), _common.core("pipeline.stages").RigConfig()  # the core's defaults
    p = argparse.ArgumentParser(prog="rig.py", description=__doc__)
    p.add_argument("--poses", required=True)
    p.add_argument("--method", default=rig.method, choices=rigs.METHODS)
    p.add_argument("--radius", type=float, default=rig.radius)
    p.add_argument("--radius-unit", default=rig.radius_unit, choices=rigs.RADIUS_UNITS)
    p.add_argument("--m", type=int, default=rig.m)
    p.add_argument("--seed", type=int, default=rig.seed)
    p.add_argument("--out", required=True, help="rig folder (COLMAP text + transforms.json + rig.json)")
    p.add_argument("--blend", help="save the scene as this .blend")
    return p


def body(args):
    import bpy

    _common.empty_scene()
    _common.call(bpy.ops.satsplat.import_poses, filepath=args.poses)
    props = bpy.context.scene.satsplat
    props.rig_method, props.rig_radius, props.rig_radius_unit = args.method, args.radius, args.radius_unit
    props.rig_m, props.rig_seed = args.m, args.seed
    _common.call(bpy.ops.satsplat.attention_centre)
    _common.call(bpy.ops.satsplat.build_rig)
    _common.call(bpy.ops.satsplat.export_rig, directory=args.out)
    print(f"rig of {args.method} written to {args.out}")
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
