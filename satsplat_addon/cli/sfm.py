"""``satsplat sfm``: images only -> camera poses + sparse points (pycolmap) in the scene layout."""

from __future__ import annotations

from .options import integer, number, positive, seed


def register(sub) -> None:
    from ..poses.sfm import FEATURES, MAPPERS, MATCHERS, SfmOptions

    d = SfmOptions()
    p = sub.add_parser("sfm", help="estimate camera poses from images alone (pycolmap SfM, CPU)",
                       description="Tracks along the ordered orbit (corners joined by direct optical flow; or "
                                   "corners, KLT tracks, SIFT), then the orbit mapper (PnP growth along the orbit, "
                                   "loop closure, bundle adjustment; when the intrinsics are known) or pycolmap's "
                                   "mappers. Writes OUT/images, OUT/sparse/0 (COLMAP text), "
                                   "OUT/transforms.json and OUT/sfm_report.json (registration, reprojection error, "
                                   "track lengths, and pose errors when the true poses are known), ready for "
                                   "`satsplat train --scene OUT`. One to two minutes for 84 images at 320x240. Exits 2, "
                                   "after writing the largest model, when images stay unregistered.")
    p.add_argument("--images", required=True, help="folder of images (an orbit, in order of capture)")
    p.add_argument("--out", required=True, help="output scene folder")
    g = p.add_argument_group("camera")
    g.add_argument("--intrinsics", metavar="FILE",
                   help="known intrinsics: a scene.json, transforms.json, COLMAP model or JSON {fx,fy,cx,cy,width,"
                        "height}; held fixed (recommended whenever the camera is known)")
    g.add_argument("--camera-params", metavar="FX,FY,CX,CY", help="known intrinsics in pixels, held fixed")
    g.add_argument("--focal", type=positive, help="known focal length in pixels (principal point at the centre)")
    g.add_argument("--refine-intrinsics", action="store_true", help="refine given intrinsics in bundle adjustment")
    g.add_argument("--camera-model", default=d.camera_model,
                   help="COLMAP camera model shared by all images when the intrinsics are unknown (the renderer "
                        "ignores distortion)")
    g = p.add_argument_group("features and matching")
    g.add_argument("--features", default=d.features, choices=FEATURES,
                   help="flow (default): corners flowed directly to --window neighbours on each side, joined into "
                        "long tracks; corners: corners joined by flow where detected in both frames; tracks: KLT "
                        "tracks through the ordered frames; sift")
    g.add_argument("--matcher", default=None, choices=MATCHERS,
                   help="orbit: each frame with the next --window frames, wrapping around (default); sequential or "
                        "exhaustive: COLMAP's (SIFT only)")
    g.add_argument("--window", type=integer(1, 1000, "frames"), default=d.window, help="orbit pairs: neighbours matched per image (flow: on each side)")
    g.add_argument("--track-length", type=integer(0, 100_000, "frames"), default=d.track_length,
                   help="tracks: cut a track after this many frames (0: never; long tracks of sliding points bend "
                        "the model)")
    g.add_argument("--open", action="store_true", help="the orbit does not close: no wrap-around pairs")
    g.add_argument("--overlap", type=integer(1, 10_000, "neighbours"), default=d.overlap, help="sequential matching: neighbours per image")
    g.add_argument("--upscale", type=number(1.0, 4.0), default=d.upscale, help="find features on copies enlarged this much")
    g.add_argument("--gamma", type=number(0.1, 3.0), default=d.gamma, help="brighten the copies used for features (1: off)")
    g.add_argument("--background", type=integer(-1, 255, "levels"), default=d.background,
                   help="mask pixels darker than this (0-255) on every channel as empty space (-1: no mask)")
    g.add_argument("--max-features", type=integer(1, 1_000_000, "features"), default=d.max_features, help="corners / SIFT features per image")
    g.add_argument("--peak-threshold", type=positive, default=d.peak_threshold,
                   help="SIFT peak threshold (lower finds more features in dark images; COLMAP: 0.0067)")
    g = p.add_argument_group("mapping")
    g.add_argument("--mapper", default=d.mapper, choices=MAPPERS,
                   help="auto (default): orbit when the intrinsics are known and --features flow, else incremental; "
                        "orbit: this project's mapper for an ordered orbit (fixed intrinsics, loop closure); "
                        "incremental / global: pycolmap's")
    g.add_argument("--pixel-error", type=positive, default=d.pixel_error,
                   help="pycolmap mappers: reprojection error (px at the input size) for triangulation and "
                        "filtering (the orbit mapper: 2 px while growing, 1 px at the end)")
    g.add_argument("--min-inliers", type=integer(3, 100_000, "inliers"), default=d.min_inliers,
                   help="2D-3D inliers to register an image (default: 10 orbit mapper, 15 incremental)")
    g.add_argument("--path-smoothing", type=number(0.0, 100.0), default=d.path_smoothing, metavar="S",
                   help="orbit mapper: hold the camera path smooth in every bundle adjustment, with this strength "
                        "(default 1; 0: off). It assumes frames taken at a steady rate along a smooth trajectory; "
                        "turn it off for images taken at irregular intervals (see docs/sfm.md)")
    g.add_argument("--patch-rounds", type=integer(0, 10, "rounds"), default=d.patch_rounds,
                   help="orbit mapper: re-locate every observation against one reference observation of its track "
                        "(a patch warped by the model's homography) and refine again, this many times (default 0: "
                        "off; mixed results, see docs/sfm.md)")
    g.add_argument("--patch-reference", default=d.patch_reference, choices=("central", "contrast"),
                   help="--patch-rounds: match against the track's middle observation along the orbit (default) "
                        "or its highest-contrast one")
    g.add_argument("--refine-photometric", type=integer(0, 1_000_000, "steps"), default=d.refine_photometric,
                   metavar="STEPS",
                   help="then refine the poses through a 3DGS model of the images: STEPS training steps (the first "
                        "third Gaussian-only) with one rigid correction per camera (0: off, the default; minutes "
                        "on a CPU, see docs/sfm.md)")
    g.add_argument("--photometric-rate", type=number(0.0, 0.1, open_lo=True), default=d.photometric_rate,
                   metavar="RATE",
                   help="--refine-photometric: the pose corrections' Adam rate per step (radians; fraction of the "
                        "scene extent), the most a camera moves per view, reached after a ramp from 0 (default "
                        "1e-2; see docs/sfm.md)")
    g.add_argument("--photometric-silhouette", type=number(0.0, 100.0), default=d.photometric_silhouette,
                   metavar="W",
                   help="--refine-photometric: weight of the silhouettes (alpha over black space and 1 - alpha "
                        "inside the satellite; default 1; plain training uses 0.1 and 0)")
    g.add_argument("--photometric-rounds", type=integer(1, 20, "rounds"), default=d.photometric_rounds,
                   metavar="N", help="--refine-photometric: run it N times, each with a new model from the last "
                                     "poses (default 1; 2 for a bent orbit: each round takes minutes)")
    g.add_argument("--photometric-modes", type=integer(0, 20, "modes"), default=d.photometric_modes,
                   metavar="K", help="--refine-photometric: also correct the cameras together by K smooth modes "
                                     "along the orbit (harmonics of the image order; default 0: none; on two bent "
                                     "orbits 3 lowered the errors of one round, mixed over two, and it costs a "
                                     "close orbit accuracy: see docs/sfm.md)")
    g.add_argument("--photometric-smooth", type=number(0.0, 50.0), default=d.photometric_smooth,
                   metavar="FRAMES", help="--refine-photometric: after each round, smooth the cameras' corrections "
                                          "along the orbit (a Gaussian of this many frames), and during it each "
                                          "pass's changes over twice as many; 0: off; default 2 after the orbit "
                                          "mapper's smooth path, else 0: see docs/sfm.md")
    g.add_argument("--priors", metavar="FILE",
                   help="pose priors: CSV name,x,y,z,sigma or JSON (positions in metres, e.g. a nominal trajectory)")
    g = p.add_argument_group("output")
    g.add_argument("--truth", help="true poses to compare against (default: a scene.json scene beside --images)")
    g.add_argument("--no-truth", action="store_true", help="do not look for true poses beside the images")
    g.add_argument("--allow-partial", action="store_true", help="exit 0 even when some images stay unregistered")
    p.add_argument("--threads", type=integer(-1, 1024, "threads"), default=-1, help="threads (-1: all)")
    p.add_argument("--seed", type=seed, default=0)
    p.set_defaults(func=run)


