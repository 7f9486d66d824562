"""The blend kernels with their blocks dealt to the threads by cost (``numba_kernels.thread_order``)
against the blocks in image order (numba's static schedule then gives each thread one band of the
image), on the same inputs in one run.

    python bench/thread_order_bench.py [--runs 9] [--threads 2]

Inputs: ``satellite_model`` (opaque surfaces, as ``render_bench.py``) seen centred and seen with the
target low in the frame, the scattered 40k model of ``blend_backward_bench.py``, and the default
scene's trained 3DGS model seen from three of its cameras. Prints per row the forward's and
backward's median times in both orders, their ratios, and whether the outputs are the same bits
(they must be), then the median ratios.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

from blend_backward_bench import scattered_model  # noqa: E402
from raster_spike import _median_ms  # noqa: E402  (median ms after one warm-up call)
from render_bench import bench_camera  # noqa: E402


def _low_camera(width: int):
    """The bench camera turned so that the target sits in the lower part of the frame."""
    from satsplat_addon.cameras import Camera, look_at_rotation

    cam = bench_camera(width)
    R = look_at_rotation(cam.center, np.array([0.0, -1.2, 0.0]), [0, -1, 0])
    return Camera(cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height, R, -R @ cam.center, "low.png")


def _default_scene():
    """The default scene's trained 3DGS model (``assets/default_scene/gaussians.ply``) and three of
    its cameras."""
    from satsplat_addon.gaussians.ply import read_ply
    from satsplat_addon.poses import load_poses

    scene = ROOT / "assets" / "default_scene"
    cams = load_poses(scene).cameras
    return read_ply(scene / "gaussians.ply"), [cams[k] for k in (5, 30, 60)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    import numba
    import torch

    from satsplat_addon.gaussians.synthetic import satellite_model
    from satsplat_addon.render import numba_kernels as K
    from satsplat_addon.render.cpu_forward import BLOCK, camera_args, forward, pixel_scale

    numba.set_num_threads(a.threads)
    rng = np.random.default_rng(0)
    cases = [("satellite 50k, centred", satellite_model(50_000, seed=0), [bench_camera(320)]),
             ("satellite 50k, low in frame", satellite_model(50_000, seed=0), [_low_camera(320)]),
             ("scattered 40k", scattered_model(40_000, rng), [bench_camera(320, (2.0, -0.2))])]
    model, cams = _default_scene()
    cases.append((f"default scene model ({len(model) // 1000}k)", model, cams))
    print(f"blend kernels, blocks by cost vs image order, {a.threads} threads, median of {a.runs} runs (ms)")
    print(f"{'scene':<34} {'view':>4} {'fwd image':>9} {'fwd cost':>9} {'ratio':>6} {'bwd image':>9} "
          f"{'bwd cost':>9} {'ratio':>6}  same bits")
    fr, br = [], []
    for label, model, cams in cases:
        inputs = tuple(np.ascontiguousarray(t.detach().to(torch.float32).numpy()) for t in
                       (model.means, model.f_dc, model.f_rest, model.opacity, model.log_scales, model.quats))
        inputs += (np.zeros((len(inputs[0]), 2), np.float32),)
        degree = int(round(np.sqrt(inputs[2].shape[1] + 1))) - 1
        for v, cam in enumerate(cams):
            res = forward(inputs, degree, camera_args(cam), pixel_scale(cam))
            H, W = cam.height, cam.width
            ts, pg, gd = res["tile_start"], res["pair_gauss"], res["gd"]
            image = np.arange(len(ts) - 1)
            by_cost = K.thread_order(np.diff(ts), a.threads)
            by_walk = K.thread_order(K.block_walks(res["last"], res["tile_start"], W, H, BLOCK), a.threads)
            f_img = K.blend_forward(gd, ts, pg, W, H, BLOCK, image)
            f_cost = K.blend_forward(gd, ts, pg, W, H, BLOCK, by_cost)
            ga = rng.normal(size=(H, W, 4))
            gt = rng.normal(size=(H, W))
            bargs = (gd, ts, pg, res["last"], res["T"], ga, gt, W, H, BLOCK)
            same = (all(np.array_equal(x, y) for x, y in zip(f_img, f_cost))
                    and np.array_equal(K.blend_backward(*bargs, image), K.blend_backward(*bargs, by_walk)))
            tf0 = _median_ms(lambda: K.blend_forward(gd, ts, pg, W, H, BLOCK, image), a.runs)
            tf1 = _median_ms(lambda: K.blend_forward(gd, ts, pg, W, H, BLOCK, by_cost), a.runs)
            tb0 = _median_ms(lambda: K.blend_backward(*bargs, image), a.runs)
            tb1 = _median_ms(lambda: K.blend_backward(*bargs, by_walk), a.runs)
            fr.append(tf1 / tf0)
            br.append(tb1 / tb0)
            print(f"{label:<34} {v:>4} {tf0:>9.1f} {tf1:>9.1f} {tf1 / tf0:>6.2f} {tb0:>9.1f} {tb1:>9.1f} "
                  f"{tb1 / tb0:>6.2f}  {'yes' if same else 'NO'}", flush=True)
    print(f"median ratio (by cost / image order): forward {statistics.median(fr):.2f}, "
          f"backward {statistics.median(br):.2f}")


if __name__ == "__main__":
    main()
