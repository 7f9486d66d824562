"""``satsplat sfm``: images only -> camera poses + sparse points (pycolmap) in the scene layout."""

from __future__ import annotations

from .options import integer, positive, seed


def register(sub) -> None:
    from ..poses.sfm import MATCHERS

    p = sub.add_parser("sfm", help="estimate camera poses from images alone (pycolmap SfM, CPU)",
                       description="SIFT features, sequential or exhaustive matching and incremental mapping with "
                                   "pycolmap. Writes OUT/images, OUT/sparse/0 (COLMAP text) and OUT/transforms.json, "
                                   "ready for `satsplat train --scene OUT`. Minutes for ~80 images.")
    p.add_argument("--images", required=True, help="folder of images (an orbit, in order)")
    p.add_argument("--out", required=True, help="output scene folder")
    p.add_argument("--matcher", default="sequential", choices=MATCHERS,
                   help="sequential (ordered frames, ~4x faster) or exhaustive")
    p.add_argument("--camera-model", default="PINHOLE",
                   help="COLMAP camera model shared by all images (the renderer ignores distortion)")
    p.add_argument("--overlap", type=integer(1, 10_000, "neighbours"), default=12, help="sequential matching: neighbours matched per image")
    p.add_argument("--max-features", type=integer(1, 1_000_000, "features"), default=8192, help="SIFT features per image")
    p.add_argument("--peak-threshold", type=positive, default=0.002,
                   help="SIFT peak threshold (lower finds more features in dark images; COLMAP: 0.0067)")
    p.add_argument("--threads", type=integer(-1, 1024, "threads"), default=-1, help="threads (-1: all)")
    p.add_argument("--seed", type=seed, default=0)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import SatSplatError
    from ..io.outputs import check_output_dir
    from ..poses.sfm import run_sfm

    if args.threads == 0:
        raise SatSplatError("--threads must be -1 (all cores) or a number of threads, got 0")
    check_output_dir(args.out, "scene folder")
    r = run_sfm(args.images, args.out, matcher=args.matcher, camera_model=args.camera_model, overlap=args.overlap,
                max_features=args.max_features, peak_threshold=args.peak_threshold, threads=args.threads, seed=args.seed)
    print(f"registered {r.registered} of {r.images} images, {r.points} 3D points -> {r.out}")
    if r.unregistered:
        print(f"not registered: {', '.join(r.unregistered[:10])}{' ...' if len(r.unregistered) > 10 else ''}")
    return 0
