"""``satsplat train``: posed images -> 3DGS model (.ply), with every trainer knob as an option.

Writes OUT (INRIA .ply), OUT's ``.train.json`` log and ``.ckpt.pt`` checkpoint beside it.
A rerun continues from that checkpoint with its settings (options given again override), as
``--resume`` does; ``--restart`` starts from step 0 and overwrites it.
"""

from __future__ import annotations

import argparse
from dataclasses import MISSING, fields
from pathlib import Path

from .options import number


def _add_config_options(p: argparse.ArgumentParser) -> None:
    from ..train.config import TrainConfig

    g = p.add_argument_group("training settings (defaults: the trainer's; see TrainConfig)")
    for f in fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        default = f.default if f.default is not MISSING else None
        help_text = f"{f.metadata['help']} (default: {default!r})".replace("%", "%%")
        kw = dict(dest=f.name, default=argparse.SUPPRESS, help=help_text)
        if "choices" in f.metadata:
            kw["choices"] = f.metadata["choices"]
        if isinstance(default, bool):
            g.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        elif isinstance(default, tuple):
            g.add_argument(flag, type=number(), nargs=f.metadata.get("nargs", len(default)), metavar="V", **kw)
        elif isinstance(default, float):
            g.add_argument(flag, type=number(), **kw)  # finite; the ranges are TrainConfig's
        else:
            g.add_argument(flag, type=type(default), **kw)


def register(sub) -> None:
    p = sub.add_parser("train", help="learn a 3DGS model from posed images (CPU or CUDA)",
                       description="Posed images of an inspection orbit -> 3D Gaussian Splatting model (INRIA .ply). "
                                   "Holds out every 8th image and reports SSIM/PSNR (LPIPS when available locally). "
                                   "Also writes OUT's .train.json log and .ckpt.pt checkpoint beside it.")
    p.add_argument("--scene", required=True,
                   help="scene folder (images/ + sparse/0 or transforms.json), a COLMAP model folder "
                        "or a transforms.json")
    p.add_argument("--images", help="image folder (default: the one the poses name, e.g. scene/images)")
    p.add_argument("--out", required=True, help="output .ply")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true",
                      help="continue from OUT's checkpoint (the default when it exists; an error when it does not)")
    mode.add_argument("--restart", action="store_true",
                      help="start from step 0 even if OUT's checkpoint exists (it is overwritten)")
    p.add_argument("--checkpoint", help="checkpoint file (default: OUT with .ckpt.pt)")
    p.add_argument("--log", help="JSON training log (default: OUT with .train.json)")
    p.add_argument("--eval-dir", help="write the final held-out renders into this folder")
    p.add_argument("--config", help="JSON file of training settings (options given here override it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_config_options(p)
    p.set_defaults(func=run)


def _settings(args) -> dict:
    from ..errors import SatSplatError
    from ..io.atomic import read_json
    from ..train.config import TrainConfig

    out = {}
    if args.config:
        path = Path(args.config)
        out = read_json(path)
        if not isinstance(out, dict):
            raise SatSplatError("training settings must be a JSON object", path)
    for f in fields(TrainConfig):
        if f.name in vars(args):
            out[f.name] = getattr(args, f.name)
    return out


def run(args) -> int:
    from ..io.outputs import check_output_dir, check_output_file
    from ..train import TrainConfig, train
    from ..train.checkpoint import load_checkpoint
    from ..train.trainer import default_paths

    ckpt_default, log_default = default_paths(args.out)
    ckpt = Path(args.checkpoint) if args.checkpoint else ckpt_default
    check_output_file(args.out, "output model")
    check_output_file(ckpt, "checkpoint")
    check_output_file(Path(args.log) if args.log else log_default, "training log")
    if args.eval_dir:
        check_output_dir(args.eval_dir, "--eval-dir folder")
    settings = _settings(args)
    resume = args.resume or (ckpt.exists() and not args.restart)
    if resume:
        state = load_checkpoint(ckpt)
        cfg = TrainConfig.from_json(state["config"], **settings)
        if not args.resume:
            print(f"resuming from step {int(state['step'])} of {ckpt} (--restart starts over)", flush=True)
    else:
        cfg = TrainConfig.from_json({}, **settings)

    def on_eval(step, train_s, res):
        lp = f" LPIPS {res.lpips:.4f}" if res.lpips is not None else ""
        print(f"step {step:6d}  {train_s:7.1f} s  held-out PSNR {res.psnr:.2f} dB  SSIM {res.ssim:.4f}{lp}  "
              f"void alpha {res.void_alpha:.4f}", flush=True)

    result = train(args.scene, args.out, cfg, image_dir=args.images, resume=resume,
                   checkpoint_path=args.checkpoint, log_path=args.log, on_eval=on_eval,
                   progress_disable=True if args.quiet else None, eval_dir=args.eval_dir)
    f = result.final
    print(f"{result.steps} steps, {result.train_s:.1f} s training ({result.wall_s:.1f} s with evaluations), "
          f"{len(result.model)} Gaussians -> {result.ply_path}")
    if f is not None:
        print(f"held-out ({f.views} views): PSNR {f.psnr:.2f} dB, SSIM {f.ssim:.4f}, "
              + (f"LPIPS {f.lpips:.4f}" if f.lpips is not None else f.lpips_note))
        print(f"black space: mean alpha {f.void_alpha:.4f}, mean brightness {f.void_rgb_mean:.4f} over void pixels")
    print(f"log -> {result.log_path}   checkpoint -> {result.checkpoint_path}")
    return 0
