"""Render a rig (or one camera) with the 3DGS model, through the add-on's operators.

    python headless/render.py --scene S [--model M] --rig R --radius X --m N --out OUT [--camera NAME]
    blender -b -P headless/render.py -- --open scene.blend --out OUT

Renders go where `satsplat run` puts them (OUT/rigs/<rig key>/renders; --camera: that camera,
a real one into OUT/views/renders). Images already up to date are kept.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    p = argparse.ArgumentParser(prog="render.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _common.add_scene_arguments(p)
    p.add_argument("--camera", help="render only this camera object (e.g. frame_00003.png)")
    return p


def body(args):
    import bpy

    _common.prepare_scene(args, rig=not args.camera)
    if args.camera:
        _common.call(bpy.ops.satsplat.render_view, camera=args.camera, device=args.device)
    else:
        _common.call(bpy.ops.satsplat.render_rig, device=args.device)
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
