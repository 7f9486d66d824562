"""Spike (issue 13): which compiler for the CPU rasterizer's blending loop, numba or NVIDIA Warp?

Both run the same per-pixel front-to-back loop (INRIA's skips, clamp and early stop, float64)
over the same binned Gaussians (50k satellite model, 320x240, 8x8 blocks), and must give the same
image. Warp needs its own environment (it is not a project dependency), so the script runs in
two steps:

    python bench/raster_spike.py --save /tmp/spike.npz            # numba: bins, times, saves
    <warp venv>/bin/python bench/raster_spike.py --warp /tmp/spike.npz   # warp: times, compares

Times are the median of --runs runs after a warm-up (compile excluded; the compile time is
printed separately), per thread count, with the process CPU time per call (above the wall time:
several cores worked) and the process's OS threads (a worker pool adds threads; a serial
launch adds none).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _threads() -> int:
    """OS threads of this process (a parallel runtime's worker pool shows up here)."""
    return len(os.listdir("/proc/self/task"))


def _median_ms(fn, runs):
    fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def numba_side(path: str, runs: int) -> None:
    import numba
    import torch

    sys.path.insert(0, str(HERE))
    from render_bench import bench_camera

    from satsplat_addon.gaussians.synthetic import satellite_model
    from satsplat_addon.render import numba_kernels as K
    from satsplat_addon.render import numba_render as NR
    from satsplat_addon.render.cpu_forward import BLOCK, camera_args, forward

    model = satellite_model(50_000, seed=0)
    cam = bench_camera(320)
    inputs = [NR._np(t) for t in (model.means, model.f_dc, model.f_rest, model.opacity, model.log_scales,
                                  model.quats, torch.zeros(len(model), 2))]
    t0 = time.perf_counter()
    res = forward(tuple(inputs), 3, camera_args(cam), np.array([160.0, 120.0]))
    print(f"numba first call (compile or cache load): {time.perf_counter() - t0:.1f} s")
    W, H, s = cam.width, cam.height, BLOCK
    for threads in (1, 2):
        numba.set_num_threads(threads)
        cpu0 = time.process_time()
        order = K.thread_order(np.diff(res["tile_start"]), threads)
        ms = _median_ms(lambda: K.blend_forward(res["gd"], res["tile_start"], res["pair_gauss"], W, H, s, order), runs)
        cpu = (time.process_time() - cpu0) / (runs + 1) * 1e3
        print(f"| numba {numba.__version__} prange | {threads} | {ms:.1f} ms | CPU time {cpu:.1f} ms per call | "
              f"{_threads()} OS threads |")
    np.savez(path, gd=res["gd"], tile_start=res["tile_start"], pair_gauss=res["pair_gauss"], acc=res["acc"],
             T=res["T"], W=W, H=H, s=s)


def warp_side(path: str, runs: int) -> None:
    import warp as wp

    d = np.load(path)
    W, H, s = int(d["W"]), int(d["H"]), int(d["s"])
    nx = (W + s - 1) // s
    f64 = wp.float64

    @wp.kernel
    def blend(gd: wp.array2d(dtype=f64), tile_start: wp.array(dtype=wp.int64), pair_gauss: wp.array(dtype=wp.int64),
              W: int, s: int, nx: int, acc: wp.array3d(dtype=f64), T_out: wp.array2d(dtype=f64)):
        tid = wp.tid()
        px = tid % W
        py = tid // W
        blk = (py // s) * nx + px // s
        T = f64(1.0)
        c0 = f64(0.0)
        c1 = f64(0.0)
        c2 = f64(0.0)
        c3 = f64(0.0)
        fx = f64(float(px))
        fy = f64(float(py))
        for k in range(int(tile_start[blk]), int(tile_start[blk + 1])):
            g = int(pair_gauss[k])
            dx = gd[g, 0] - fx
            dy = gd[g, 1] - fy
            power = f64(-0.5) * (gd[g, 2] * dx * dx + gd[g, 4] * dy * dy) - gd[g, 3] * dx * dy
            if power > f64(0.0) or power < gd[g, 6]:
                continue
            alpha = wp.min(f64(0.99), gd[g, 5] * wp.exp(power))
            if alpha < f64(1.0 / 255.0):
                continue
            test_T = T * (f64(1.0) - alpha)
            if test_T < f64(1e-4):
                break
            w = alpha * T
            c0 += w * gd[g, 7]
            c1 += w * gd[g, 8]
            c2 += w * gd[g, 9]
            c3 += w * gd[g, 10]
            T = test_T
        acc[py, px, 0] = c0
        acc[py, px, 1] = c1
        acc[py, px, 2] = c2
        acc[py, px, 3] = c3
        T_out[py, px] = T

    wp.init()
    gd = wp.array(d["gd"], dtype=f64, device="cpu")
    ts = wp.array(d["tile_start"], dtype=wp.int64, device="cpu")
    pg = wp.array(d["pair_gauss"], dtype=wp.int64, device="cpu")
    acc = wp.zeros((H, W, 4), dtype=f64, device="cpu")
    T = wp.zeros((H, W), dtype=f64, device="cpu")

    def launch():
        wp.launch(blend, dim=W * H, inputs=[gd, ts, pg, W, s, nx, acc, T], device="cpu")
        wp.synchronize()

    before = _threads()
    t0 = time.perf_counter()
    launch()
    print(f"OS threads before the first launch {before}, after {_threads()}")
    print(f"warp first launch (compile or cache load): {time.perf_counter() - t0:.1f} s")
    cpu0 = time.process_time()
    ms = _median_ms(launch, runs)
    cpu = (time.process_time() - cpu0) / (runs + 1) * 1e3
    print(f"| warp {wp.__version__} CPU | (its own) | {ms:.1f} ms | CPU time {cpu:.1f} ms per launch | "
          f"{_threads()} OS threads |")
    diff = max(np.abs(acc.numpy() - d["acc"]).max(), np.abs(T.numpy() - d["T"]).max())
    print(f"max |warp - numba| = {diff:.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--save", help="numba side: bin, time, save to this .npz")
    ap.add_argument("--warp", help="warp side: load this .npz, time, compare")
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    if args.save:
        numba_side(args.save, args.runs)
    if args.warp:
        warp_side(args.warp, args.runs)


if __name__ == "__main__":
    main()
