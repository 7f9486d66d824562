"""Reading predictions and ground truth for evaluation, keyed by image stem.

A source is one of:
- a COCO json file: ground truth (``images``/``annotations``/``categories``, pixel boxes and
  image sizes), or, for predictions, a COCO results list (needs COCO ground truth for its ids);
- a folder of satsplat detect records (``*.json``; or a ``satsplat detect`` output folder, whose
  ``detections/`` is used): pixel boxes, image sizes and class names included;
- a folder of YOLO txt files (or a folder with a ``labels/`` sub-folder of them): normalised boxes.

YOLO boxes become pixels with the image size taken from, in order: the other side (records or
COCO), an ``images`` folder (``--images``), or -- when both sides are YOLO txt -- a unit size:
IoU is unchanged by scaling x and y, so matching and every metric are the same.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..labels.coco import CocoGroundTruth, read_coco_gt, read_coco_results
from ..labels.yolo import read_yolo


@dataclass
class Source:
    kind: str                                  # "coco_gt", "coco_results", "records", "yolo"
    path: Path
    dets: dict[str, Detections] | None = None  # filled for pixel sources
    sizes: dict[str, tuple[int, int]] | None = None  # stem -> (width, height)
    names: tuple[str, ...] | None = None
    files: dict[str, Path] | None = None       # yolo: stem -> txt file
    coco: CocoGroundTruth | None = None


def _stem(name: str) -> str:
    return Path(name).stem


def _open(path: str | os.PathLike) -> Source:
    path = Path(path)
    if path.is_file():
        if path.suffix.lower() != ".json":
            raise SatSplatError("a label file must be COCO json; pass a folder for YOLO txt or detect records", path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise SatSplatError(f"cannot read JSON: {e}", path) from None
        if isinstance(data, list):
            return Source("coco_results", path)
        gt = read_coco_gt(path)
        stems = [_stem(r.file_name) for r in gt.images]
        if len(set(stems)) != len(stems):
            raise SatSplatError("two images share a name stem", path)
        return Source("coco_gt", path, {_stem(r.file_name): r.detections for r in gt.images},
                      {_stem(r.file_name): (r.width, r.height) for r in gt.images}, gt.names, coco=gt)
    if not path.is_dir():
        raise SatSplatError("no such label file or folder", path)
    if (path / "detections").is_dir():
        path = path / "detections"
    records = sorted(path.glob("*.json"))
    if records:
        return _records(path, records)
    txts = sorted(path.glob("*.txt"))
    if not txts and (path / "labels").is_dir():
        path = path / "labels"
        txts = sorted(path.glob("*.txt"))
    if not txts:
        raise SatSplatError("no COCO json, detect records (*.json) or YOLO labels (*.txt) found here", path)
    return Source("yolo", path, files={p.stem: p for p in txts})


def _records(folder: Path, files: list[Path]) -> Source:
    from ..detect.folder import read_result

    dets, sizes, names = {}, {}, None
    for p in files:
        rec, d = read_result(p)
        try:
            stem, w, h = _stem(rec["image"]), int(rec["width"]), int(rec["height"])
        except (KeyError, TypeError, ValueError):
            raise SatSplatError("detection record lacks image/width/height", p) from None
        rec_names = tuple(rec.get("names") or CLASSES)
        if names is not None and rec_names != names:
            raise SatSplatError(f"class names {list(rec_names)} differ from other records' {list(names)}", p)
        names = rec_names
        dets[stem], sizes[stem] = d, (w, h)
    return Source("records", folder, dets, sizes, names)


def _image_sizes(folder: str | os.PathLike) -> dict[str, tuple[int, int]]:
    import cv2

    from ..io.images import list_images

    sizes = {}
    for p in list_images(folder):
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise SatSplatError("not a readable image", p)
        sizes[p.stem] = (img.shape[1], img.shape[0])
    return sizes


def _resolve_yolo(src: Source, sizes: dict[str, tuple[int, int]] | None) -> None:
    dets = {}
    for stem, f in src.files.items():
        if sizes is None:
            w, h = 1, 1
        elif stem in sizes:
            w, h = sizes[stem]
        else:
            raise SatSplatError(f"no image size for {f.name} (pass --images with the images)", f)
        dets[stem] = read_yolo(f, w, h)
    src.dets = dets


def load_pairs(pred: str | os.PathLike, gt: str | os.PathLike, images: str | os.PathLike | None = None,
               names: tuple[str, ...] | None = None):
    """Read predictions and ground truth -> (preds by stem, gts by stem, class names).

    Ground-truth images without a prediction file count as images with no detections.
    """
    gsrc, psrc = _open(gt), _open(pred)
    if gsrc.kind == "coco_results":
        raise SatSplatError("ground truth cannot be a COCO results list", gsrc.path)
    if psrc.kind == "coco_gt":
        raise SatSplatError("predictions must be a COCO results list, not a COCO ground-truth file", psrc.path)
    if psrc.kind == "coco_results":
        if gsrc.kind != "coco_gt":
            raise SatSplatError("COCO results need COCO ground truth (for their image and category ids)", psrc.path)
        psrc.dets = {_stem(k): v for k, v in read_coco_results(psrc.path, gsrc.coco).items()}
        psrc.names = gsrc.names
    sizes = gsrc.sizes or psrc.sizes
    if images is not None:
        sizes = {**_image_sizes(images), **(sizes or {})}
    for src in (gsrc, psrc):
        if src.kind == "yolo":
            _resolve_yolo(src, sizes)
    if names is None:
        if gsrc.names and psrc.names and gsrc.names != psrc.names:
            raise SatSplatError(f"prediction class names {list(psrc.names)} differ from the ground truth's "
                                f"{list(gsrc.names)}", psrc.path)
        names = gsrc.names or psrc.names or CLASSES
    for stem, d in psrc.dets.items():
        if d.scores is None:
            raise SatSplatError(f"predictions for {stem} have no scores (YOLO txt needs a sixth column)", psrc.path)
    return psrc.dets, gsrc.dets, tuple(names)
