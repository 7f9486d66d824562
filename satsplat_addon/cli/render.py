"""``satsplat render``: a 3DGS model (INRIA .ply) + a rig (or any pose source) -> RGBA PNGs."""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

from .options import integer


def register(sub) -> None:
    p = sub.add_parser("render", help="render a 3DGS model from every camera of a rig",
                       description="Render an INRIA-layout 3DGS .ply from every camera of a rig folder (what "
                                   "`satsplat rig` writes) or any pose source, to OUT/<camera stem>.png (RGBA: "
                                   "RGB over the background, A = accumulated opacity); several rigs go to "
                                   "OUT/<rig folder name>/. Reruns skip finished images.")
    p.add_argument("--model", required=True, help="3DGS model, INRIA .ply layout (INRIA, gsplat, nerfstudio)")
    p.add_argument("--rig", required=True, nargs="+",
                   help="rig folder (sparse/0 or transforms.json), or any pose source; several: one after the "
                        "other, each into OUT/<its folder name>")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"),
                   help="auto: CUDA when torch sees a GPU, else CPU")
    p.add_argument("--backend", default="auto", choices=("auto", "torch", "numba"),
                   help="rasterizer: numba (compiled, CPU), torch (any device, the CUDA path), or auto: numba on "
                        "the CPU when it loads, else torch (default)")
    p.add_argument("--executor", default="inprocess", choices=("inprocess", "ray"),
                   help="ray: render blocks of cameras as Ray tasks (pip install 'satsplat[cluster]'); "
                        "a local Ray instance unless --ray-address")
    p.add_argument("--ray-address", default=None,
                   help="join this Ray cluster (host:port, or auto) instead of starting a local instance")
    p.add_argument("--workers", type=integer(1, 4096, "CPUs"), default=None, help="CPUs of the local Ray instance (default: all)")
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


def run(args) -> int:
    import torch

    from ..errors import SatSplatError
    from ..gaussians import read_ply
    from ..io.cache import file_digest
    from ..io.outputs import check_output_dir
    from ..poses import load_poses
    from ..render.backends import BackendFallback, resolve_backend
    from ..render.rig_render import render_rig
    from ..torch_env import torch_device

    check_output_dir(args.out, "render folder")
    background = parse_background(args.background)
    device = torch_device(args.device)
    if args.threads is not None:
        if args.threads < 1:
            raise SatSplatError(f"--threads must be at least 1 (got {args.threads})")
        torch.set_num_threads(args.threads)
    model = read_ply(args.model)
    if args.sh_degree is not None and not 0 <= args.sh_degree <= model.sh_degree:
        raise SatSplatError(f"--sh-degree must be in 0..{model.sh_degree} for this model", args.model)
    rigs = [load_poses(rig) for rig in args.rig]
    outs = rig_outputs(args.out, args.rig)
    with warnings.catch_warnings(record=True) as fell_back:  # one plain line when numba falls back to torch
        warnings.simplefilter("always", BackendFallback)
        backend = resolve_backend(args.backend, device)
    for w in fell_back:
        print(f"satsplat render: {w.message}", file=sys.stderr)
    executor = None
    if args.executor != "inprocess" or args.ray_address:
        from ..render.executors import make_executor

        executor = make_executor("ray", args.ray_address, args.workers)
    try:
        for poses, out in zip(rigs, outs):
            start = time.perf_counter()
            result = render_rig(model, poses.cameras, out, background=background, sh_degree=args.sh_degree,
                                model_id=file_digest(args.model), device=device, backend=backend,
                                executor=executor, prune=True)
            took = time.perf_counter() - start
            print(f"{len(model)} Gaussians (SH degree {model.sh_degree}) from {args.model}, "
                  f"{len(poses.cameras)} cameras from {poses.source}, on {device} ({backend} rasterizer"
                  f"{', ' + executor.name + ' executor' if executor is not None else ''})")
            print(f"rendered {len(result.rendered)}, up to date {len(result.skipped)} -> {out} ({took:.1f} s)")
            if result.removed:
                print(f"removed {len(result.removed)} renders of cameras no longer in the rig")
    finally:
        if executor is not None:
            executor.close()
    return 0


def rig_outputs(out: str, rigs: list[str]) -> list[Path]:
    """Where each rig renders: OUT for one rig; OUT/<rig folder name> for several (distinct names)."""
    from ..errors import SatSplatError

    if len(rigs) == 1:
        return [Path(out)]
    names = [_rig_name(r) for r in rigs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SatSplatError(f"several rigs are named {dup[0]!r}: their renders would share OUT/{dup[0]}; "
                            "render them into separate --out folders")
    return [Path(out) / n for n in names]


def _rig_name(rig: str) -> str:
    """A rig's folder name: the folder itself, or the scene folder above sparse/0 or a transforms.json."""
    p = Path(rig).resolve()
    if p.is_file():
        p = p.parent
    if p.name.isdigit() and p.parent.name == "sparse":
        p = p.parent.parent
    return p.name
