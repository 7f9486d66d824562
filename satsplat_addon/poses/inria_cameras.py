"""INRIA 3DGS ``cameras.json`` (written by its trainer next to the model): read.

Each entry: ``id``, ``img_name`` (no extension), ``width``, ``height``, ``position`` (camera
centre), ``rotation`` (camera-to-world rotation, OpenCV axes; INRIA's ``camera_to_JSON`` writes
the inverse of ``[R_w2c | t]``), ``fx``, ``fy``. The principal point is the image centre.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cameras import Camera, as_rotation
from ..errors import SatSplatError
from ..io.atomic import read_json
from ..io.images import image_with_stem
from .types import PoseSet


def _with_extension(name: str, image_dir) -> str:
    """INRIA stores image names without extension; find the file's real name when we can."""
    if image_dir is None or Path(name).suffix:
        return name
    found = image_with_stem(Path(image_dir) / name)
    return found.name if found else name


def read_inria_cameras(path: str | Path, image_dir: str | Path | None = None) -> PoseSet:
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, list) or not data:
        raise SatSplatError("not an INRIA cameras.json: expected a non-empty list of cameras", path)
    if image_dir is None and (path.parent / "images").is_dir():
        image_dir = path.parent / "images"
    cams = []
    for i, e in enumerate(sorted(data, key=lambda e: e.get("id", 0) if isinstance(e, dict) else 0)):
        where = f"{path} (entry {i})"
        try:
            w, h = int(e["width"]), int(e["height"])
            R_c2w = as_rotation(e["rotation"], "rotation", where)
            C = np.asarray(e["position"], dtype=np.float64).reshape(3)
            fx, fy = float(e["fx"]), float(e["fy"])
            name = _with_extension(str(e["img_name"]), image_dir)
        except (KeyError, TypeError, ValueError) as err:
            raise SatSplatError(f"camera entry is missing or has a bad field: {err}", where) from None
        R = R_c2w.T
        try:
            cams.append(Camera(fx, fy, w / 2.0, h / 2.0, w, h, R, -R @ C, name))
        except SatSplatError as err:
            raise SatSplatError(str(err), where) from None
    return PoseSet(tuple(cams), path, None if image_dir is None else Path(image_dir), None, None,
                   {"format": "inria-cameras.json"})
