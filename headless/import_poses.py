"""Import poses as Blender cameras: python headless/import_poses.py POSES [--blend OUT.blend]"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    p = argparse.ArgumentParser(prog="import_poses.py", description=__doc__)
    p.add_argument("poses", help="scene folder, COLMAP model folder, transforms.json or cameras.json")
    p.add_argument("--blend", help="save the scene as this .blend")
    return p


def body(args):
    import bpy

    _common.empty_scene()
    _common.call(bpy.ops.satsplat.import_poses, filepath=args.poses)
    print(f"imported {len(bpy.data.collections['SatSplat Cameras'].objects)} cameras")
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
