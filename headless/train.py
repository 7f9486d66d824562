"""Posed images -> 3DGS model (.ply), through the add-on's operator (satsplat.train_gaussians).

python headless/train.py --scene DIR --out PLY [--iterations N] [--sh-degree D] [--max-gaussians N]
                         [--device auto|cpu|cuda] [--threads T] [--settings JSON] [--resume] [--blend OUT]

Needs PyTorch in the Python that runs it (the bpy wheel's environment has it; a stock Blender's
Python does not: there use ``satsplat train``).
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # `blender -P` does not put the script's folder there
import _common  # noqa: E402


def parser():
    cfg = _common.core("train.config").TrainConfig()  # the trainer's defaults
    p = argparse.ArgumentParser(prog="train.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", required=True, help="scene folder, COLMAP model folder or transforms.json")
    p.add_argument("--out", required=True, help="output .ply")
    p.add_argument("--iterations", type=int, default=cfg.iterations)
    p.add_argument("--sh-degree", type=int, default=cfg.sh_degree)
    p.add_argument("--max-gaussians", type=int, default=cfg.max_gaussians)
    p.add_argument("--device", default=cfg.device, choices=("auto", "cpu", "cuda"))
    p.add_argument("--threads", type=int, default=cfg.threads)
    p.add_argument("--settings", help="JSON file with any other training settings")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--blend", help="save the scene as this .blend")
    return p


def body(args):
    import bpy

    _common.empty_scene()
    props = bpy.context.scene.satsplat
    props.train_scene, props.train_out = args.scene, args.out
    props.train_iterations, props.train_sh_degree = args.iterations, args.sh_degree
    props.train_max_gaussians, props.train_device, props.train_threads = args.max_gaussians, args.device, args.threads
    props.train_settings, props.train_resume = args.settings or "", args.resume
    _common.call(bpy.ops.satsplat.train_gaussians)
    print(f"3DGS model written to {args.out}")
    _common.save_blend(args.blend)


if __name__ == "__main__":
    _common.main(parser, body)
