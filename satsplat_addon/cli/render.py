"""``satsplat render``: a 3DGS model (INRIA .ply) + a rig (or any pose source) -> RGBA PNGs."""

from __future__ import annotations

import time

from .options import integer


def register(sub) -> None:
    p = sub.add_parser("render", help="render a 3DGS model from every camera of a rig",
                       description="Render an INRIA-layout 3DGS .ply from every camera of a rig folder (what "
                                   "`satsplat rig` writes) or any pose source, to OUT/<camera stem>.png (RGBA: "
                                   "RGB over the background, A = accumulated opacity). Reruns skip finished images.")
    p.add_argument("--model", required=True, help="3DGS model, INRIA .ply layout (INRIA, gsplat, nerfstudio)")
    p.add_argument("--rig", required=True, help="rig folder (sparse/0 or transforms.json), or any pose source")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"),
                   help="auto: CUDA when torch sees a GPU, else CPU")
    p.add_argument("--background", default="0,0,0", help="background colour r,g,b in [0, 1] (default 0,0,0)")
    p.add_argument("--sh-degree", type=integer(0, 3), default=None, help="use at most this SH degree (default: the model's)")
    p.add_argument("--threads", type=integer(1, 1024, "threads"), default=None,
                   help="CPU threads for torch (default: torch's choice; 1 can be faster on a busy machine)")
    p.set_defaults(func=run)


def parse_background(text: str) -> tuple[float, float, float]:
    from ..errors import SatSplatError

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(0.0 <= v <= 1.0 for v in values):
        raise SatSplatError(f"--background must be three numbers in [0, 1] like 0,0,0 (got {text!r})")
    return values


def pick_device(name: str):
    import torch

    from ..errors import SatSplatError

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise SatSplatError("--device cuda: torch sees no CUDA GPU (use --device cpu or auto)")
    return torch.device(name)


def run(args) -> int:
    import torch

    from ..errors import SatSplatError
    from ..gaussians import read_ply
    from ..io.cache import file_digest
    from ..io.outputs import check_output_dir
    from ..poses import load_poses
    from ..render.rig_render import render_rig

    check_output_dir(args.out, "render folder")
    background = parse_background(args.background)
    device = pick_device(args.device)
    if args.threads is not None:
        if args.threads < 1:
            raise SatSplatError(f"--threads must be at least 1 (got {args.threads})")
        torch.set_num_threads(args.threads)
    model = read_ply(args.model)
    if args.sh_degree is not None and not 0 <= args.sh_degree <= model.sh_degree:
        raise SatSplatError(f"--sh-degree must be in 0..{model.sh_degree} for this model", args.model)
    poses = load_poses(args.rig)
    start = time.perf_counter()
    result = render_rig(model, poses.cameras, args.out, background=background, sh_degree=args.sh_degree,
                        model_id=file_digest(args.model), device=device, prune=True)
    took = time.perf_counter() - start
    print(f"{len(model)} Gaussians (SH degree {model.sh_degree}) from {args.model}, "
          f"{len(poses.cameras)} cameras from {poses.source}, on {device}")
    print(f"rendered {len(result.rendered)}, up to date {len(result.skipped)} -> {args.out} ({took:.1f} s)")
    if result.removed:
        print(f"removed {len(result.removed)} renders of cameras no longer in the rig")
    return 0
