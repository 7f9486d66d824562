"""Detect on the real frames and the rig's renders, through the add-on's operators.

    python headless/detect.py --scene S --rig R --radius X --m N --out OUT [--detector D.onnx --conf C]
    blender -b -P headless/detect.py -- --open scene.blend --out OUT

Run render.py with the same arguments first for the renders to be detected too.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    p = argparse.ArgumentParser(prog="detect.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _common.add_scene_arguments(p)
    return p


def body(args):
    import bpy

    _common.prepare_scene(args)
    _common.call(bpy.ops.satsplat.detect)
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
