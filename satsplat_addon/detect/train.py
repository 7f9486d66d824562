"""Train a YOLO detector with ultralytics, fully offline, export it to ONNX and write a model card.

Needs the optional ``train`` extra (ultralytics + torchvision: ``make train-env``); imported
lazily so the rest of the package never needs it. Offline measures:

- ``YOLO_OFFLINE=1`` and a private ``YOLO_CONFIG_DIR`` inside the output folder (set in this
  process's environment before ultralytics is first imported; a process that imported it
  earlier keeps its config dir), sync/analytics and every logger integration switched off;
- the model is built from an architecture yaml (``yolov8n.yaml``, ``yolo11n.yaml``, a path...):
  no pretrained weights, no download; ``.pt`` files are refused;
- ``amp=False`` (no AMP check, which downloads a model), ``plots=False``; the dataset check still
  looks for a plotting font, so a copy of matplotlib's DejaVu Sans is placed where ultralytics
  looks for ``Arial.ttf`` (it would otherwise try to download one);
- ONNX export with onnx pre-installed (no pip), simplified when onnxslim is present.

Defaults: CPU, ``workers=0``, seed 0 with deterministic training. The exported model has a
dynamic batch (and, as ultralytics exports it, dynamic height/width: ``Detector`` then uses
ultralytics' minimal rectangles) and carries the class names in its metadata.
"""

from __future__ import annotations

import os
import platform
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import SatSplatError
from ..io.atomic import write_json, write_text
from ..io.cache import Manifest, file_digest, fingerprint
from ..io.progress import Cancelled, ProgressCallback

CARD_JSON, CARD_MD, ONNX_NAME = "model_card.json", "MODEL_CARD.md", "detector.onnx"
_RUN_NAME = "satsplat-train"  # not an official weight name (ultralytics would try to fetch those)


@dataclass(frozen=True)
class TrainSettings:
    data: Path                     # ultralytics data yaml (path, train, val, names)
    model: str = "yolov8n.yaml"    # architecture yaml: a bundled name or a path
    imgsz: int = 320
    epochs: int = 50
    batch: int = 16
    device: str = "cpu"
    workers: int = 0
    seed: int = 0
    patience: int = 100
    opset: int | None = None
    dynamic: bool = True
    # Mosaic to the end: ultralytics' default closes it for the last 10 epochs, which made the
    # validation mAP of our black-background data fall from 0.67 to ~0.15 (docs/detector.md).
    close_mosaic: int = 0
    degrees: float = 10.0          # the paper's rotation augmentation (ultralytics default 0)
    shear: float = 5.0             # the paper's shear augmentation, degrees (ultralytics default 0)
    hours: float | None = None     # a wall-clock budget: ultralytics fits the epochs and LR schedule to it
    extra: dict = field(default_factory=dict)  # further ultralytics train arguments (e.g. {"mosaic": 0.5})


@dataclass(frozen=True)
class TrainResult:
    onnx: Path
    card: Path
    card_markdown: Path
    card_data: dict
    skipped: bool


def _import_ultralytics(config_dir: Path):
    """Import ultralytics offline with a private config dir (which only takes effect on its first import)."""
    import sys

    os.environ["YOLO_OFFLINE"] = "1"
    if "ultralytics" not in sys.modules:
        os.environ["YOLO_CONFIG_DIR"] = str(config_dir)
    try:
        import ultralytics
        from ultralytics.utils import SETTINGS, USER_CONFIG_DIR
    except ImportError as e:
        raise SatSplatError(
            f"training needs the optional 'train' extra (ultralytics, torchvision), which is missing ({e}); "
            "run `make train-env` and use .venv-train/bin/satsplat") from None
    off = {k: False for k in ("sync", "clearml", "comet", "dvc", "mlflow", "raytune", "tensorboard", "wandb",
                              "vscode_msg", "openvino_msg") if k in SETTINGS}
    SETTINGS.update(off)
    font = Path(USER_CONFIG_DIR) / "Arial.ttf"
    if not font.exists():
        import matplotlib

        font.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf", font)
    return ultralytics


def _check_model_spec(model: str) -> None:
    if not model.endswith((".yaml", ".yml")):
        raise SatSplatError(f"--model must be an architecture yaml such as yolov8n.yaml (got {model!r}); "
                            "pretrained .pt weights cannot be downloaded here")


