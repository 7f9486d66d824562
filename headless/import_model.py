"""Use a 3DGS model in a Blender scene: python headless/import_model.py MODEL.ply [--open IN.blend] [--points N] [--blend OUT.blend]

Without --open the scene starts empty (the model alone, e.g. to look at its point preview).
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    p = argparse.ArgumentParser(prog="import_model.py", description=__doc__)
    p.add_argument("model", help="INRIA-layout 3DGS .ply")
    p.add_argument("--open", help="add it to this .blend (e.g. one saved by rig.py)")
    p.add_argument("--points", type=int, default=20000, help="points in the preview (0: no preview)")
    p.add_argument("--blend", help="save the scene as this .blend")
    return p


def body(args):
    import bpy

    if args.open:
        bpy.ops.wm.open_mainfile(filepath=str(Path(args.open).resolve()))
    else:
        _common.empty_scene()
    _common.call(bpy.ops.satsplat.import_model, filepath=str(Path(args.model).resolve()), preview=args.points > 0,
                 preview_points=max(args.points, 1))
    print(f"model: {bpy.context.scene.satsplat.model_info}")
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
