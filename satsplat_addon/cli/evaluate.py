"""``satsplat evaluate``: precision, recall, mAP@0.5 and mAP@0.5:0.95 of predictions against ground truth."""

from __future__ import annotations

from .options import integer


def register(sub) -> None:
    p = sub.add_parser(
        "evaluate", help="score detections against ground truth (P, R, mAP@0.5, mAP@0.5:0.95)",
        description="PRED: a `satsplat detect` output folder, a folder of detect records or YOLO txt with scores, "
                    "or a COCO results json. GT: a folder of YOLO txt, or a COCO json. YOLO boxes take image sizes "
                    "from the other side, from --images, or (both YOLO) need none.")
    p.add_argument("--pred", required=True, help="predictions (folder or COCO results json)")
    p.add_argument("--gt", required=True, help="ground truth (folder of YOLO txt or COCO json)")
    p.add_argument("--images", default=None, help="folder of the images (for YOLO boxes whose image size is unknown)")
    p.add_argument("--max-dets", type=integer(1, 100_000, "detections"), default=100, help="detections per image and class (COCO: 100)")
    p.add_argument("--json", default=None, help="also write the metrics as JSON here")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..evaluate.load import load_pairs
    from ..evaluate.metrics import evaluate_detections
    from ..io.atomic import write_json
    from ..io.outputs import check_output_file

    if args.json:
        check_output_file(args.json, "--json file")
    preds, gts, names = load_pairs(args.pred, args.gt, args.images)
    result = evaluate_detections(preds, gts, names, max_dets=args.max_dets)
    print(result.table())
    if args.json:
        out = result.to_json()
        out.update({"pred": str(args.pred), "gt": str(args.gt)})
        write_json(args.json, out)
    return 0