def _check_model_exists(model: str) -> None:
    """The architecture yaml resolves (a file, or one of ultralytics' bundled names)."""
    from ultralytics.nn.tasks import yaml_model_load

    try:
        yaml_model_load(model)
    except (FileNotFoundError, OSError):
        raise SatSplatError(f"--model {model!r}: no such architecture (a path to a model yaml, or a bundled name "
                            "such as yolo11n.yaml, yolo11s.yaml, yolov8n.yaml)") from None


def check_exported_names(names, onnx_path) -> None:
    """The exported model's class names must be the project's classes, in order."""
    from ..detections import CLASSES

    if list(names) != list(CLASSES):
        raise SatSplatError(f"the exported model's classes {list(names)} differ from the project's {list(CLASSES)} "
                            "(fix the dataset's names: in data.yaml, in this order)", onnx_path)


def val_pairs(data: dict) -> list[tuple[Path, Path]]:
    """(image, YOLO label) pairs of the dataset's val split, with ultralytics' images->labels rule."""
    from .folder import IMAGE_EXTENSIONS

    vals = data.get("val")
    vals = vals if isinstance(vals, list) else [vals]
    images: list[Path] = []
    for v in vals:
        p = Path(v)
        if p.is_dir():
            images += sorted(q for q in p.rglob("*") if q.suffix.lower() in IMAGE_EXTENSIONS)
        elif p.is_file() and p.suffix == ".txt":
            images += [Path(line.strip()) if Path(line.strip()).is_absolute() else p.parent / line.strip()
                       for line in p.read_text().splitlines() if line.strip()]
    pairs = []
    for im in images:
        s = str(im)
        i = s.rfind(f"{os.sep}images{os.sep}")
        label = Path(s[:i] + f"{os.sep}labels{os.sep}" + s[i + 8:]).with_suffix(".txt") if i >= 0 else im.with_suffix(".txt")
        pairs.append((im, label))
    return pairs


def evaluate_onnx(onnx_path: Path, pairs: list[tuple[Path, Path]], names, batch: int = 16) -> dict:
    """Our evaluator on the exported ONNX over (image, label) pairs, at ultralytics' val settings (conf 0.001)."""
    from ..detections import Detections
    from ..evaluate.metrics import evaluate_detections
    from ..labels.yolo import read_yolo
    from .detector import Detector, read_rgb8

    det = Detector(onnx_path, conf=0.001, iou=0.7, max_det=300)
    preds, gts = {}, {}
    for start in range(0, len(pairs), batch):
        chunk = pairs[start:start + batch]
        images = [read_rgb8(p) for p, _ in chunk]
        for (im, lab), rgb, d in zip(chunk, images, det.detect_batch(images)):
            h, w = rgb.shape[:2]
            preds[str(im)] = d
            gts[str(im)] = read_yolo(lab, w, h) if lab.exists() else Detections.empty(with_scores=False)
    res = evaluate_detections(preds, gts, tuple(names))
    return res.to_json()


def _card_markdown(card: dict) -> str:
    s, m, t = card["settings"], card["metrics"], card["time"]
    ours = m.get("satsplat_onnx", {}).get("overall", {})
    ul = m.get("ultralytics_val", {})

    def f(v):
        return "-" if v is None else f"{v:.3f}"

    lines = [
        f"# Detector model card: {card['onnx']['file']}",
        "",
        f"- architecture: `{s['model']}`, input {s['imgsz']}, {card['onnx']['size_bytes'] / 1e6:.2f} MB ONNX "
        f"(sha256 `{card['onnx']['sha256'][:16]}...`)",
        f"- classes: {', '.join(card['data']['names'])}",
        f"- data: `{card['data']['yaml']}` ({card['data']['train_images']} train / {card['data']['val_images']} val "
        f"images)",
        f"- training: {s['epochs']} epochs (ran {t['epochs_run']}), batch {s['batch']}, device {s['device']}, "
        f"seed {s['seed']}, ultralytics {card['software']['ultralytics']}, torch {card['software']['torch']}",
        f"- time: {t['train_s']:.0f} s training ({t['mean_epoch_s']:.1f} s/epoch incl. validation), "
        f"{t['export_s']:.1f} s export, on {card['software']['machine']}",
        "",
        "| metric (val split) | ultralytics val (.pt) | satsplat evaluator (ONNX) |",
        "| --- | --- | --- |",
        f"| precision | {f(ul.get('precision'))} | {f(ours.get('precision'))} |",
        f"| recall | {f(ul.get('recall'))} | {f(ours.get('recall'))} |",
        f"| mAP@0.5 | {f(ul.get('map50'))} | {f(ours.get('map50'))} |",
        f"| mAP@0.5:0.95 | {f(ul.get('map50_95'))} | {f(ours.get('map50_95'))} |",
        "",
    ]
    return "\n".join(lines)


