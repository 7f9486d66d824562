"""Class evidence per Gaussian from the detections of many frames (the lifting step).

For every frame, the detections at or above ``conf`` paint a label per pixel (the smallest box
covering it wins, weighted by its score) and the "outside" mask (pixels in no box, weight 1). Each Gaussian's evidence for class ``c`` is the sum over frames
of its blending weight over mask ``c``; its evidence against is the same over the outside mask.
Frames without detections contribute evidence against only.

Refusals (``SatSplatError``): no camera named like the detections (a model and detections of
different scenes); no frame with a detection; a model of which no Gaussian is seen by any
camera; and detections that do not fall on the model (less than ``min_on_model`` of the
detected pixels rendered with alpha above 0.5: the model is of another scene, or another
frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cameras import Camera
from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..gaussians.model import GaussianModel
from ..io.progress import ProgressCallback, track
from ._weights import masked_weights


@dataclass(frozen=True)
class PartEvidence:
    classes: np.ndarray      # (N, C) weighted pixel evidence per class
    outside: np.ndarray      # (N,) weighted pixel evidence against (pixels in no box)
    frames: int              # frames lifted
    frames_with_boxes: int
    on_model: float          # fraction of the detected pixels the model covers (alpha > 0.5)

    def to_json(self) -> dict:
        return {"gaussians": int(len(self.outside)), "frames": self.frames, "frames_with_boxes": self.frames_with_boxes,
                "on_model": self.on_model, "seen": int(((self.classes.sum(1) + self.outside) > 0).sum())}


def box_masks(dets: Detections, width: int, height: int, conf: float, n_classes: int = len(CLASSES)) -> np.ndarray:
    """(C + 1, H, W): each pixel centre belongs to the smallest box covering it (a box inside a
    bigger one -- an antenna inside the body's box -- is the more specific label); mask ``c``
    holds that box's score where its class is ``c``; the last mask is 1 where no box covers."""
    scores = np.ones(len(dets)) if dets.scores is None else dets.scores
    keep = scores >= conf
    boxes, classes, scores = dets.boxes[keep], dets.classes[keep], scores[keep]
    label = np.full((height, width), -1, np.int64)
    value = np.zeros((height, width))
    xs, ys = np.arange(width) + 0.5, np.arange(height) + 0.5
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    for k in np.argsort(-area, kind="stable"):  # largest first: smaller boxes paint over
        x0, y0, x1, y1 = boxes[k]
        cx = (xs >= x0) & (xs < x1)
        cy = (ys >= y0) & (ys < y1)
        if 0 <= classes[k] < n_classes and cx.any() and cy.any():
            label[np.ix_(cy, cx)] = classes[k]
            value[np.ix_(cy, cx)] = scores[k]
    masks = np.zeros((n_classes + 1, height, width))
    for c in range(n_classes):
        masks[c] = np.where(label == c, value, 0.0)
    masks[n_classes] = (label < 0).astype(np.float64)
    return masks


def collect_evidence(model: GaussianModel, cameras: list[Camera], detections: dict[str, Detections],
                     conf: float = 0.25, min_on_model: float = 0.2, where=None,
                     progress: ProgressCallback | None = None) -> PartEvidence:
    """Lift ``detections`` ({camera name: Detections}) of ``cameras`` into ``model`` (module docstring)."""
    if not (0.0 <= conf <= 1.0):
        raise SatSplatError(f"confidence must be in [0, 1], got {conf}")
    cams = [c for c in cameras if c.name in detections]
    if not cams:
        raise SatSplatError("no camera is named like the detections: the model's scene and the detections' "
                            "frames differ", where)
    n, C = len(model), len(CLASSES)
    ev = np.zeros((n, C))
    out = np.zeros(n)
    with_boxes = 0
    det_pixels = on_pixels = 0.0
    for cam in track(cams, total=len(cams), desc="part map", callback=progress):
        masks = box_masks(detections[cam.name], cam.width, cam.height, conf, C)
        w, alpha = masked_weights(model, cam, masks)
        ev += w[:, :C]
        out += w[:, C]
        inside = masks[:C].max(axis=0) > 0
        if inside.any():
            with_boxes += 1
            det_pixels += inside.sum()
            on_pixels += (inside & (alpha > 0.5)).sum()
    if with_boxes == 0:
        raise SatSplatError(f"no frame has a detection at confidence >= {conf}: the part map has nothing to lift "
                            "(lower the confidence or check the detections)", where)
    if (ev.sum(1) + out).max() <= 0:
        raise SatSplatError("no Gaussian of the model is seen by any of these cameras (a model of another scene?)",
                            where)
    on_model = float(on_pixels / det_pixels)
    if on_model < min_on_model:
        raise SatSplatError(f"only {on_model:.0%} of the detected pixels fall on the model (alpha > 0.5): the model and "
                            "the detections seem to be of different scenes", where)
    return PartEvidence(ev, out, len(cams), with_boxes, on_model)
