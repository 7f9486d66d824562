"""A detector's accuracy on whole scenes (every real frame against its ground truth) and image sets.

    .venv/bin/python bench/detector_scenes.py --onnx assets/detector/satsplat_yolo11n.onnx \
        --scene known-777=/work/data/known_777 unknown=assets/default_scene sentinel-6=/work/data/sentinel6 \
        --dataset known-s1=/work/data/known_1000_s1

``--dataset`` takes a YOLO dataset folder (``images/**`` with ``labels/**`` beside it, as
``satsplat synth dataset`` writes): every image of it, or of one split with ``FOLDER:val``.

Detections at ultralytics' validation settings (conf 0.001, IoU 0.7, 300 boxes), scored by
``satsplat_addon.evaluate`` (P and R at the confidence of best F1, COCO 101-point mAP), with a 95 %
block-bootstrap interval of mAP@0.5 (blocks of 6 consecutive frames of a scene; whole designs of a
dataset). Prints a markdown table, overall and per class; ``--json`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _score(preds: list, gts: list, names, block: int) -> dict:
    from satsplat_addon.evaluate.bootstrap import bootstrap_map50
    from satsplat_addon.evaluate.metrics import evaluate_detections

    keys = [f"{i:06d}" for i in range(len(gts))]
    res = evaluate_detections(dict(zip(keys, preds)), dict(zip(keys, gts)), names)
    ci = bootstrap_map50(preds, gts, block=block, n_boot=1000, seed=0)
    return {"frames": len(gts), **res.to_json(), "map50_ci95": ci.to_json(), "bootstrap_block": block}


def evaluate_scene(det, folder: Path, batch: int = 16) -> dict:
    """Every frame of a scene; the interval resamples blocks of 6 consecutive frames."""
    from satsplat_addon.detect import read_rgb8
    from satsplat_addon.errors import SatSplatError
    from satsplat_addon.pipeline.scene import load_scene

    scene = load_scene(folder)
    if scene.ground_truth is None:
        raise SatSplatError("the scene has no ground truth (annotations.json or labels/)", folder)
    names = [c.name for c in scene.cameras]
    preds = []
    for start in range(0, len(names), batch):
        chunk = names[start:start + batch]
        preds += det.detect_batch([read_rgb8(scene.image_dir / n) for n in chunk])
    return _score(preds, [scene.ground_truth[n] for n in names], det.names, 6)


def evaluate_dataset(det, spec: str, batch: int = 16) -> dict:
    """Every labelled image of a dataset split; the interval resamples whole designs (all views of one)."""
    from satsplat_addon.detect import read_rgb8
    from satsplat_addon.detect.train import val_pairs
    from satsplat_addon.errors import SatSplatError
    from satsplat_addon.labels.yolo import read_yolo

    folder, _, split = spec.partition(":")
    images = Path(folder) / "images" / split if split else Path(folder) / "images"
    pairs = sorted((im, lab) for im, lab in val_pairs({"val": str(images)}) if lab.exists())
    if not pairs:
        raise SatSplatError("no labelled images (images/** with labels/** beside it)", images)
    preds, gts = [], []
    for start in range(0, len(pairs), batch):
        chunk = pairs[start:start + batch]
        rgbs = [read_rgb8(p) for p, _ in chunk]
        preds += det.detect_batch(rgbs)
        gts += [read_yolo(lab, rgb.shape[1], rgb.shape[0]) for (_, lab), rgb in zip(chunk, rgbs)]
    designs = [p.stem.rsplit("_v", 1)[0] for p, _ in pairs]
    views = max(1, round(len(designs) / len(set(designs))))
    return _score(preds, gts, det.names, views)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--onnx", required=True)
    ap.add_argument("--scene", nargs="*", default=[], help="NAME=FOLDER ...")
    ap.add_argument("--dataset", nargs="*", default=[], help="NAME=YOLO_DATASET_FOLDER[:SPLIT] ...")
    ap.add_argument("--json", default=None, help="also write the results here")
    args = ap.parse_args(argv)

    from satsplat_addon.detect import Detector
    from satsplat_addon.io.atomic import write_json

    det = Detector(args.onnx, conf=0.001, iou=0.7, max_det=300)
    results = {}
    for spec in args.scene:
        name, _, folder = spec.partition("=")
        results[name] = evaluate_scene(det, Path(folder or name))
    for spec in args.dataset:
        name, _, folder = spec.partition("=")
        results[name] = evaluate_dataset(det, folder or name)

    print("| scene | frames | P | R | mAP@0.5 | 95 % interval | mAP@0.5:0.95 | "
          + " | ".join(f"AP50 {c}" for c in det.names) + " |")
    print("|---|---:|---:|---:|---:|---|---:|" + "---:|" * len(det.names))
    for name, r in results.items():
        o, pc = r["overall"], {c["name"]: c for c in r["classes"]}
        cells = [f"{pc[c]['ap50']:.3f}" if c in pc and pc[c].get("ap50") is not None else "-" for c in det.names]
        ci = r["map50_ci95"]
        print(f"| {name} | {r['frames']} | {o['precision']:.3f} | {o['recall']:.3f} | {o['map50']:.3f} | "
              f"{ci['low']:.3f}-{ci['high']:.3f} | {o['map50_95']:.3f} | " + " | ".join(cells) + " |")
    if args.json:
        write_json(args.json, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
