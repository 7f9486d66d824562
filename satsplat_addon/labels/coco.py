"""COCO json: ground truth (``images``/``annotations``/``categories``) and detection results.

Boxes are COCO ``[x, y, w, h]`` in pixels. We write category ids as class id + 1 (COCO ids
conventionally start at 1) with the class names. Reading maps categories by name onto the
project ``CLASSES`` when every name is one of ours; otherwise the categories, sorted by id,
become class ids 0..K-1 and keep their names.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..io.atomic import read_json, write_json
from .classes import class_id_map


@dataclass(frozen=True)
class ImageRecord:
    """One image's labels or detections, with the size the pixel boxes refer to."""

    file_name: str
    width: int
    height: int
    detections: Detections
    areas: Sequence[float] | None = None  # COCO "area" per box (e.g. instance mask pixels); default the box area


@dataclass(frozen=True)
class CocoGroundTruth:
    images: list[ImageRecord]
    names: tuple[str, ...]
    image_ids: dict[str, int]          # file_name -> COCO image id
    category_to_class: dict[int, int]  # COCO category id -> class id


def _xyxy_to_xywh(boxes: np.ndarray) -> np.ndarray:
    return np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1)


def coco_gt_dict(images: Sequence[ImageRecord], names: Sequence[str] = CLASSES) -> dict:
    """The COCO ground-truth dictionary of ``images`` (image ids 1.., category id = class id + 1)."""
    out_images, annotations = [], []
    for image_id, rec in enumerate(images, 1):
        out_images.append({"id": image_id, "file_name": rec.file_name, "width": int(rec.width), "height": int(rec.height)})
        xywh = _xyxy_to_xywh(rec.detections.boxes)
        if rec.areas is not None and len(rec.areas) != len(xywh):
            raise SatSplatError(f"{rec.file_name}: {len(rec.areas)} areas for {len(xywh)} boxes")
        for k, (box, cls) in enumerate(zip(xywh, rec.detections.classes)):
            if not 0 <= cls < len(names):
                raise SatSplatError(f"{rec.file_name}: class id {cls} has no name (names: {list(names)})")
            area = float(rec.areas[k]) if rec.areas is not None else float(box[2] * box[3])
            annotations.append({"id": len(annotations) + 1, "image_id": image_id, "category_id": int(cls) + 1,
                                "bbox": [float(v) for v in box], "area": area, "iscrowd": 0})
    categories = [{"id": i + 1, "name": str(n)} for i, n in enumerate(names)]
    return {"images": out_images, "annotations": annotations, "categories": categories}


def write_coco_gt(path: str | os.PathLike, images: Sequence[ImageRecord], names: Sequence[str] = CLASSES) -> Path:
    """Write COCO ground truth atomically."""
    return write_json(path, coco_gt_dict(images, names), indent=None)


def _box(ann: dict, path, where: str) -> list[float]:
    bbox = ann.get("bbox")
    if not (isinstance(bbox, list) and len(bbox) == 4):
        raise SatSplatError(f"{where}: 'bbox' must be [x, y, w, h]", path)
    try:
        x, y, w, h = (float(v) for v in bbox)
    except (TypeError, ValueError):
        raise SatSplatError(f"{where}: 'bbox' values must be numbers", path) from None
    if not all(np.isfinite([x, y, w, h])) or w < 0 or h < 0:
        raise SatSplatError(f"{where}: bad bbox {bbox}", path)
    return [x, y, x + w, y + h]


