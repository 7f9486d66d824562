"""``satsplat rig``: poses -> attention centre -> novel-camera rig (COLMAP text + transforms.json + plot)."""

from __future__ import annotations

from pathlib import Path

from .options import integer, number, positive, seed

#: Novel cameras per real camera at most (the paper uses up to 64; m = 1000 already makes
#: 84k cameras, 0.7 GB and 15 s for the 84-frame scene).
M_MAX = 1024
#: Cameras in one rig at most (real cameras x m).
RIG_CAMERAS_MAX = 200_000


def register(sub) -> None:
    from ..rig.rigs import METHODS, RADIUS_UNITS

    p = sub.add_parser("rig", help="build a novel-camera rig around each real camera",
                       description="Poses -> attention centre -> m novel cameras around each real camera. "
                                   "Writes OUT/sparse/0 (COLMAP text), OUT/transforms.json, OUT/rig.json, OUT/rig.png.")
    p.add_argument("--poses", required=True, help="scene folder, COLMAP model folder, transforms.json or cameras.json")
    p.add_argument("--method", default="spherical-fibonacci", choices=METHODS)
    p.add_argument("--radius", type=positive, default=0.1, help="rig radius (see --radius-unit)")
    p.add_argument("--radius-unit", default="distance", choices=RADIUS_UNITS,
                   help="world: world units; distance: fraction of the mean camera distance to the attention centre")
    p.add_argument("--m", type=integer(1, M_MAX, "cameras"), default=8, help="novel cameras per real camera")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--standoff", type=number(0.0, 1.0, open_hi=True), default=0.5,
                   help="spherical rigs keep novel cameras at least this fraction of their real camera's range "
                        "from the attention centre (default 0.5)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import SatSplatError
    from ..io.outputs import check_output_dir
    from ..poses import load_poses
    from ..rig import attention_centre, build_rig, write_rig
    from ..rig.export import RIG_JSON
    from ..rig.rigs import world_radius

    out = check_output_dir(args.out, "rig folder", marker=RIG_JSON)
    poses = load_poses(args.poses)
    cams = poses.cameras
    if len(cams) * args.m > RIG_CAMERAS_MAX:
        raise SatSplatError(f"--m {args.m} makes {len(cams) * args.m} cameras for {len(cams)} real cameras; "
                            f"at most {RIG_CAMERAS_MAX} are allowed", poses.source)
    try:
        ac = attention_centre(poses.centers(), poses.forwards(), names=[c.name for c in cams])
    except SatSplatError as e:
        raise SatSplatError(str(e), poses.source) if e.path is None else e from None
    radius = world_radius(args.radius, args.radius_unit, cams, ac.point)
    rig = build_rig(cams, ac.point, args.method, radius, args.m, args.seed, standoff=args.standoff)

    def plot(folder: Path) -> None:
        from ..rig.plot import plot_rig

        plot_rig(folder / "rig.png", cams, rig, title=f"{args.method}, r={radius:.3g}, m={args.m}")

    write_rig(out, rig, cams, extra={"poses": str(poses.source), "radius_input": args.radius,
                                     "radius_unit": args.radius_unit, "standoff": args.standoff},
              also=None if args.no_plot else plot)
    print(f"{len(cams)} real cameras from {poses.source}")
    print(f"attention centre {ac.point.round(4).tolist()} (conditioning {ac.rcond:.3f}, "
          f"mean line distance {ac.residuals.mean():.4g})")
    print(f"{args.method} rig: {len(rig.cameras)} cameras (m={args.m}, radius {radius:.4g} world units) -> {out}")
    if not args.no_plot:
        print(f"plot -> {out / 'rig.png'}")
    return 0
