"""YOLO txt labels: one line per object, ``class cx cy w h`` normalised to [0, 1] by the image size.

Predictions carry a sixth column, the score. An empty file means "no objects". Boxes are
converted to/from the project's pixel xyxy ``Detections`` with the image width and height.
Also the ultralytics dataset file (``data.yaml``) that points at such labels.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..io.atomic import write_text


def _require_size(width: float, height: float, path) -> None:
    if not (np.isfinite(width) and np.isfinite(height) and width > 0 and height > 0):
        raise SatSplatError(f"image size must be positive to convert YOLO boxes, got {width}x{height}", path)


def parse_yolo(text: str, width: float, height: float, path: str | os.PathLike | None = None) -> Detections:
    """Parse YOLO txt ``text`` into pixel-space ``Detections`` (with scores iff every line has 6 columns)."""
    _require_size(width, height, path)
    rows = []
    ncols = None
    for lineno, line in enumerate(text.splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) not in (5, 6):
            raise SatSplatError(f"line {lineno}: expected 'class cx cy w h [score]', got {len(fields)} fields", path)
        if ncols is not None and len(fields) != ncols:
            raise SatSplatError(f"line {lineno}: {len(fields)} fields where earlier lines have {ncols}", path)
        ncols = len(fields)
        try:
            values = [float(v) for v in fields]
        except ValueError:
            raise SatSplatError(f"line {lineno}: not a number in {line.strip()!r}", path) from None
        if not all(np.isfinite(values)):
            raise SatSplatError(f"line {lineno}: NaN or infinite value", path)
        if values[0] < 0 or values[0] != int(values[0]):
            raise SatSplatError(f"line {lineno}: class id must be a non-negative integer, got {fields[0]}", path)
        if values[3] < 0 or values[4] < 0:
            raise SatSplatError(f"line {lineno}: negative box width or height", path)
        rows.append(values)
    if not rows:
        return Detections.empty(with_scores=False)
    a = np.asarray(rows, dtype=np.float64)
    cx, cy, w, h = a[:, 1] * width, a[:, 2] * height, a[:, 3] * width, a[:, 4] * height
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
    return Detections(boxes, a[:, 0].astype(np.int64), a[:, 5] if ncols == 6 else None)


def read_yolo(path: str | os.PathLike, width: float, height: float) -> Detections:
    """Read one YOLO txt file (see :func:`parse_yolo`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise SatSplatError(f"cannot read YOLO label file: {e.strerror}", path) from None
    except UnicodeDecodeError:
        raise SatSplatError("YOLO label file is not UTF-8 text", path) from None
    return parse_yolo(text, width, height, path)


def format_yolo(dets: Detections, width: float, height: float, with_scores: bool | None = None) -> str:
    """YOLO txt text of ``dets``; a score column is written when ``dets`` has scores (or as asked)."""
    _require_size(width, height, None)
    with_scores = dets.scores is not None if with_scores is None else with_scores
    if with_scores and dets.scores is None:
        raise SatSplatError("cannot write a score column for ground truth without scores")
    b = dets.boxes
    cx, cy = (b[:, 0] + b[:, 2]) / 2 / width, (b[:, 1] + b[:, 3]) / 2 / height
    w, h = (b[:, 2] - b[:, 0]) / width, (b[:, 3] - b[:, 1]) / height
    lines = []
    for i in range(len(dets)):
        line = f"{dets.classes[i]} {cx[i]:.6f} {cy[i]:.6f} {w[i]:.6f} {h[i]:.6f}"
        if with_scores:
            line += f" {dets.scores[i]:.6f}"
        lines.append(line)
    return "".join(line + "\n" for line in lines)


def write_yolo(path: str | os.PathLike, dets: Detections, width: float, height: float,
               with_scores: bool | None = None) -> Path:
    """Write ``dets`` as a YOLO txt file atomically."""
    return write_text(path, format_yolo(dets, width, height, with_scores))


def write_data_yaml(path: str | os.PathLike, root: str | os.PathLike, splits: dict[str, str],
                    names: Sequence[str] = CLASSES) -> Path:
    """An ultralytics dataset file: ``path`` (the dataset root), one key per split, ``names`` by id."""
    def q(s) -> str:
        s = str(s)
        return "'" + s.replace("'", "''") + "'"

    lines = [f"path: {q(Path(root).resolve())}"]
    lines += [f"{split}: {q(rel)}" for split, rel in splits.items()]
    lines.append(f"nc: {len(names)}")
    lines.append("names:")
    lines += [f"  {i}: {q(n)}" for i, n in enumerate(names)]
    return write_text(path, "\n".join(lines) + "\n")
