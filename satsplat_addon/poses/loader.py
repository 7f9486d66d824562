"""One entry point for every pose source: ``load_poses(path)``.

``path`` may be a scene folder (docs/conventions.md, "A scene on disk": ``sparse/0`` preferred, else
``transforms.json``), a COLMAP model folder (text or binary), a ``transforms*.json`` file, or an
INRIA ``cameras.json``. The format is recognised from the folder's files or the JSON's shape.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import SatSplatError
from ..io.atomic import read_json
from .colmap_model import find_model_files, model_to_poseset, read_colmap_plain
from .inria_cameras import read_inria_cameras
from .transforms_json import read_transforms_json
from .types import PoseSet


def read_colmap(folder: str | Path, image_dir: str | Path | None = None, backend: str = "plain") -> PoseSet:
    """A COLMAP model folder -> PoseSet. ``backend``: 'plain' (default, validating) or 'pycolmap'."""
    folder = Path(folder)
    if backend == "pycolmap":
        from .pycolmap_io import read_colmap_pycolmap

        model = read_colmap_pycolmap(folder)
    elif backend == "plain":
        model = read_colmap_plain(folder)
    else:
        raise SatSplatError(f"unknown COLMAP backend {backend!r} (plain or pycolmap)")
    if image_dir is None:
        # scene/sparse/0 -> scene/images ; model/ -> model/../images
        for cand in (folder.parent.parent / "images", folder.parent / "images", folder / "images"):
            if cand.is_dir():
                image_dir = cand
                break
    return model_to_poseset(model, folder, None if image_dir is None else Path(image_dir))


def load_poses(path: str | Path, **kwargs) -> PoseSet:
    path = Path(path)
    if not path.exists():
        raise SatSplatError("no such file or folder", path)
    if path.is_dir():
        for cand in (path / "sparse" / "0", path / "sparse", path):
            if cand.is_dir() and find_model_files(cand):
                return read_colmap(cand, **kwargs)
        for name in ("transforms.json", "cameras.json"):
            if (path / name).exists():
                return load_poses(path / name, **kwargs)
        raise SatSplatError("no poses found: expected sparse/0 (COLMAP), transforms.json or cameras.json", path)
    if path.suffix.lower() != ".json":
        if path.name in ("cameras.txt", "images.txt", "cameras.bin", "images.bin"):
            return read_colmap(path.parent, **kwargs)
        raise SatSplatError("unrecognised pose file (expected a COLMAP model, transforms.json or cameras.json)", path)
    if isinstance(read_json(path), list):
        return read_inria_cameras(path, **kwargs)
    return read_transforms_json(path, **kwargs)
