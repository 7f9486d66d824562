"""``satsplat experiment``: the paper's Table on our satellites (quick for CI, reduced and full for the record)."""

from __future__ import annotations

from pathlib import Path

from ..errors import SatSplatError
from .options import integer, fraction, positive, seed


def register(sub) -> None:
    from ..pipeline.experiment import SATELLITES, SETTINGS
    from ..pipeline.table import SEARCHES
    from .run import DEFAULT_DETECTOR

    p = sub.add_parser("experiment", help="reproduce the paper's Table (rig methods x radii, known/unknown satellites)",
                       description="Rows: the four rig methods x radii (fractions of the mean camera distance to the "
                                   "attention centre) with SatSplatYOLO and WBF tuned on validation frames, the real "
                                   "frames alone and TTA; columns: P, R, mAP@0.5, mAP@0.5:0.95 on test frames per "
                                   "satellite. Missing scenes and 3DGS models are built. Resumable.")
    p.add_argument("--setting", choices=sorted(SETTINGS), default="quick",
                   help="quick: 12 frames x 4 renders, one satellite; reduced: every frame x 8 renders; "
                        "full: every frame x 64 renders at radii 0.1, 0.5 and 1.0 (all satellites)")
    p.add_argument("--satellites", nargs="+", choices=list(SATELLITES), help="override the setting's satellites")
    p.add_argument("--radii", nargs="+", type=positive, default=None, help="override the setting's rig radii")
    p.add_argument("--rigs-from", metavar="EXPERIMENT_JSON", default=None,
                   help="instead of every rig method x radius, each satellite's --top best rigs on validation in "
                        "this earlier experiment (e.g. the full setting for the reduced setting's best three)")
    p.add_argument("--top", type=integer(1, 1000, "rigs"), default=3, help="how many rigs --rigs-from takes (default 3)")
    p.add_argument("--scenes", default="out/experiment/scenes",
                   help="where the satellites' scenes live or are built (the unknown one defaults to the embedded scene)")
    p.add_argument("--detector", default=str(DEFAULT_DETECTOR))
    p.add_argument("--conf", type=fraction, default=0.001, help="detector threshold on the real frames")
    p.add_argument("--render-conf", type=fraction, default=0.25, help="detector threshold on the renders")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--depth", action="store_true",
                   help="render the rigs with depth too: SatSplatYOLO's search then also chooses its registration, "
                        "the 2D offset or through depth (larger render folders)")
    p.add_argument("--search", choices=SEARCHES, default="grid",
                   help="grid: SatSplatYOLO's four thresholds (and the registration with --depth); staged: then every "
                        "other option (linkage, real-seeded groups, fusion confidence, ...), one at a time")
    p.add_argument("--out", default=None, help="output folder (default out/experiment/<setting>)")
    p.add_argument("--executor", default="inprocess", choices=("inprocess", "ray"),
                   help="ray: render the rigs in blocks of cameras as Ray tasks (pip install 'satsplat[cluster]'); "
                        "a local Ray instance unless --ray-address")
    p.add_argument("--ray-address", default=None, help="join this Ray cluster (host:port, or auto)")
    p.add_argument("--workers", type=integer(1, 4096, "CPUs"), default=None, help="CPUs of the local Ray instance (default: all)")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from ..io.outputs import check_output_dir
    from ..pipeline.experiment import SETTINGS, run_experiment, table_markdown

    check_output_dir(args.scenes, "--scenes folder")
    setting = SETTINGS[args.setting]
    if args.satellites:
        setting = replace(setting, satellites=tuple(args.satellites))
    if args.radii:
        if any(r <= 0 for r in args.radii):
            raise SatSplatError(f"--radii must be positive, got {args.radii}")
        setting = replace(setting, radii=tuple(args.radii))
    setting = replace(setting, depth=setting.depth or args.depth, search=args.search)
    if args.rigs_from:
        from ..pipeline.experiment import best_rigs

        if args.radii:
            raise SatSplatError("--radii and --rigs-from both choose the rigs: give one of them")
        setting = replace(setting, chosen_rigs=best_rigs(args.rigs_from, args.top))
    out = check_output_dir(args.out or f"out/experiment/{setting.name}", "experiment folder")
    executor = None
    if args.executor != "inprocess" or args.ray_address:
        from ..render.executors import make_executor

        executor = make_executor("ray", args.ray_address, args.workers)
    try:
        result = run_experiment(setting, out, args.detector, args.scenes, seed=args.seed, conf=args.conf,
                                render_conf=args.render_conf, executor=executor)
    finally:
        if executor is not None:
            executor.close()
    print(table_markdown(result))
    print(f"table -> {out / 'table.md'}")
    return 0
