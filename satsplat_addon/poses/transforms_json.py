"""NeRF / nerfstudio / instant-ngp ``transforms.json``: read and write.

Intrinsics come from ``fl_x``/``fl_y``/``cx``/``cy``/``w``/``h`` (nerfstudio, instant-ngp) or from
``camera_angle_x`` (``camera_angle_y``) of the original NeRF files, at the top level or overridden
per frame. Missing ``w``/``h`` are read from the image file. ``transform_matrix`` is the OpenGL
camera-to-world. nerfstudio's ``applied_transform`` (3x4, applied to the original COLMAP world)
is kept in ``PoseSet.metadata``; ``undo_applied_transform=True`` maps the poses back into that
original world (so they line up with a 3DGS model trained on the COLMAP data).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..cameras import Camera, camera_from_opengl_c2w, opengl_c2w
from ..errors import SatSplatError
from ..io.atomic import read_json, write_json
from ..io.images import image_with_stem
from .types import PoseSet, warn_distortion

DISTORTION_KEYS = ("k1", "k2", "k3", "k4", "p1", "p2")


def _image_size(path: Path) -> tuple[int, int]:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SatSplatError("no w/h in transforms.json and the image cannot be read to get its size", path)
    return img.shape[1], img.shape[0]


def _resolve_image(base: Path, file_path: str) -> Path:
    p = (base / file_path).resolve() if not Path(file_path).is_absolute() else Path(file_path)
    if p.suffix == "" and not p.exists():  # original NeRF synthetic: "./train/r_0" means r_0.png
        return image_with_stem(p) or p
    return p


def _intrinsics(meta: dict, frame: dict, image: Path, where: str) -> dict:
    get = lambda k: frame.get(k, meta.get(k))  # noqa: E731 - per-frame override
    w, h = get("w"), get("h")
    if w is None or h is None:
        w, h = _image_size(image)
    w, h = int(w), int(h)
    fx, fy = get("fl_x"), get("fl_y")
    if fx is None:
        ax = get("camera_angle_x")
        if ax is None:
            raise SatSplatError("no focal length: needs fl_x or camera_angle_x", where)
        fx = 0.5 * w / math.tan(0.5 * float(ax))
    if fy is None:
        ay = get("camera_angle_y")
        fy = 0.5 * h / math.tan(0.5 * float(ay)) if ay is not None else fx
    cx, cy = get("cx"), get("cy")
    return dict(fx=float(fx), fy=float(fy), cx=w / 2.0 if cx is None else float(cx),
                cy=h / 2.0 if cy is None else float(cy), width=w, height=h)


def read_transforms_json(path: str | Path, undo_applied_transform: bool = False) -> PoseSet:
    path = Path(path)
    meta = read_json(path)
    if not isinstance(meta, dict) or not isinstance(meta.get("frames"), list):
        raise SatSplatError("not a transforms.json: expected an object with a 'frames' list", path)
    if not meta["frames"]:
        raise SatSplatError("transforms.json has no frames", path)
    base = path.parent
    applied = None
    if "applied_transform" in meta:
        applied = np.asarray(meta["applied_transform"], dtype=np.float64)
        if applied.shape == (3, 4):
            applied = np.vstack([applied, [0, 0, 0, 1]])
        if applied.shape != (4, 4) or not np.all(np.isfinite(applied)):
            raise SatSplatError("applied_transform must be a finite 3x4 or 4x4 matrix", path)
    if any(float(meta.get(k, 0) or 0) != 0 for k in DISTORTION_KEYS):
        warn_distortion(path, str(meta.get("camera_model", "OPENCV")), "(k1/k2/p1/p2 set)")
    cams = []
    dirs = set()
    for i, fr in enumerate(meta["frames"]):
        where = f"{path} (frame {i})"
        if "transform_matrix" not in fr or "file_path" not in fr:
            raise SatSplatError("frame needs 'file_path' and 'transform_matrix'", where)
        image = _resolve_image(base, fr["file_path"])
        dirs.add(image.parent)
        try:
            c2w = np.asarray(fr["transform_matrix"], dtype=np.float64)
        except (TypeError, ValueError):
            raise SatSplatError("transform_matrix is not a numeric matrix", where) from None
        if undo_applied_transform and applied is not None:
            c2w = np.linalg.inv(applied) @ (c2w if c2w.shape == (4, 4) else np.vstack([c2w, [0, 0, 0, 1]]))
        try:
            cams.append(camera_from_opengl_c2w(c2w, name=image.name, **_intrinsics(meta, fr, image, where)))
        except SatSplatError as e:
            raise SatSplatError(str(e), where) from None
    image_dir = dirs.pop() if len(dirs) == 1 else None
    md = {"format": "transforms.json"}
    if applied is not None:
        md["applied_transform"] = applied.tolist()
        md["applied_transform_undone"] = bool(undo_applied_transform)
    return PoseSet(tuple(cams), path, image_dir, None, None, md)


def write_transforms_json(path: str | Path, cameras, image_dir: str = "images", extra: dict | None = None) -> Path:
    """Write cameras as a transforms.json readable by nerfstudio, instant-ngp and original-NeRF tools.

    Shared intrinsics go to the top level (with ``camera_angle_x`` too); differing ones per frame.
    ``file_path`` is ``<image_dir>/<camera.name>`` relative to the file.
    """
    cameras = list(cameras)
    if not cameras:
        raise SatSplatError("no cameras to write", path)

    def intr(c: Camera) -> dict:
        return {"fl_x": c.fx, "fl_y": c.fy, "cx": c.cx, "cy": c.cy, "w": c.width, "h": c.height}

    shared = intr(cameras[0])
    same = all(intr(c) == shared for c in cameras)
    out: dict = {"camera_model": "OPENCV"}
    if same:
        out.update(shared)
        out["camera_angle_x"] = cameras[0].fov_x
        out["camera_angle_y"] = cameras[0].fov_y
    out.update({k: 0.0 for k in ("k1", "k2", "p1", "p2")})
    frames = []
    for c in cameras:
        fr = {"file_path": f"{image_dir}/{c.name}" if image_dir else c.name,
              "transform_matrix": opengl_c2w(c).tolist()}
        if not same:
            fr.update(intr(c))
            fr["camera_angle_x"] = c.fov_x
        frames.append(fr)
    out["frames"] = frames
    if extra:
        out.update(extra)
    return write_json(path, out)
