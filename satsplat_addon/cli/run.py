"""``satsplat run``: the whole SatSplatYOLO pipeline on one scene, with a report."""

from __future__ import annotations

from pathlib import Path

from ..assets import DEFAULT_DETECTOR
from ..torch_env import resolve_device
from .options import count, fraction, integer, positive, seed
from .rig import M_MAX


def add_run_arguments(p, scene_default=None) -> None:
    """The options of a run; their defaults are the core's (RigConfig, the detector's thresholds, the report)."""
    from ..detect.detector import DEFAULT_CONF, DEFAULT_IOU, EVAL_CONF
    from ..pipeline.report import REPORT_FRAMES
    from ..pipeline.run import ALL_METHODS, KNOWN_METHODS
    from ..pipeline.stages import RigConfig
    from ..rig.rigs import METHODS

    rig = RigConfig()

    p.add_argument("--scene", required=scene_default is None, default=scene_default,
                   help="scene folder (images/, sparse/0 or transforms.json, annotations.json, gaussians.ply)")
    p.add_argument("--model", help="3DGS model (default: SCENE/gaussians.ply)")
    p.add_argument("--detector", default=str(DEFAULT_DETECTOR), help="YOLO ONNX model (default: the shipped one)")
    p.add_argument("--rig", nargs="+", default=[rig.method], choices=METHODS, help="rig method(s)")
    p.add_argument("--radius", nargs="+", type=positive, default=[rig.radius],
                   help="rig radius/radii as a fraction of the mean camera distance to the attention centre")
    p.add_argument("--m", type=integer(1, M_MAX, "cameras"), default=rig.m, help="novel cameras per real camera")
    p.add_argument("--seed", type=seed, default=rig.seed)
    p.add_argument("--frames", type=count, help="use this many evenly spaced frames (default: all)")
    p.add_argument("--methods", nargs="+", default=list(ALL_METHODS), choices=KNOWN_METHODS,
                   help="ensemble methods to run and compare (partmap: the whole orbit's detections lifted into "
                        "the 3DGS model, alone and fused with each frame's; not run unless named)")
    p.add_argument("--params", help="JSON file of ensemble parameters (e.g. tuned by `satsplat experiment`)")
    p.add_argument("--conf", type=fraction, default=EVAL_CONF,
                   help="detector confidence threshold on the real frames (default %(default)s, as for evaluation)")
    p.add_argument("--render-conf", type=fraction, default=DEFAULT_CONF,
                   help="detector confidence threshold on the renders, the ensemble's evidence (default %(default)s)")
    p.add_argument("--iou", type=fraction, default=DEFAULT_IOU, help="detector NMS IoU threshold (default %(default)s)")
    p.add_argument("--device", choices=["cpu", "cuda", "auto"], default="auto", help="renderer device")
    p.add_argument("--report-frames", type=integer(0, 10_000, "frames"), default=REPORT_FRAMES,
                   help="frames drawn in the report")


def register(sub) -> None:
    p = sub.add_parser("run", help="the whole pipeline on a scene: rig, renders, detections, ensembles, report",
                       description="poses -> attention centre -> rig(s) -> 3DGS renders -> detections -> "
                                   "ensembles -> evaluation against the scene's ground truth -> report (OUT/report).")
    add_run_arguments(p)
    p.add_argument("--out", required=True)
    p.set_defaults(func=run)


def settings_from_args(args):
    from ..pipeline import RigConfig, RunSettings
    from ..pipeline.params_io import read_params_file

    rigs = tuple(RigConfig(m_, r, args.m, args.seed) for m_ in args.rig for r in args.radius)
    params = read_params_file(args.params) if args.params else {}
    return RunSettings(rigs=rigs, methods=tuple(args.methods), frames=args.frames, device=resolve_device(args.device),
                       **params)


def run(args) -> int:
    from ..detect import Detector
    from ..io.outputs import check_output_dir
    from ..pipeline import load_scene, run_scene
    from ..pipeline.report import metrics_table, write_report

    check_output_dir(args.out, "run folder")
    scene = load_scene(args.scene, args.model)
    detector = Detector(args.detector, conf=args.conf, iou=args.iou)
    render_detector = Detector(args.detector, conf=args.render_conf, iou=args.iou)
    out = Path(args.out)
    result = run_scene(scene, detector, settings_from_args(args), out, render_detector=render_detector)
    report = write_report(result, out / "report", args.report_frames)
    if result.metrics:
        print(metrics_table(result))
    print(f"report -> {report}")
    return 0
