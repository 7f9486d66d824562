"""Photometric pose refinement (``poses.sfm_photometric``) of SfM outputs, against the true poses.

    python bench/sfm_photometric_bench.py --sfm SFM_OUT --truth SCENE [--iterations 3000] [--warmup 1000]
        [--rotation-lr 1e-2] [--translation-lr 1e-2] [--rate-ramp 0.25] [--silhouette-weight 1|none] [--rounds 1]
        [--smooth-frames 2] [--pass-smooth-frames 4] [--train key=value ...]
        [--out REFINED] [--json FILE]

The defaults are ``PhotometricOptions``', with ``--smooth-frames`` and ``--pass-smooth-frames`` at
``satsplat sfm``'s settings after the orbit mapper's smooth path (together: those of ``satsplat sfm
--refine-photometric``).
``SFM_OUT`` is a ``satsplat sfm`` output (``sparse/0`` and ``images/``), ``SCENE`` a scene with true
poses (e.g. assets/default_scene). Prints the centre (% of the true centres' spread) and rotation
errors after a similarity alignment before and after, and the wall time; ``--out`` writes the
refined poses as a scene (COLMAP text, the SfM points), ``--json`` the numbers. The machine may be
shared: times are indicative.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from satsplat_addon.poses import load_poses, write_colmap_text  # noqa: E402
from satsplat_addon.poses.sfm_photometric import (PASS_SMOOTH_FACTOR, SMOOTH_AFTER_PATH_PRIOR,  # noqa: E402
                                                  PhotometricOptions, refine_poses)
from satsplat_addon.poses.sfm_report import compare_to_truth  # noqa: E402
from satsplat_addon.poses.types import PoseSet  # noqa: E402


def _value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def line(e) -> str:
    return (f"centre {e.centre_median_pct:.3f} / {e.centre_max_pct:.3f} %, rotation {e.rotation_median_deg:.3f} / "
            f"{e.rotation_max_deg:.3f} deg")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sfm", type=Path, required=True)
    ap.add_argument("--truth", type=Path, required=True)
    ap.add_argument("--iterations", type=int, default=3000)
    ap.add_argument("--warmup", type=int, default=1000)
    d = PhotometricOptions()
    ap.add_argument("--rotation-lr", type=float, default=d.rotation_lr)
    ap.add_argument("--translation-lr", type=float, default=d.translation_lr)
    ap.add_argument("--lr-final-mult", type=float, default=d.lr_final_mult)
    ap.add_argument("--rate-ramp", type=float, default=d.rate_ramp,
                    help="the pose rates rise from 0 over this fraction of the pose steps")
    ap.add_argument("--silhouette-weight", type=lambda v: None if v.lower() == "none" else float(v),
                    default=d.silhouette_weight,
                    help="the trainer's void and cover alpha weights during the refinement (none: its own, 0.1 and 0)")
    ap.add_argument("--rounds", type=int, default=d.rounds, help="rounds, each a new model from the last poses")
    ap.add_argument("--orbit-modes", type=int, default=d.orbit_modes,
                    help="smooth corrections shared along the orbit: harmonics of the image order (0: none)")
    ap.add_argument("--mode-rate", type=float, default=d.mode_rate,
                    help="the orbit modes' rates as a fraction of the per-camera rates")
    ap.add_argument("--smooth-frames", type=float, default=SMOOTH_AFTER_PATH_PRIOR,
                    help="after each round, the corrections smoothed along the orbit (Gaussian sigma, frames; 0: off; "
                         "default: satsplat sfm's after the orbit mapper's smooth path)")
    ap.add_argument("--pass-smooth-frames", type=float, default=None,
                    help="during a round, each pass's changes of the corrections smoothed along the orbit (Gaussian "
                         "sigma, frames; 0: off; default: satsplat sfm's, PASS_SMOOTH_FACTOR x --smooth-frames)")
    ap.add_argument("--keep-mean", action="store_true", help="do not remove the mean correction (gauge free)")
    ap.add_argument("--train", nargs="*", default=[], help="TrainConfig overrides key=value")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--monitor-every", type=int, default=250, help="print the errors every N steps")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    got = load_poses(a.sfm)
    truth = load_poses(a.truth)
    before = compare_to_truth(got, truth)
    print(f"before: {line(before)}", flush=True)
    train = dict(kv.split("=", 1) for kv in a.train)
    opts = PhotometricOptions(iterations=a.iterations, warmup=a.warmup, rotation_lr=a.rotation_lr,
                              translation_lr=a.translation_lr, lr_final_mult=a.lr_final_mult, rate_ramp=a.rate_ramp,
                              silhouette_weight=a.silhouette_weight, rounds=a.rounds,
                              orbit_modes=a.orbit_modes, mode_rate=a.mode_rate, smooth_frames=a.smooth_frames,
                              pass_smooth_frames=(PASS_SMOOTH_FACTOR * a.smooth_frames if a.pass_smooth_frames is None
                                                  else a.pass_smooth_frames),
                              remove_mean=not a.keep_mean, seed=a.seed, threads=a.threads,
                              train={k: _value(v) for k, v in train.items()})
    t0 = time.perf_counter()
    trace = []

    def monitor(step, cams):
        e = compare_to_truth(PoseSet(cams, got.source), truth)
        trace.append([step, e.centre_median_pct, e.centre_max_pct, e.rotation_median_deg, e.rotation_max_deg])
        print(f"  step {step}: {line(e)} ({time.perf_counter() - t0:.0f} s)", flush=True)

    res = refine_poses(got, options=opts, monitor=monitor, monitor_every=a.monitor_every)
    wall = time.perf_counter() - t0
    refined = PoseSet(res.cameras, got.source, got.image_dir, got.points_xyz, got.points_rgb)
    after = compare_to_truth(refined, truth)
    print(f"after:  {line(after)}  ({wall:.0f} s, {res.log['gaussians']} Gaussians, corrections median "
          f"{res.log['correction_deg_median']:.3f} deg / shift {res.log['shift_median']:.4f})", flush=True)
    print("loss:", res.log["losses"][-1])
    if a.out is not None:
        write_colmap_text(a.out / "sparse" / "0", res.cameras, got.points_xyz, got.points_rgb)
    if a.json is not None:
        keys = ("centre_median_pct", "centre_max_pct", "rotation_median_deg", "rotation_max_deg")
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"sfm": str(a.sfm), "truth": str(a.truth), "seconds": wall,
                                      "before": {k: getattr(before, k) for k in keys},
                                      "after": {k: getattr(after, k) for k in keys},
                                      "trace": trace, "per_image_after": after.per_image, "log": res.log}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
