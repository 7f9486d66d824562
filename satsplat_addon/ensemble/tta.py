"""Image-space test-time augmentation, the YOLOv5 / ultralytics way (the TTA baseline).

Each pass flips the image (none / left-right / up-down), then scales it by ``s`` to
``(int(h*s), int(w*s))`` with bilinear resampling (half-pixel centres, as their
``F.interpolate(align_corners=False)``), and pads it bottom/right with grey 114. The detector runs
on every pass; its boxes are de-augmented (divided by the scale, then unflipped in the original
frame: ``x -> w - x``), concatenated, and reduced by one class-aware NMS (no voting, no box
averaging).

Differences from ultralytics, forced by working over a detector callable that returns final
(post-NMS) detections: each pass is NMS'd by the detector before the joint NMS (ultralytics
concatenates raw candidates), and their ``_clip_augmented`` (dropping the largest-stride outputs of
the first pass and the smallest-stride outputs of the last) needs raw per-layer outputs and is not
reproduced. ``TTAParams.canvas`` says where the scaled image is padded to (see there).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..detections import Detections
from ..errors import SatSplatError
from ..boxes import class_nms
from .params import TTAParams
from .resample import resize_bilinear
from .result import EnsembleResult

#: ``detect(images) -> one Detections per image``; images are HxWx3 uint8 RGB, boxes in the
#: pixels of the image given.
Detector = Callable[[list], list]


def _flip(image: np.ndarray, flip: str) -> np.ndarray:
    if flip == "lr":
        return image[:, ::-1]
    if flip == "ud":
        return image[::-1]
    return image


def augment(image: np.ndarray, scale: float, flip: str, params: TTAParams | None = None):
    """One TTA pass's input image and the per-axis ratios ``(rx, ry)`` used to undo its scale."""
    p = TTAParams() if params is None else params
    img = _flip(np.asarray(image), flip)
    h, w = img.shape[:2]
    if scale == 1.0:
        return np.ascontiguousarray(img), (1.0, 1.0)
    sh, sw = int(h * scale), int(w * scale)
    if sh < 1 or sw < 1:
        raise SatSplatError(f"TTA scale {scale} shrinks a {w}x{h} image to nothing")
    small = resize_bilinear(img, sh, sw)
    if p.canvas == "stride":
        ch, cw = (math.ceil(x * scale / p.stride) * p.stride for x in (h, w))
    else:
        ch, cw = max(h, sh), max(w, sw)
    canvas = np.full((ch, cw) + img.shape[2:], p.pad_value, dtype=img.dtype)
    canvas[:sh, :sw] = small
    ratios = (sw / w, sh / h) if p.descale == "actual" else (scale, scale)
    return canvas, ratios


def deaugment(det: Detections, flip: str, ratios: tuple[float, float], size: tuple[int, int]) -> Detections:
    """Boxes of an augmented pass mapped back to the original ``size = (h, w)`` image."""
    h, w = size
    rx, ry = ratios
    b = det.boxes / np.array([rx, ry, rx, ry])
    if flip == "lr":
        b = np.column_stack([w - b[:, 2], b[:, 1], w - b[:, 0], b[:, 3]])
    elif flip == "ud":
        b = np.column_stack([b[:, 0], h - b[:, 3], b[:, 2], h - b[:, 1]])
    b = np.clip(b, 0.0, np.array([w, h, w, h], dtype=np.float64))
    return Detections(b, det.classes, det.scores)


def _check(out, n: int) -> list[Detections]:
    out = list(out)
    if len(out) != n:
        raise SatSplatError(f"the detector returned {len(out)} results for {n} images")
    for d in out:
        if not isinstance(d, Detections) or d.scores is None:
            raise SatSplatError("the detector must return Detections with scores for every image")
    return out


def tta(image: np.ndarray, detect: Detector, params: TTAParams | None = None,
        real: Detections | None = None) -> EnsembleResult:
    """TTA detections of one image (HxWx3 uint8 RGB). With ``params.reuse_real`` and ``real`` given,
    the unaugmented pass is ``real`` instead of a new detector call."""
    p = TTAParams() if params is None else params
    img = np.asarray(image)
    if img.ndim != 3 or img.dtype != np.uint8:
        raise SatSplatError(f"TTA needs an HxWxC uint8 image, got shape {img.shape} dtype {img.dtype}")
    h, w = img.shape[:2]
    passes: list[Detections | None] = [None] * len(p.scales)
    todo, inputs, ratios = [], [], {}
    for k, (s, f) in enumerate(zip(p.scales, p.flips)):
        if p.reuse_real and real is not None and s == 1.0 and f == "none":
            passes[k] = real
            continue
        aug, ratios[k] = augment(img, s, f, p)
        todo.append(k)
        inputs.append(aug)
    if inputs:
        for k, d in zip(todo, _check(detect(inputs), len(inputs))):
            passes[k] = deaugment(d, p.flips[k], ratios[k], (h, w))
    boxes = np.concatenate([d.boxes for d in passes])
    classes = np.concatenate([d.classes for d in passes])
    scores = np.concatenate([d.scores for d in passes])
    pass_of = np.concatenate([np.full(len(d), k) for k, d in enumerate(passes)])
    keep = class_nms(boxes, scores, classes, p.nms_iou, p.max_det)
    det = Detections(boxes[keep], classes[keep], scores[keep])
    n = len(det)
    real_index = np.full(n, -1)
    if p.reuse_real and real is not None:
        offsets = np.cumsum([0] + [len(d) for d in passes])
        for i, k in enumerate(keep):
            pk = int(pass_of[k])
            if passes[pk] is real:
                real_index[i] = int(k - offsets[pk])
    info = {"method": "tta", "passes": [{"scale": s, "flip": f, "boxes": len(d)}
                                        for s, f, d in zip(p.scales, p.flips, passes)],
            "pass_of_box": pass_of[keep].tolist()}
    return EnsembleResult(det, ("tta",) * n, real_index, np.full(n, -1), info)