def read_coco_gt(path: str | os.PathLike) -> CocoGroundTruth:
    """Read COCO ground truth; crowd annotations are refused (our evaluator has no crowd rule)."""
    data = read_json(path)
    if not isinstance(data, dict) or not all(k in data for k in ("images", "annotations", "categories")):
        raise SatSplatError("not a COCO ground-truth file (needs 'images', 'annotations', 'categories')", path)
    try:
        cats = sorted(((int(c["id"]), str(c["name"])) for c in data["categories"]), key=lambda c: c[0])
        images = [(int(im["id"]), str(im["file_name"]), int(im["width"]), int(im["height"])) for im in data["images"]]
    except (KeyError, TypeError, ValueError) as e:
        raise SatSplatError(f"malformed 'categories' or 'images' entry: {e!r}", path) from None
    mapping = class_id_map({cid: name for cid, name in cats})
    if mapping is not None:
        names = CLASSES
        category_to_class = mapping
    else:
        names = tuple(name for _, name in cats)
        category_to_class = {cid: i for i, (cid, _) in enumerate(cats)}
    per_image: dict[int, tuple[list, list]] = {im[0]: ([], []) for im in images}
    for k, ann in enumerate(data["annotations"]):
        where = f"annotation {k}"
        try:
            image_id, cat = int(ann["image_id"]), int(ann["category_id"])
        except (KeyError, TypeError, ValueError):
            raise SatSplatError(f"{where}: needs integer 'image_id' and 'category_id'", path) from None
        if image_id not in per_image:
            raise SatSplatError(f"{where}: unknown image id {image_id}", path)
        if cat not in category_to_class:
            raise SatSplatError(f"{where}: unknown category id {cat}", path)
        if ann.get("iscrowd", 0):
            raise SatSplatError(f"{where}: crowd annotations are not supported", path)
        per_image[image_id][0].append(_box(ann, path, where))
        per_image[image_id][1].append(category_to_class[cat])
    records = [ImageRecord(name, w, h, Detections(np.asarray(per_image[i][0]).reshape(-1, 4), per_image[i][1]))
               for i, name, w, h in images]
    if len({r.file_name for r in records}) != len(records):
        raise SatSplatError("two images share one file_name", path)
    return CocoGroundTruth(records, names, {name: i for i, name, _, _ in images}, category_to_class)


def coco_results_list(records: Mapping[str, Detections], image_ids: Mapping[str, int],
                      class_to_category: Mapping[int, int] | None = None) -> list[dict]:
    """COCO results entries for per-file detections (``class_to_category`` default: class id + 1)."""
    out = []
    for file_name, dets in records.items():
        if dets.scores is None:
            raise SatSplatError(f"{file_name}: detections without scores cannot be written as COCO results")
        if file_name not in image_ids:
            raise SatSplatError(f"{file_name}: no such image in the ground truth")
        for box, cls, score in zip(_xyxy_to_xywh(dets.boxes), dets.classes, dets.scores):
            cat = int(cls) + 1 if class_to_category is None else int(class_to_category[int(cls)])
            out.append({"image_id": int(image_ids[file_name]), "category_id": cat,
                        "bbox": [float(v) for v in box], "score": float(score)})
    return out


def write_coco_results(path: str | os.PathLike, records: Mapping[str, Detections], image_ids: Mapping[str, int],
                       class_to_category: Mapping[int, int] | None = None) -> Path:
    """Write COCO detection results atomically."""
    return write_json(path, coco_results_list(records, image_ids, class_to_category), indent=None)


def read_coco_results(path: str | os.PathLike, gt: CocoGroundTruth) -> dict[str, Detections]:
    """Read COCO results against ``gt`` (image and category ids); every gt image gets an entry."""
    data = read_json(path)
    if not isinstance(data, list):
        raise SatSplatError("a COCO results file is a JSON list of {image_id, category_id, bbox, score}", path)
    name_of = {i: n for n, i in gt.image_ids.items()}
    acc: dict[str, tuple[list, list, list]] = {r.file_name: ([], [], []) for r in gt.images}
    for k, ann in enumerate(data):
        where = f"result {k}"
        try:
            image_id, cat, score = int(ann["image_id"]), int(ann["category_id"]), float(ann["score"])
        except (KeyError, TypeError, ValueError):
            raise SatSplatError(f"{where}: needs 'image_id', 'category_id' and 'score'", path) from None
        if image_id not in name_of:
            raise SatSplatError(f"{where}: image id {image_id} is not in the ground truth", path)
        if cat not in gt.category_to_class:
            raise SatSplatError(f"{where}: category id {cat} is not in the ground truth", path)
        boxes, classes, scores = acc[name_of[image_id]]
        boxes.append(_box(ann, path, where))
        classes.append(gt.category_to_class[cat])
        scores.append(score)
    return {name: Detections(np.asarray(b).reshape(-1, 4), c, s) for name, (b, c, s) in acc.items()}