def last_weights(out_dir: str | os.PathLike) -> Path:
    """Where ultralytics keeps the latest epoch's weights of a run in ``out_dir``."""
    return Path(out_dir).resolve() / "runs" / _RUN_NAME / "weights" / "last.pt"


def train_detector(settings: TrainSettings, out_dir: str | os.PathLike,
                   progress: ProgressCallback | None = None, verbose: bool = False,
                   resume: bool = False) -> TrainResult:
    """Train from ``settings`` into ``out_dir``; writes ``detector.onnx``, ``model_card.json`` and ``MODEL_CARD.md``.

    A finished run with the same settings and data yaml is not redone (the folder's manifest).
    ``resume`` continues an interrupted run from its last epoch's weights (ultralytics keeps the
    run's own settings and optimiser state); the card's training time then adds the earlier epochs'
    time from ultralytics' ``results.csv``.
    """
    out_dir = Path(out_dir).resolve()
    data_yaml = Path(settings.data).resolve()
    if not data_yaml.is_file():
        raise SatSplatError("data yaml not found", data_yaml)
    _check_model_spec(settings.model)
    if settings.epochs < 1 or settings.batch < 1 or settings.imgsz < 32:
        raise SatSplatError(f"epochs and batch must be >= 1 and imgsz >= 32 (got {settings.epochs}, "
                            f"{settings.batch}, {settings.imgsz})")
    if settings.hours is not None and not (settings.hours > 0):
        raise SatSplatError(f"--hours must be a positive number of hours, got {settings.hours}")
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(out_dir)
    plain = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(settings).items()}
    fp = fingerprint("satsplat-train/1", plain, file_digest(data_yaml))
    if manifest.is_fresh(CARD_JSON, fp) and (out_dir / ONNX_NAME).exists():
        import json

        card = json.loads((out_dir / CARD_JSON).read_text())
        return TrainResult(out_dir / ONNX_NAME, out_dir / CARD_JSON, out_dir / CARD_MD, card, True)

    last = last_weights(out_dir)
    if resume and not last.is_file():
        raise SatSplatError("--resume: no interrupted run to continue (no last.pt)", last)
    ul = _import_ultralytics(out_dir / ".ultralytics")
    import torch
    from ultralytics import YOLO
    from ultralytics.data.utils import check_det_dataset

    from .train_data import check_training_data

    if not resume:
        _check_model_exists(settings.model)
    try:
        data = check_det_dataset(str(data_yaml))
    except Exception as e:  # ultralytics raises plain exceptions for a bad dataset yaml
        raise SatSplatError(f"ultralytics rejects this dataset: {str(e).splitlines()[0][:300]}", data_yaml) from None
    names = [data["names"][i] for i in range(len(data["names"]))]
    check_exported_names(names, data_yaml)  # refused before hours of training, not after the export
    check_training_data(data, data_yaml)

    model = YOLO(str(last) if resume else settings.model, task="detect")
    epoch_times: list[float] = []  # training + validation of each epoch (setup excluded)
    state: dict = {}

    def on_epoch_start(trainer):
        state["t"] = time.perf_counter()

    def on_epoch_end(trainer):
        if trainer.epoch >= trainer.epochs or "t" not in state:  # the final validation reports as epoch + 1
            return
        epoch_times.append(time.perf_counter() - state.pop("t"))
        if progress is not None and progress(trainer.epoch + 1, settings.epochs) is False:
            trainer.stop = True
            state["cancelled"] = True

    model.add_callback("on_train_epoch_start", on_epoch_start)
    model.add_callback("on_fit_epoch_end", on_epoch_end)
    args = dict(data=str(data_yaml), imgsz=settings.imgsz, epochs=settings.epochs, batch=settings.batch,
                device=settings.device, workers=settings.workers, seed=settings.seed, deterministic=True,
                patience=settings.patience, amp=False, plots=False, pretrained=False, project=str(out_dir / "runs"),
                name=_RUN_NAME, exist_ok=True, verbose=verbose, close_mosaic=settings.close_mosaic,
                degrees=settings.degrees, shear=settings.shear)
    if settings.hours is not None:
        args["time"] = float(settings.hours)
    args.update(settings.extra)
    if resume:
        args = dict(resume=True, verbose=verbose)  # ultralytics restores the run's arguments from last.pt
    t0 = time.perf_counter()
    try:
        model.train(**args)
    except (RuntimeError, ValueError, FileNotFoundError) as e:
        raise SatSplatError(f"training failed: {str(e).splitlines()[0][:300]}", data_yaml) from None
    train_s = time.perf_counter() - t0
    if state.get("cancelled"):
        raise Cancelled(f"training cancelled after {len(epoch_times)} epochs")
    trainer = model.trainer
    earlier_s = _earlier_time(trainer) if resume else 0.0
    best = Path(trainer.best) if Path(trainer.best).exists() else Path(trainer.last)
    val = trainer.metrics or {}

    t1 = time.perf_counter()
    exported = YOLO(str(best), task="detect").export(
        format="onnx", imgsz=settings.imgsz, dynamic=settings.dynamic, simplify=_has("onnxslim"),
        opset=settings.opset, device="cpu", verbose=verbose)
    export_s = time.perf_counter() - t1
    onnx_path = out_dir / ONNX_NAME
    shutil.copy(exported, onnx_path)

    from .detector import Detector

    det = Detector(onnx_path)  # the shipped file must load in our own detector
    check_exported_names(det.names, onnx_path)
    pairs = val_pairs(data)
    ours = evaluate_onnx(onnx_path, pairs, det.names) if pairs else {}
    card = {
        "onnx": {"file": ONNX_NAME, "sha256": file_digest(onnx_path), "size_bytes": onnx_path.stat().st_size,
                 "layout": det.layout.kind, "input_hw": list(det.input_hw), "dynamic": settings.dynamic},
        "data": {"yaml": str(data_yaml), "sha256": file_digest(data_yaml), "names": names,
                 "train_images": _count_images(data.get("train")), "val_images": len(pairs)},
        "settings": plain,
        "time": {"train_s": train_s + earlier_s, "export_s": export_s,
                 "epochs_run": len(epoch_times) + (int(trainer.start_epoch) if resume else 0),
                 "resumed_at_epoch": int(trainer.start_epoch) if resume else None,
                 "epoch_s": epoch_times, "mean_epoch_s": (sum(epoch_times) / len(epoch_times)) if epoch_times else 0},
        "metrics": {
            "ultralytics_val": {"precision": val.get("metrics/precision(B)"), "recall": val.get("metrics/recall(B)"),
                                "map50": val.get("metrics/mAP50(B)"), "map50_95": val.get("metrics/mAP50-95(B)")},
            "satsplat_onnx": ours,
        },
        "software": {"ultralytics": ul.__version__, "torch": torch.__version__, "python": platform.python_version(),
                     "machine": f"{platform.machine()}, {os.cpu_count()} CPUs"},
        "weights_pt": str(best.relative_to(out_dir)) if best.is_relative_to(out_dir) else str(best),
    }
    write_json(out_dir / CARD_JSON, card)
    write_text(out_dir / CARD_MD, _card_markdown(card))
    manifest.record(CARD_JSON, fp)
    return TrainResult(onnx_path, out_dir / CARD_JSON, out_dir / CARD_MD, card, False)


def _earlier_time(trainer) -> float:
    """Seconds the epochs before a resume took: ultralytics' cumulative ``time`` column of results.csv."""
    import csv

    path = Path(trainer.save_dir) / "results.csv"
    if not path.is_file():
        return 0.0
    rows = [{k.strip(): v for k, v in r.items()} for r in csv.DictReader(path.open())]
    before = [r for r in rows if int(float(r.get("epoch", 0))) <= int(trainer.start_epoch)]
    try:
        return float(before[-1]["time"]) if before else 0.0
    except (KeyError, ValueError):
        return 0.0


def _has(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _count_images(spec) -> int:
    from .folder import IMAGE_EXTENSIONS

    specs = spec if isinstance(spec, list) else [spec]
    n = 0
    for s in specs:
        if s is None:
            continue
        p = Path(s)
        if p.is_dir():
            n += sum(1 for q in p.rglob("*") if q.suffix.lower() in IMAGE_EXTENSIONS)
        elif p.is_file():
            n += sum(1 for line in p.read_text().splitlines() if line.strip())
    return n
