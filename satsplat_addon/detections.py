"""Detections and ground truth for one image (docs/conventions.md, "Classes and detections").

``boxes`` (N,4) float xyxy in pixels of the original image, ``scores`` (N,), ``classes`` (N,)
int. Ground truth is the same without scores (``scores is None``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SatSplatError

#: Class ids 0..3, in the order of the Web Satellite Dataset (the paper's detector maps 1:1).
CLASSES: tuple[str, ...] = ("antenna", "body", "solar_panel", "thruster")
CLASS_ID = {name: i for i, name in enumerate(CLASSES)}


@dataclass(frozen=True, eq=False)
class Detections:
    boxes: np.ndarray
    classes: np.ndarray
    scores: np.ndarray | None = None

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        classes = np.asarray(self.classes).reshape(-1)
        if classes.size and not np.all(np.equal(np.mod(classes, 1), 0)):
            raise SatSplatError("class ids must be integers")
        classes = classes.astype(np.int64)
        if len(classes) != len(boxes):
            raise SatSplatError(f"{len(boxes)} boxes but {len(classes)} class ids")
        if not np.all(np.isfinite(boxes)):
            raise SatSplatError("detection boxes contain NaN or infinite values")
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "classes", classes)
        if self.scores is not None:
            scores = np.asarray(self.scores, dtype=np.float64).reshape(-1)
            if len(scores) != len(boxes):
                raise SatSplatError(f"{len(boxes)} boxes but {len(scores)} scores")
            if not np.all(np.isfinite(scores)):
                raise SatSplatError("detection scores contain NaN or infinite values")
            object.__setattr__(self, "scores", scores)

    def __len__(self) -> int:
        return len(self.boxes)

    @classmethod
    def empty(cls, with_scores: bool = True) -> "Detections":
        return cls(np.zeros((0, 4)), np.zeros(0, np.int64), np.zeros(0) if with_scores else None)

    def subset(self, index) -> "Detections":
        return Detections(self.boxes[index], self.classes[index], None if self.scores is None else self.scores[index])

    def to_json(self) -> dict:
        d = {"boxes": self.boxes.tolist(), "classes": self.classes.tolist()}
        if self.scores is not None:
            d["scores"] = self.scores.tolist()
        return d

    @classmethod
    def from_json(cls, d: dict) -> "Detections":
        try:
            return cls(np.asarray(d["boxes"], dtype=np.float64).reshape(-1, 4), d["classes"], d.get("scores"))
        except (KeyError, TypeError, ValueError) as e:
            raise SatSplatError(f"malformed detections record: {e}") from None
