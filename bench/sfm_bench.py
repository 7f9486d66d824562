"""Structure from motion on inspection orbits against their true poses (issue 16's table).

    python bench/sfm_bench.py [--scenes-dir bench_out/sfm_scenes] [--cad CAD.glb --labels LABELS.json]
                              [--out bench_out/sfm] [--psnr default --iterations 1000]
                              [--json results/sfm_bench.json]

Scenes (84 frames, 320x240): the project's default scene (assets/default_scene), a known-family
orbit (``synth scene --family known --seed 777``), a CW natural-motion circumnavigation
(``--trajectory cw-nmc``) and, when ``--cad``/``--labels`` name the Sentinel-6 model, its
orbit. Missing scenes are rendered once into ``--scenes-dir`` with ``satsplat synth scene``
(2-6 min each with Blender) and reused; the CAD scene is skipped with a message when no CAD
file is given or found. For each scene, each configuration below runs ``run_sfm`` and prints
registered images, seconds, and the camera-centre (% of the true centres' spread) and rotation
errors after a similarity alignment:

- ``flow+K``: the default: flow tracks and the orbit mapper, the known intrinsics from the
  scene's scene.json held fixed;
- ``flow+K+patch``: the same, then two rounds of reference-patch re-location (``patch_rounds=2``;
  not run unless named);
- ``flow+K+priors``: plus pose priors from a noisy nominal trajectory: the true centres with
  Gaussian noise of 5 % of the mean range per axis, given with that sigma (reported apart: the
  issue's targets are for images alone; the orbit mapper uses priors only to put the model in
  their frame);
- ``flow``: flow tracks without the intrinsics (pycolmap's incremental mapper, intrinsics refined);
- ``corners+K``: the previous default (corners joined by flow where detected in both frames,
  pycolmap's incremental mapper);
- ``tracks+K``: KLT tracks through the orbit, pycolmap's incremental mapper;
- ``sift-seq``: SIFT, COLMAP sequential matching, unknown intrinsics (the first default; not run
  unless named).

``--psnr SCENE ...`` then trains 3DGS (``satsplat_addon.train``, ``--iterations`` each, the same
settings) on the ``flow+K`` poses and on the true poses of the same registered images, both
started from the same points: the SfM points, moved into the true frame by the similarity that
aligns the SfM centres to the true ones (Umeyama) for the true-pose run. It prints the held-out
PSNR of both (every 8th registered image held out, as ``satsplat train`` does). ``--json`` writes
every row (and the PSNR pair) to a file. The machine is shared: times are indicative.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from satsplat_addon.errors import SatSplatError  # noqa: E402
from satsplat_addon.poses import load_poses, write_colmap_text  # noqa: E402
from satsplat_addon.poses.sfm import SfmIncomplete, SfmOptions, run_sfm  # noqa: E402
from satsplat_addon.poses.sfm_inputs import read_intrinsics, write_pose_priors_csv  # noqa: E402

SCENES = {
    "default": None,
    "known777": ["--family", "known", "--seed", "777"],
    "cw_nmc": ["--trajectory", "cw-nmc"],
    "sentinel6": "cad",
}
CONFIGS = ("flow+K", "flow+K+patch", "flow+K+priors", "flow", "corners+K", "tracks+K", "sift-seq")
DEFAULT_CONFIGS = ("flow+K", "flow+K+priors", "flow", "corners+K", "tracks+K")


def scene_path(name: str, a) -> Path | None:
    if name == "default":
        return ROOT / "assets" / "default_scene"
    path = a.scenes_dir / name
    if (path / "scene.json").is_file():
        return path
    extra = SCENES[name]
    if extra == "cad":
        if a.cad is None or not Path(a.cad).is_file() or a.labels is None or not Path(a.labels).is_file():
            print(f"[{name}] skipped: no CAD model (give --cad Sentinel-6.glb --labels sentinel6_labels.json)")
            return None
        extra = ["--cad", str(a.cad), "--labels", str(a.labels)]
    print(f"[{name}] rendering 84 frames into {path} (minutes) ...", flush=True)
    cmd = [sys.executable, "-m", "satsplat_addon", "synth", "scene", *extra, "--frames", "84", "--width", "320",
           "--height", "240", "--out", str(path)]
    subprocess.run(cmd, check=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    return path


def noisy_priors(truth, out: Path, fraction: float, seed: int) -> Path:
    centres = truth.centers()
    target = np.zeros(3)  # synthetic scenes: the target at the origin
    sigma = fraction * float(np.linalg.norm(centres - target, axis=1).mean())
    rng = np.random.default_rng(seed)
    noisy = centres + rng.normal(0.0, sigma, centres.shape)
    return write_pose_priors_csv(out, [c.name for c in truth.cameras], noisy, sigma)


def options(config: str, scene: Path, priors: Path | None, threads: int) -> SfmOptions:
    if config == "sift-seq":
        return SfmOptions(features="sift", matcher="sequential", threads=threads)
    intr = read_intrinsics(scene / "scene.json") if "+K" in config else None
    features = config.split("+")[0]
    return SfmOptions(features=features, intrinsics=intr, window=8 if features == "flow" else 6,
                      priors=str(priors) if "priors" in config else None, threads=threads,
                      patch_rounds=2 if "patch" in config else 0)


def run_one(scene: Path, config: str, out: Path, priors: Path | None, threads: int) -> dict:
    t0 = time.perf_counter()
    try:
        res = run_sfm(scene / "images", out, options(config, scene, priors, threads), truth=scene)
    except SfmIncomplete as e:
        res = e.result
    except SatSplatError as e:
        return {"config": config, "failed": str(e), "s": time.perf_counter() - t0}
    r = res.report
    row = {"config": config, "reg": r.registered, "n": r.images, "models": r.models, "s": time.perf_counter() - t0,
           "reproj": r.mean_reprojection_error_px, "track": r.track_length_mean, "out": out,
           "mapper": r.settings.get("mapper_used"), "loop_closure": (r.mapping or {}).get("loop_closure")}
    if r.errors is not None:
        row.update(cmed=r.errors.centre_median_pct, cmax=r.errors.centre_max_pct, rmed=r.errors.rotation_median_deg,
                   rmax=r.errors.rotation_max_deg)
    return row


def print_table(name: str, rows: list[dict]) -> None:
    print(f"\n{name}")
    print(f"| configuration | registered | models | time s | reproj px | track | centre median / max % "
          f"| rotation median / max deg |")
    print("|---|---:|---|---:|---:|---:|---|---|")
    for r in rows:
        if "failed" in r:
            print(f"| {r['config']} | 0 | - | {r['s']:.0f} | - | - | failed: {r['failed'][:80]} | - |")
            continue
        print(f"| {r['config']} | {r['reg']} of {r['n']} | {','.join(map(str, r['models']))} | {r['s']:.0f} | "
              f"{r['reproj']:.2f} | {r['track']:.1f} | {r.get('cmed', float('nan')):.2f} / "
              f"{r.get('cmax', float('nan')):.2f} | {r.get('rmed', float('nan')):.2f} / "
              f"{r.get('rmax', float('nan')):.2f} |", flush=True)


def psnr_pair(scene: Path, sfm_out: Path, work: Path, iterations: int) -> dict:
    """3DGS on the SfM poses and on the true poses of the same images, both from the SfM points."""
    from satsplat_addon.poses.sfm_report import umeyama
    from satsplat_addon.train import TrainConfig, train

    got = load_poses(sfm_out)
    truth = load_poses(scene)
    names = {c.name for c in got.cameras}
    # the true poses of the same registered images, in the same (sorted) order
    ref = [c for c in sorted(truth.cameras, key=lambda c: c.name) if c.name in names]
    by_name = {c.name: c for c in ref}
    s, R, t = umeyama(np.array([c.center for c in got.cameras]), np.array([by_name[c.name].center for c in got.cameras]))
    pts = s * got.points_xyz @ R.T + t  # the SfM points in the true frame: the same initial Gaussians
    true_scene = work / "true_subset"
    write_colmap_text(true_scene / "sparse" / "0", ref, pts, got.points_rgb)
    cfg = TrainConfig.from_json({}, iterations=iterations, eval_every=0)
    t0 = time.perf_counter()
    res_sfm = train(sfm_out, work / "sfm.ply", cfg, progress_disable=True)
    t1 = time.perf_counter()
    res_true = train(true_scene, work / "true.ply", cfg, image_dir=scene / "images", progress_disable=True)
    return {"images": len(ref), "initial_points": int(len(pts)), "iterations": iterations,
            "sfm_psnr": res_sfm.final.psnr, "true_psnr": res_true.final.psnr, "sfm_ssim": res_sfm.final.ssim,
            "true_ssim": res_true.final.ssim, "sfm_s": t1 - t0, "true_s": time.perf_counter() - t1}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes-dir", type=Path, default=Path("bench_out/sfm_scenes"))
    ap.add_argument("--cad", type=Path, help="the Sentinel-6 CAD model (.glb); never copied into the repository")
    ap.add_argument("--labels", type=Path, help="its label map (JSON)")
    ap.add_argument("--out", type=Path, default=Path("bench_out/sfm"))
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--configs", nargs="+", default=list(DEFAULT_CONFIGS), choices=CONFIGS)
    ap.add_argument("--prior-noise", type=float, default=0.05, help="prior position noise, fraction of the range")
    ap.add_argument("--psnr", nargs="*", default=["default"], choices=list(SCENES), help="scenes to train 3DGS on")
    ap.add_argument("--iterations", type=int, default=1000, help="3DGS iterations for both trainings")
    ap.add_argument("--json", type=Path, default=None, help="write the rows here (e.g. results/sfm_bench.json)")
    ap.add_argument("--threads", type=int, default=-1)
    a = ap.parse_args(argv)
    print(f"sfm bench: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} (shared machine: times are "
          "indicative)")
    results, psnr = {}, {}
    for name in a.scenes:
        scene = scene_path(name, a)
        if scene is None:
            continue
        work = a.out / name
        work.mkdir(parents=True, exist_ok=True)
        priors = noisy_priors(load_poses(scene), work / "priors.csv", a.prior_noise, seed=0)
        rows = [run_one(scene, c, work / c, priors, a.threads) for c in a.configs]
        print_table(f"{name} ({scene})", rows)
        results[name] = (scene, rows)
        write_json(a.json, results, psnr, a)
    for name in a.psnr or []:
        if name not in results:
            continue
        scene, rows = results[name]
        best = next((r for r in rows if r["config"] == "flow+K" and "failed" not in r), None)
        if best is None:
            print(f"\n[{name}] no flow+K model to train on")
            continue
        p = psnr_pair(scene, best["out"], a.out / name / "train", a.iterations)
        psnr[name] = p
        print(f"\n{name}: 3DGS held-out PSNR after {a.iterations} iterations on the {p['images']} registered images, "
              f"both from the {p['initial_points']} SfM points: SfM poses {p['sfm_psnr']:.2f} dB, true poses "
              f"{p['true_psnr']:.2f} dB (difference {p['true_psnr'] - p['sfm_psnr']:+.2f} dB)", flush=True)
        write_json(a.json, results, psnr, a)
    write_json(a.json, results, psnr, a)
    return 0


def write_json(path: Path | None, results: dict, psnr: dict, a) -> None:
    if path is None:
        return
    import json

    rows = {name: [{k: (str(v) if isinstance(v, Path) else v) for k, v in r.items()} for r in rs]
            for name, (_, rs) in results.items()}
    data = {"generator": "bench/sfm_bench.py", "cpus": os.cpu_count(), "prior_noise": a.prior_noise,
            "scenes": {name: str(scene) for name, (scene, _) in results.items()}, "rows": rows, "psnr": psnr}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
