"""``satsplat train-detector``: train a YOLO detector offline with ultralytics (``train`` extra), export ONNX.

Every option's default is ``detect.train.TrainSettings``'s.
"""

from __future__ import annotations

from dataclasses import fields

from .options import count, integer, number, positive, seed


def register(sub) -> None:
    from ..detect.train import TrainSettings

    d = {f.name: f.default for f in fields(TrainSettings)}
    p = sub.add_parser(
        "train-detector", help="train a YOLO detector from an architecture yaml (needs `make train-env`)",
        description="Offline ultralytics training from a model yaml (no pretrained weights), then ONNX export with "
                    "the class names, our evaluation of the ONNX on the val split, and a model card "
                    "(OUT/detector.onnx, OUT/model_card.json, OUT/MODEL_CARD.md). The dataset is checked first: "
                    "images and labels in step, no test-only family or CAD target among the training images.")
    p.add_argument("--data", required=True, help="ultralytics data yaml (path, train, val, names)")
    p.add_argument("--model", default=d["model"], help="architecture yaml, e.g. yolov8n.yaml, yolo11n.yaml, "
                                                      f"yolo11s.yaml or a path (default {d['model']})")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--imgsz", type=integer(32, 8192, "pixels"), default=d["imgsz"], help=f"training image size (default {d['imgsz']})")
    p.add_argument("--epochs", type=count, default=d["epochs"], help=f"default {d['epochs']}")
    p.add_argument("--batch", type=integer(1, 4096, "images"), default=d["batch"], help=f"default {d['batch']}")
    p.add_argument("--device", default=d["device"], help=f"torch device (default {d['device']})")
    p.add_argument("--workers", type=integer(0, 256, "workers"), default=d["workers"], help=f"dataloader workers (default {d['workers']})")
    p.add_argument("--seed", type=seed, default=d["seed"], help=f"default {d['seed']}")
    p.add_argument("--patience", type=integer(0, 100_000, "epochs"), default=d["patience"],
                   help=f"early-stopping patience in epochs (default {d['patience']})")
    p.add_argument("--opset", type=integer(7, 30), default=d["opset"], help="ONNX opset (default: ultralytics' choice)")
    p.add_argument("--close-mosaic", type=integer(0, 100_000, "epochs"), default=d["close_mosaic"],
                   help=f"epochs at the end trained without mosaic (default {d['close_mosaic']}: mosaic to the end)")
    p.add_argument("--degrees", type=number(0.0, 180.0, "degrees"), default=d["degrees"],
                   help=f"random rotation, +- degrees (default {d['degrees']:g})")
    p.add_argument("--shear", type=number(0.0, 90.0, "degrees"), default=d["shear"], help=f"random shear, +- degrees (default {d['shear']:g})")
    p.add_argument("--hours", type=positive, default=d["hours"],
                   help="train for this many hours instead of --epochs (the LR schedule fits the budget)")
    p.add_argument("--fixed-shape", action="store_true", help="export a fixed batch-1 input instead of dynamic")
    p.add_argument("--resume", action="store_true",
                   help="continue OUT's interrupted run from its last epoch (give the same options again)")
    p.add_argument("--verbose", action="store_true", help="show ultralytics' own output")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from ..detect.train import TrainSettings, train_detector

    settings = TrainSettings(data=Path(args.data), model=args.model, imgsz=args.imgsz, epochs=args.epochs,
                             batch=args.batch, device=args.device, workers=args.workers, seed=args.seed,
                             patience=args.patience, opset=args.opset, dynamic=not args.fixed_shape,
                             close_mosaic=args.close_mosaic, degrees=args.degrees, shear=args.shear,
                             hours=args.hours)
    res = train_detector(settings, args.out, verbose=args.verbose, resume=args.resume)
    t = res.card_data["time"]
    m = res.card_data["metrics"].get("satsplat_onnx", {}).get("overall", {})
    state = "up to date" if res.skipped else f"trained {t['epochs_run']} epochs in {t['train_s']:.0f} s"
    print(f"satsplat train-detector: {state}; ONNX {res.onnx} (mAP@0.5 {m.get('map50')}, "
          f"mAP@0.5:0.95 {m.get('map50_95')} on val, our evaluator); card {res.card_markdown}")
    return 0
