"""Class images rendered from the labelled model, and boxes read off them.

``render_class_image`` blends each Gaussian's class probabilities like a colour:
``P_c(p) = sum_g w_g(p) p_gc``, so a pixel on a part seen as class ``c`` from elsewhere in the
orbit reads ``P_c`` near its alpha. ``boxes_from_class_image`` labels each covered pixel
(alpha >= ``min_alpha``) with its most probable class (``none`` included), takes the
8-connected components of each part class with at least ``min_pixels`` pixels, and gives each
the box of its pixels (pixel edges, xyxy) and a score: the mean of ``P_c / alpha`` over them.
"""

from __future__ import annotations

import numpy as np

from ..cameras import Camera
from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..gaussians.model import GaussianModel
from ._weights import render_features


def render_class_image(model: GaussianModel, camera: Camera, probs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, C + 1) blended class probabilities and the alpha (H, W)."""
    probs = np.asarray(probs, dtype=np.float64)
    if probs.shape != (len(model), len(CLASSES) + 1):
        raise SatSplatError(f"class probabilities must be ({len(model)}, {len(CLASSES) + 1}), got {probs.shape}")
    return render_features(model, camera, probs)


def boxes_from_class_image(image: np.ndarray, alpha: np.ndarray, min_alpha: float = 0.5,
                           min_pixels: int = 4) -> Detections:
    import cv2

    H, W, K = image.shape
    norm = image / np.maximum(alpha, 1e-9)[..., None]
    label = np.argmax(norm, axis=-1)
    covered = alpha >= min_alpha
    boxes, classes, scores = [], [], []
    for c in range(K - 1):
        mask = (covered & (label == c)).astype(np.uint8)
        if not mask.any():
            continue
        n, comp, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        for k in range(1, n):
            x, y, w, h, area = stats[k]
            if area < min_pixels:
                continue
            boxes.append([x, y, x + w, y + h])
            classes.append(c)
            scores.append(float(norm[..., c][comp == k].mean()))
    if not boxes:
        return Detections.empty()
    return Detections(np.asarray(boxes, np.float64), np.asarray(classes), np.clip(np.asarray(scores), 0.0, 1.0))


def partmap_detections(model: GaussianModel, cameras: list[Camera], probs: np.ndarray, min_alpha: float = 0.5,
                       min_pixels: int = 4) -> dict[str, Detections]:
    """The part map's boxes in every camera's frame."""
    out = {}
    for cam in cameras:
        img, alpha = render_class_image(model, cam, probs)
        out[cam.name] = boxes_from_class_image(img, alpha, min_alpha, min_pixels)
    return out


def fuse_with_frame(real: Detections, partmap: Detections, conf: float = 0.25, iou: float = 0.5,
                    weight: float = 0.5) -> Detections:
    """The real frame's detections, plus the part map's boxes that no confident (``>= conf``) real
    box of the same class already covers (IoU below ``iou``), at ``weight`` times their score: the
    whole orbit adds the parts this frame's detector missed and never removes or moves a real box."""
    from ..boxes import box_iou

    if real.scores is None or partmap.scores is None:
        raise SatSplatError("fusion needs scored detections")
    keep = []
    for k in range(len(partmap)):
        same = (real.classes == partmap.classes[k]) & (real.scores >= conf)
        if not same.any() or box_iou(partmap.boxes[k:k + 1], real.boxes[same]).max() < iou:
            keep.append(k)
    add = partmap.subset(np.asarray(keep, dtype=np.int64))
    return Detections(np.concatenate([real.boxes, add.boxes]), np.concatenate([real.classes, add.classes]),
                      np.concatenate([real.scores, weight * add.scores]))
