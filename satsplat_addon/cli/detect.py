"""``satsplat detect``: run a YOLO ONNX model on a folder of images (JSON, YOLO txt, drawn images)."""

from __future__ import annotations

from ..detect.detector import DEFAULT_BATCH, DEFAULT_CONF, DEFAULT_IOU, DEFAULT_MAX_DET
from .options import fraction, integer


def register(sub) -> None:
    p = sub.add_parser("detect", help="detect satellite parts in a folder of images with a YOLO ONNX model",
                       description="Writes OUT/detections/<image>.json, OUT/labels/<image>.txt (YOLO with a score "
                                   "column) and OUT/drawn/<image>.png; images already done with the same model, "
                                   "image and settings are skipped.")
    p.add_argument("--model", required=True, help="YOLO ONNX file (ultralytics, classic YOLOv5, or exported with NMS)")
    p.add_argument("--images", required=True, help="folder of images")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--conf", type=fraction, default=DEFAULT_CONF, help=f"confidence threshold (default {DEFAULT_CONF})")
    p.add_argument("--iou", type=fraction, default=DEFAULT_IOU, help=f"NMS IoU threshold (default {DEFAULT_IOU})")
    p.add_argument("--max-det", type=integer(1, 30000, "detections"), default=DEFAULT_MAX_DET, help=f"detections per image (default {DEFAULT_MAX_DET})")
    p.add_argument("--batch", type=integer(1, 4096, "images"), default=DEFAULT_BATCH, help=f"images per inference call (default {DEFAULT_BATCH})")
    p.add_argument("--imgsz", type=integer(32, 8192, "pixels"), nargs="+", metavar="N",
                   help="network input size H [W] for models with a dynamic input (default: the model's metadata)")
    p.add_argument("--agnostic-nms", action="store_true", help="NMS across classes")
    p.add_argument("--no-draw", action="store_true", help="do not write images with boxes drawn")
    p.add_argument("--threads", type=integer(0, 1024, "threads"), default=None, help="onnxruntime intra-op threads (default: all cores)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..detect.detector import Detector
    from ..detect.folder import detect_folder, list_images
    from ..errors import SatSplatError
    from ..io.outputs import check_output_dir

    check_output_dir(args.out, "detection folder")
    if args.imgsz and len(args.imgsz) > 2:
        raise SatSplatError(f"--imgsz takes H or H W (pixels), got {len(args.imgsz)} numbers")
    list_images(args.images)
    imgsz = None if not args.imgsz else (args.imgsz[0], args.imgsz[-1])
    det = Detector(args.model, conf=args.conf, iou=args.iou, max_det=args.max_det, imgsz=imgsz,
                   agnostic=args.agnostic_nms, threads=args.threads)
    res = detect_folder(det, args.images, args.out, batch=args.batch, draw=not args.no_draw)
    print(f"satsplat detect: {res.images} images, {res.detected} detected, {res.skipped} up to date "
          f"(model {det.path.name}: {det.layout.kind} layout, input {det.input_hw[0]}x{det.input_hw[1]}, "
          f"classes {', '.join(det.names)}) -> {res.out_dir}")
    if res.removed:
        print(f"removed the outputs of {res.removed} images no longer in {args.images}")
    return 0
