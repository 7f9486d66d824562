"""The compiled blend backward (``numba_kernels.blend_backward``, a block walk) against the
per-pixel loop it replaced (``bench/_per_pixel_backward.py``), on the same inputs in one run.

    python bench/blend_backward_bench.py [--runs 7] [--threads 2]

Inputs, forward-rendered from three directions, float32 and float64, with random per-pixel
gradients (a fifth of them 0, as behind a mask): ``satellite_model`` (as ``render_bench.py``:
opaque surfaces, pixels stop early) at 320x240 and 640x480, and a scattered model at 320x240
(40k Gaussians in a 3 m ball, opacities spread over (0, 1), as a model early in training).
Prints per row the pairs, the median time of each kernel after one warm-up call, their ratio,
and whether the two gradients are the same bits (they must be).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from _per_pixel_backward import per_pixel_backward  # noqa: E402
from raster_spike import _median_ms  # noqa: E402  (median ms after one warm-up call)
from render_bench import bench_camera  # noqa: E402


def scattered_model(n: int, rng):
    """``n`` Gaussians spread through a 3 m ball, scales around 3 cm, opacities over (0, 1)."""
    import torch

    from satsplat_addon.gaussians import GaussianModel

    d = rng.normal(size=(n, 3))
    means = 3.0 * d / np.linalg.norm(d, axis=1, keepdims=True) * rng.random((n, 1)) ** (1 / 3)
    t = lambda a: torch.as_tensor(a, dtype=torch.float32)  # noqa: E731
    return GaussianModel(means=t(means), f_dc=t(rng.normal(size=(n, 3))), f_rest=t(0.1 * rng.normal(size=(n, 15, 3))),
                         opacity=t(rng.normal(size=n)), log_scales=t(np.log(0.03) + 0.7 * rng.normal(size=(n, 3))),
                         quats=t(rng.normal(size=(n, 4))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    import numba
    import torch

    from satsplat_addon.gaussians.synthetic import satellite_model
    from satsplat_addon.render import numba_kernels as K
    from satsplat_addon.render.cpu_forward import BLOCK, camera_args, forward, pixel_scale

    numba.set_num_threads(a.threads)
    print(f"blend backward, {a.threads} threads, median of {a.runs} runs")
    print(f"{'scene':<30} {'dtype':<8} {'pairs':>9} {'block walk ms':>14} {'per pixel ms':>13} {'ratio':>6}  same bits")
    rng = np.random.default_rng(0)
    ratios = []
    for kind, n, width in (("satellite", 50_000, 320), ("satellite", 200_000, 640), ("scattered", 40_000, 320)):
        model = satellite_model(n, seed=0) if kind == "satellite" else scattered_model(n, rng)
        for dtype in (torch.float32, torch.float64):
            inputs = tuple(np.ascontiguousarray(t.detach().to(dtype).numpy()) for t in
                           (model.means, model.f_dc, model.f_rest, model.opacity, model.log_scales, model.quats))
            inputs += (np.zeros((len(inputs[0]), 2), inputs[0].dtype),)
            for k, direction in enumerate(((0.6, 0.4), (2.0, -0.2), (3.8, 0.9))):
                cam = bench_camera(width, direction)
                res = forward(inputs, 3, camera_args(cam), pixel_scale(cam))
                H, W = cam.height, cam.width
                ga = rng.normal(size=(H, W, 4))
                ga[rng.random((H, W)) < 0.2] = 0.0
                gt = rng.normal(size=(H, W))
                args = (res["gd"], res["tile_start"], res["pair_gauss"], res["last"], res["T"], ga, gt, W, H, BLOCK)
                order = K.thread_order(K.block_walks(res["last"], res["tile_start"], W, H, BLOCK), a.threads)
                same = np.array_equal(K.blend_backward(*args, order), per_pixel_backward(*args))
                t_new = _median_ms(lambda: K.blend_backward(*args, order), a.runs)
                t_old = _median_ms(lambda: per_pixel_backward(*args), a.runs)
                ratios.append(t_new / t_old)
                label = f"{kind} {n // 1000}k {W}x{H} view {k}"
                print(f"{label:<30} {str(dtype).split('.')[-1]:<8} {len(res['pair_gauss']):>9} {t_new:>14.1f} "
                      f"{t_old:>13.1f} {t_new / t_old:>6.2f}  {'yes' if same else 'NO'}")
    print(f"median ratio (block walk / per pixel): {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
