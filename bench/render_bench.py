"""Speed and memory of the 3DGS renderer's backends (issues 3 and 13), against a straightforward baseline.

Every row runs the compiled CPU rasterizer ("numba"), the torch rasterizer ("torch") and, where
it is not too slow, the naive torch baseline, in the same run, so the ratios hold even on a
shared machine. Targets on the 2-core development machine (2 threads), issue 13's for numba
(issue 3's, met earlier, for torch):
  50k Gaussians, 320x240:  forward <= 40 ms (torch 200 ms), forward+backward <= 150 ms (torch 1 s)
  200k Gaussians, 640x480: forward <= 250 ms (torch 1.5 s), peak memory <= 4 GB
  a 64-camera rig of the 50k model rendered to disk (RGBA PNG): <= 4 s (torch 15 s)
With --pipeline also `satsplat demo` (the virtual environment already made) and the 3DGS
trainer on the default scene, each once per backend (minutes each).

Models: ``satellite_model`` (box bus, two 3x1 m solar wings, dish; Gaussians on the surfaces,
in-plane sigma 1.5x their spacing, mostly opaque, SH degree 3, 2 % faint floaters), seen from
10 m with fx = 0.94 W so the 6.8 m span fills about 70 % of the width. Each configuration runs
in its own subprocess (peak memory = VmHWM of that process; "delta" = above its RSS right
before rendering); times are the median of --runs runs after one warm-up. "CPU ms" is the
process CPU time per frame (all threads): on a shared machine it shows how much of the wall time
was computing rather than waiting for a core.

Baseline ("naive", bench/_naive_raster.py): the same projection and INRIA tile lists, then a
Python loop over 16x16 tiles with dense [256, K] tensors and plain autograd. "vs numba" is a
row's time / the numba time of the same configuration in the same run; "max |d|" is the
largest pixel difference from the numba image. numba's JIT compile is not in the times: the
worker's warm-up call compiles or loads numba's on-disk cache.

The workers run with OMP_WAIT_POLICY=PASSIVE unless --omp-wait-policy says otherwise: with
libgomp's default (spinning) policy, every parallel torch op waits for a busy core whenever other
jobs share the machine, which made 2-thread runs 5-20x slower than 1-thread runs here.

    python bench/render_bench.py [--runs 5] [--threads 2] [--quick] [--profile] [--device cpu|cuda]
                                 [--omp-wait-policy PASSIVE|ACTIVE|default] [--pipeline]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

CONFIGS = [  # (label, implementation, mode, Gaussians, width); numba first: the others' ratios refer to it
    ("50k 320x240", "numba", "fwd", 50_000, 320),
    ("50k 320x240", "torch", "fwd", 50_000, 320),
    ("50k 320x240", "naive", "fwd", 50_000, 320),
    ("50k 320x240", "numba", "fwd+bwd", 50_000, 320),
    ("50k 320x240", "torch", "fwd+bwd", 50_000, 320),
    ("50k 320x240", "naive", "fwd+bwd", 50_000, 320),
    ("200k 640x480", "numba", "fwd", 200_000, 640),
    ("200k 640x480", "torch", "fwd", 200_000, 640),
    ("200k 640x480", "naive", "fwd", 200_000, 640),
    ("200k 640x480", "numba", "fwd+bwd", 200_000, 640),
    ("200k 640x480", "torch", "fwd+bwd", 200_000, 640),
    ("64-camera rig", "numba", "rig", 50_000, 320),
    ("64-camera rig", "torch", "rig", 50_000, 320),
]
TARGETS_MS = {  # (label, mode, implementation) -> ms
    ("50k 320x240", "fwd", "numba"): 40, ("50k 320x240", "fwd+bwd", "numba"): 150,
    ("200k 640x480", "fwd", "numba"): 250, ("64-camera rig", "rig", "numba"): 4000,
    ("50k 320x240", "fwd", "torch"): 200, ("50k 320x240", "fwd+bwd", "torch"): 1000,
    ("200k 640x480", "fwd", "torch"): 1500, ("64-camera rig", "rig", "torch"): 15000,
}
TARGET_PEAK_MB = {("200k 640x480", "fwd"): 4096}
PIPELINE_TARGETS_S = {"demo": 180, "trainer": 120}


def bench_camera(width: int, direction=(np.radians(35), np.radians(25)), name="bench.png"):
    from satsplat_addon.cameras import Camera, look_at_rotation

    az, el = direction
    height = width * 3 // 4
    C = 10.0 * np.array([np.cos(el) * np.sin(az), -np.sin(el), -np.cos(el) * np.cos(az)])
    R = look_at_rotation(C, np.zeros(3), [0, -1, 0])
    f = 0.9375 * width
    return Camera(f, f, width / 2, height / 2, width, height, R, -R @ C, name)


def rig_cameras(width: int, n: int = 64):
    i = np.arange(n) + 0.5
    el = np.arcsin(1 - 2 * i / n) * 0.8  # Fibonacci directions, away from the poles
    az = i * np.pi * (3 - np.sqrt(5))
    return [bench_camera(width, (a, e), f"frame_{k:05d}_r000.png") for k, (a, e) in enumerate(zip(az, el))]


def _mem_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return 0


def worker(cfg: dict) -> dict:
    """Run one configuration in this process; returns times (ms) and memory (MB)."""
    import torch

    torch.set_num_threads(cfg["threads"])
    sys.path.insert(0, str(HERE))
    from _naive_raster import naive_render

    from satsplat_addon.gaussians.synthetic import satellite_model
    from satsplat_addon.render import render, render_rig

    device = torch.device(cfg["device"])
    model = satellite_model(cfg["n"], seed=0, device=device)
    cam = bench_camera(cfg["width"])
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    out = {}

    if cfg["mode"] == "rig":
        cams = rig_cameras(cfg["width"])
        with torch.inference_mode():
            render(model, cams[0], backend=cfg["impl"])  # warm-up (numba: compile or load its cache)
        rss0 = _mem_kb("VmRSS")
        with tempfile.TemporaryDirectory() as tmp:
            t0, c0 = time.perf_counter(), time.process_time()
            render_rig(model, cams, tmp, backend=cfg["impl"])
            times, cpu = [(time.perf_counter() - t0) * 1e3], [(time.process_time() - c0) * 1e3]
        out.update(times=times, cpu=cpu, frames=len(cams))
    else:
        weight = torch.rand((cam.height, cam.width, 3), generator=torch.Generator().manual_seed(0)).to(device)

        def run():
            if cfg["mode"] == "fwd":
                with torch.inference_mode():
                    if cfg["impl"] != "naive":
                        o = render(model, cam, backend=cfg["impl"])
                        return o.rgb, o.n_evaluations
                    return naive_render(model, cam)
            leaves = {k: v.detach().clone().requires_grad_(True) for k, v in model.tensors().items()}
            m = type(model)(**leaves)
            if cfg["impl"] != "naive":
                o = render(m, cam, backend=cfg["impl"])
                rgb, ev = o.rgb, o.n_evaluations
            else:
                rgb, ev = naive_render(m, cam)
            (rgb * weight).sum().backward()
            return rgb.detach(), ev

        run()  # warm-up
        rss0 = _mem_kb("VmRSS")
        times, cpu = [], []
        for _ in range(cfg["runs"]):
            sync()
            t0, c0 = time.perf_counter(), time.process_time()
            rgb, ev = run()
            sync()
            times.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
        out.update(times=times, cpu=cpu, evaluations=int(ev))
        if cfg["impl"] != "numba" and device.type == "cpu":  # the same image as numba's?
            with torch.inference_mode():
                mine = render(model, cam, backend="numba").rgb
            out["max_diff"] = float((mine - rgb).abs().max())
    out.update(peak_mb=_mem_kb("VmHWM") / 1024, delta_mb=(_mem_kb("VmHWM") - rss0) / 1024)
    if device.type == "cuda":
        out["cuda_peak_mb"] = torch.cuda.max_memory_allocated() / 2**20
    return out


def profile(threads: int, device: str) -> None:
    """torch.profiler summary of the torch path, forward and forward+backward, 50k at 320x240."""
    import torch
    from torch.profiler import ProfilerActivity, profile as tprofile

    from satsplat_addon.gaussians.synthetic import satellite_model
    from satsplat_addon.render import render

    torch.set_num_threads(threads)
    model = satellite_model(50_000, seed=0, device=device)
    cam = bench_camera(320)
    for mode in ("fwd", "fwd+bwd"):
        leaves = {k: v.detach().clone().requires_grad_(mode != "fwd") for k, v in model.tensors().items()}
        m = type(model)(**leaves)

        def step():
            o = render(m, cam, backend="torch")
            if mode != "fwd":
                o.rgb.sum().backward()

        step()
        acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device == "cuda" else [])
        with tprofile(activities=acts) as prof:
            for _ in range(3):
                step()
        print(f"\n## profile: torch {mode}, 50k 320x240, {threads} threads, per frame")
        events = prof.key_averages()
        total = sum(e.self_cpu_time_total for e in events) / 3e3
        print(f"total {total:.1f} ms; stages (record_function, CPU total):")
        for e in events:
            if e.key.startswith("satsplat.") or e.key in ("_BlendBackward", "autograd::engine::evaluate_function: "
                                                                             "_BlendBackward"):
                print(f"  {e.key:<60s} {e.cpu_time_total / 3e3:8.1f} ms")
        print(events.table(sort_by="self_cpu_time_total", row_limit=15, max_name_column_width=40))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--quick", action="store_true", help="skip the slow naive 200k run")
    ap.add_argument("--profile", action="store_true", help="print a torch.profiler summary (torch path) and exit")
    ap.add_argument("--pipeline", action="store_true", help="also time `satsplat demo` and the trainer (minutes)")
    ap.add_argument("--omp-wait-policy", default="PASSIVE",
                    help="OMP_WAIT_POLICY for the workers (default PASSIVE; 'default' leaves the environment)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return
    if args.profile:
        profile(args.threads, args.device)
        return

    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if args.omp_wait_policy != "default":
        env["OMP_WAIT_POLICY"] = args.omp_wait_policy
    load = os.getloadavg()
    print(f"# render bench: threads {args.threads}, OMP_WAIT_POLICY {env.get('OMP_WAIT_POLICY', 'unset')}, "
          f"device {args.device}, median of {args.runs} runs, load average before {load[0]:.2f}, {os.cpu_count()} "
          "CPUs")
    print("| config | impl | mode | ms/frame median (min-max) | CPU ms | Gaussian-px evals/frame | evals/s "
          "| peak MB (delta) | vs numba | max abs diff | target |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    first_ms = {}
    for label, impl, mode, n, width in CONFIGS:
        if args.quick and impl == "naive" and n > 50_000:
            continue
        if impl == "numba" and args.device != "cpu":
            continue  # the compiled rasterizer is CPU-only: ratios then refer to torch
        runs = 1 if mode == "rig" else (3 if impl == "naive" and n > 50_000 else args.runs)
        cfg = dict(impl=impl, mode=mode, n=n, width=width, runs=runs, threads=args.threads, device=args.device)
        proc = subprocess.run([sys.executable, __file__, "--worker", json.dumps(cfg)], capture_output=True, text=True,
                              env=env, cwd=ROOT)
        if proc.returncode != 0:
            print(f"| {label} | {impl} | {mode} | failed: {proc.stderr.strip().splitlines()[-1]} |")
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        t = r["times"]
        med = statistics.median(t)
        per_frame = med / r["frames"] if mode == "rig" else med
        base = first_ms.setdefault((label, mode), med)
        ratio = f"{med / base:.1f}x" if med is not base else ""
        ev = r.get("evaluations")
        target = TARGETS_MS.get((label, mode, impl))
        tgt = ""
        if target:
            tgt = f"{'ok' if med <= target else 'MISSED'} (<= {target / 1000:g} s)"
            peak_target = TARGET_PEAK_MB.get((label, mode))
            if peak_target:
                tgt += f", memory {'ok' if r['peak_mb'] <= peak_target else 'MISSED'}"
        timing = (f"{med / 1000:.2f} s total = {per_frame:.0f} ms/frame (64 PNGs)" if mode == "rig"
                  else f"{med:.0f} ({min(t):.0f}-{max(t):.0f})")
        evals = f"{ev / 1e6:.1f} M" if ev else ""
        rate = f"{ev / (med / 1000) / 1e6:.0f} M/s" if ev else ""
        diff = f"{r['max_diff']:.1e}" if "max_diff" in r else ""
        memory = f"{r['peak_mb']:.0f} ({r['delta_mb']:+.0f})"
        cpu = statistics.median(r["cpu"]) / (r["frames"] if mode == "rig" else 1)
        print(f"| {label} | {impl} | {mode} | {timing} | {cpu:.0f} | {evals} | {rate} | {memory} | {ratio} | {diff} "
              f"| {tgt} |", flush=True)
    if args.pipeline:
        pipeline(env, args.device)
    load = os.getloadavg()
    print(f"\nload average after {load[0]:.2f} (the machine is shared: other jobs disturb these times)")


def _timed(cmd, env) -> tuple[float, float, str]:
    """(wall s, CPU s of the children, last output line) of a command."""
    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    after = os.times()
    cpu = after.children_user + after.children_system - before.children_user - before.children_system
    tail = (proc.stdout.strip().splitlines() or [""])[-1] if proc.returncode == 0 else \
        "failed: " + (proc.stderr.strip().splitlines() or ["?"])[-1]
    return wall, cpu, tail


def pipeline(env, device: str) -> None:
    """The two user-facing rows: `satsplat demo` (numba only: the torch run is in the README) and
    the trainer on the default scene, a fixed number of steps per backend."""
    print("\n| pipeline | impl | wall | CPU | vs numba | target | note |")
    print("|---|---|---:|---:|---:|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu, tail = _timed([sys.executable, "-m", "satsplat_addon", "demo", "--out", f"{tmp}/demo"], env)
        target = PIPELINE_TARGETS_S["demo"]
        print(f"| satsplat demo (venv made) | auto (numba) | {wall / 60:.1f} min | {cpu / 60:.1f} min | | "
              f"{'ok' if wall <= target else 'MISSED'} (<= {target / 60:g} min with the venv) | {tail[:80]} |",
              flush=True)
        steps = 300
        base = None
        for impl in ("numba", "torch"):
            cmd = [sys.executable, "-m", "satsplat_addon", "train", "--scene", str(ROOT / "assets" / "default_scene"),
                   "--out", f"{tmp}/train_{impl}.ply", "--iterations", str(steps), "--eval-every", "0",
                   "--checkpoint-every", "0", "--backend", impl, "--device", device]
            wall, cpu, tail = _timed(cmd, env)
            base = base or wall
            ratio = f"{wall / base:.1f}x" if impl != "numba" else ""
            print(f"| trainer, default scene, {steps} steps + final evaluation | {impl} | {wall:.0f} s | {cpu:.0f} s "
                  f"| {ratio} | | {tail[:80]} |", flush=True)


if __name__ == "__main__":
    main()