def options_from_args(args):
    from ..errors import SatSplatError
    from ..poses.sfm import SfmOptions
    from ..poses.sfm_inputs import focal_intrinsics, parse_camera_params, read_intrinsics

    given = [k for k in ("intrinsics", "camera_params", "focal") if getattr(args, k) is not None]
    if len(given) > 1:
        raise SatSplatError(f"give one of --intrinsics, --camera-params, --focal (got {', '.join(given)})")
    intr = None
    if args.intrinsics is not None:
        intr = read_intrinsics(args.intrinsics)
    elif args.camera_params is not None:
        intr = parse_camera_params(args.camera_params)
    elif args.focal is not None:
        intr = focal_intrinsics(args.focal, args.images)
    matcher = args.matcher or "orbit"
    return SfmOptions(features=args.features, matcher=matcher, window=args.window, track_length=args.track_length,
                      closed=not args.open,
                      camera_model=args.camera_model, intrinsics=intr,
                      refine_intrinsics=True if args.refine_intrinsics else None, upscale=args.upscale,
                      gamma=args.gamma, background=args.background, max_features=args.max_features,
                      peak_threshold=args.peak_threshold, overlap=args.overlap, pixel_error=args.pixel_error,
                      mapper=args.mapper, min_inliers=args.min_inliers, priors=args.priors, threads=args.threads,
                      seed=args.seed, path_smoothing=args.path_smoothing, patch_rounds=args.patch_rounds,
                      patch_reference=args.patch_reference,
                      refine_photometric=args.refine_photometric, photometric_rate=args.photometric_rate,
                      photometric_silhouette=args.photometric_silhouette,
                      photometric_rounds=args.photometric_rounds, photometric_modes=args.photometric_modes,
                      photometric_smooth=args.photometric_smooth)


def run(args) -> int:
    from ..poses.sfm import SfmIncomplete, run_sfm
    from ..poses.sfm_report import find_truth

    from ..errors import SatSplatError
    from ..io.outputs import check_output_dir
    from ..io.progress import cli_progress

    if args.threads == 0:
        raise SatSplatError("--threads must be -1 (all cores) or a number of threads, got 0")
    check_output_dir(args.out, "scene folder")
    opts = options_from_args(args)
    truth = args.truth
    if truth is None and not args.no_truth:
        truth = find_truth(args.images)
    try:
        r = run_sfm(args.images, args.out, opts, truth=truth, allow_partial=args.allow_partial,
                    progress=cli_progress("sfm"))
    except SfmIncomplete as e:
        print(e.result.report.summary())
        raise
    print(r.report.summary())
    print(f"-> {r.out} (report: {r.out / 'sfm_report.json'})")
    if r.unregistered:
        print(f"not registered: {', '.join(r.unregistered[:10])}{' ...' if len(r.unregistered) > 10 else ''}")
    return 0
