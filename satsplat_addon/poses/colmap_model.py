"""COLMAP sparse models: the camera models, a plain text and binary reader, a text writer.

A model is read into plain data (``ColmapModel``) and converted to a ``PoseSet``. The plain
readers check the structure as they go (a truncated or malformed file names the file, the
line or byte offset, and the problem), so they are the default; ``pycolmap_io`` reads the
same through pycolmap and writes binary models.
"""

from __future__ import annotations


import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..cameras.rotations import quat_to_rotmat, rotmat_to_quat
from ..errors import SatSplatError
from ..io.atomic import write_text
from .types import PoseSet, warn_distortion

# name -> (binary model id, parameter names); the first parameters are always the pinhole part.
CAMERA_MODELS: dict[str, tuple[int, tuple[str, ...]]] = {
    "SIMPLE_PINHOLE": (0, ("f", "cx", "cy")),
    "PINHOLE": (1, ("fx", "fy", "cx", "cy")),
    "SIMPLE_RADIAL": (2, ("f", "cx", "cy", "k")),
    "RADIAL": (3, ("f", "cx", "cy", "k1", "k2")),
    "OPENCV": (4, ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")),
    "OPENCV_FISHEYE": (5, ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")),
    "FULL_OPENCV": (6, ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")),
    "FOV": (7, ("fx", "fy", "cx", "cy", "omega")),
    "SIMPLE_RADIAL_FISHEYE": (8, ("f", "cx", "cy", "k")),
    "RADIAL_FISHEYE": (9, ("f", "cx", "cy", "k1", "k2")),
    "THIN_PRISM_FISHEYE": (10, ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "sx1", "sy1")),
    "RAD_TAN_THIN_PRISM_FISHEYE": (11, ("fx", "fy", "cx", "cy", "k0", "k1", "k2", "k3", "k4", "k5",
                                        "p0", "p1", "s0", "s1", "s2", "s3")),
}
MODEL_BY_ID = {mid: name for name, (mid, _) in CAMERA_MODELS.items()}
PINHOLE_MODELS = ("SIMPLE_PINHOLE", "PINHOLE")


@dataclass
class ColmapCamera:
    camera_id: int
    model: str
    width: int
    height: int
    params: tuple[float, ...]

    def pinhole(self) -> tuple[float, float, float, float]:
        names = CAMERA_MODELS[self.model][1]
        p = dict(zip(names, self.params))
        fx = p.get("fx", p.get("f"))
        fy = p.get("fy", p.get("f"))
        return fx, fy, p["cx"], p["cy"]

    def has_distortion(self) -> bool:
        return self.model not in PINHOLE_MODELS and any(abs(v) > 0 for v in self.params[len(self.pinhole_names()):])

    def pinhole_names(self) -> tuple[str, ...]:
        return tuple(n for n in CAMERA_MODELS[self.model][1] if n in ("f", "fx", "fy", "cx", "cy"))


@dataclass
class ColmapImage:
    image_id: int
    qvec: np.ndarray  # w, x, y, z (world-to-camera)
    tvec: np.ndarray
    camera_id: int
    name: str


@dataclass
class ColmapModel:
    cameras: dict[int, ColmapCamera] = field(default_factory=dict)
    images: list[ColmapImage] = field(default_factory=list)
    points_xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    points_rgb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint8))


def _check_model_name(model: str, where) -> None:
    if model not in CAMERA_MODELS:
        raise SatSplatError(f"unknown COLMAP camera model {model!r} (known: {', '.join(CAMERA_MODELS)})", where)


# ------------------------------------------------------------------------------------ text
def _data_lines(path: Path):
    """Yield (line number, stripped line) of a COLMAP text file, comments and blanks skipped."""
    try:
        text = path.read_text()
    except OSError as e:
        raise SatSplatError(f"cannot read: {e.strerror}", path) from None
    except UnicodeDecodeError:
        raise SatSplatError("not a text file (is this a binary model named .txt?)", path) from None
    lines = text.splitlines()
    if text and text[-1] not in "\r\n" and lines[-1].strip() and not lines[-1].lstrip().startswith("#"):
        raise SatSplatError(f"the last line ({lines[-1][-40:]!r}) has no newline: the file looks truncated "
                            "(add the newline if the line is complete)", f"{path}:{len(lines)}")
    return lines


def read_cameras_text(path: Path) -> dict[int, ColmapCamera]:
    cams: dict[int, ColmapCamera] = {}
    for no, raw in enumerate(_data_lines(path), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        where = f"{path}:{no}"
        try:
            cid, model, w, h = int(parts[0]), parts[1], int(parts[2]), int(parts[3])
            params = tuple(float(v) for v in parts[4:])
        except (IndexError, ValueError):
            raise SatSplatError(f"malformed camera line {line!r}", where) from None
        _check_model_name(model, where)
        want = len(CAMERA_MODELS[model][1])
        if len(params) != want:
            raise SatSplatError(f"camera model {model} needs {want} parameters, got {len(params)}", where)
        cams[cid] = ColmapCamera(cid, model, w, h, params)
    return cams


def read_images_text(path: Path) -> list[ColmapImage]:
    """COLMAP's rule: after an image line, the very next line is its POINTS2D line (maybe empty)."""
    lines = _data_lines(path)
    images: list[ColmapImage] = []
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        no = i + 1
        i += 1
        if not line or line.startswith("#"):
            continue
        parts = line.split(maxsplit=9)
        try:
            iid = int(parts[0])
            q = np.array([float(v) for v in parts[1:5]])
            t = np.array([float(v) for v in parts[5:8]])
            cid = int(parts[8])
            name = parts[9].strip()
        except (IndexError, ValueError):
            raise SatSplatError(f"malformed image line {line!r}", f"{path}:{no}") from None
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
            raise SatSplatError(f"image {name!r} has a NaN or infinite pose", f"{path}:{no}")
        if i < len(lines) and len(lines[i].split()) % 3:
            raise SatSplatError(f"the POINTS2D line of image {name!r} is not (x, y, point id) triples "
                                "(truncated or damaged)", f"{path}:{i + 1}")
        images.append(ColmapImage(iid, q, t, cid, name))
        i += 1  # skip the POINTS2D line
    return images



def read_points3d_text(path: Path) -> tuple[np.ndarray, np.ndarray]:
    xyz, rgb = [], []
    for no, raw in enumerate(_data_lines(path), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            xyz.append([float(v) for v in parts[1:4]])
            rgb.append([int(v) for v in parts[4:7]])
        except ValueError:
            raise SatSplatError(f"malformed 3D point line {line[:80]!r}", f"{path}:{no}") from None
        if len(xyz[-1]) != 3 or len(rgb[-1]) != 3:
            raise SatSplatError(f"malformed 3D point line {line[:80]!r}", f"{path}:{no}")
    return np.array(xyz, dtype=np.float64).reshape(-1, 3), np.array(rgb, dtype=np.uint8).reshape(-1, 3)


# ------------------------------------------------------------------------------------ binary
class _Reader:
    def __init__(self, path: Path):
        self.path = path
        try:
            self.data = path.read_bytes()
        except OSError as e:
            raise SatSplatError(f"cannot read: {e.strerror}", path) from None
        self.pos = 0

    def take(self, fmt: str):
        fmt = "<" + fmt
        size = struct.calcsize(fmt)
        if self.pos + size > len(self.data):
            raise SatSplatError(f"truncated COLMAP binary file (needed {size} bytes at offset {self.pos}, "
                                f"file has {len(self.data)})", self.path)
        out = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return out

    def count(self, item_size_min: int) -> int:
        (n,) = self.take("Q")
        if n * item_size_min > len(self.data) - self.pos:
            raise SatSplatError(f"truncated or corrupt COLMAP binary file (declares {n} records)", self.path)
        return n

    def skip(self, nbytes: int) -> None:
        if self.pos + nbytes > len(self.data):
            raise SatSplatError(f"truncated COLMAP binary file (needed {nbytes} bytes at offset {self.pos}, "
                                f"file has {len(self.data)})", self.path)
        self.pos += nbytes

    def cstring(self) -> str:
        end = self.data.find(b"\0", self.pos)
        if end < 0:
            raise SatSplatError("truncated COLMAP binary file (unterminated image name)", self.path)
        s = self.data[self.pos:end].decode("utf-8", errors="replace")
        self.pos = end + 1
        return s

    def done(self) -> None:
        if self.pos != len(self.data):
            raise SatSplatError(f"corrupt COLMAP binary file ({len(self.data) - self.pos} trailing bytes)", self.path)


def read_cameras_binary(path: Path) -> dict[int, ColmapCamera]:
    r = _Reader(path)
    cams = {}
    for _ in range(r.count(24)):
        cid, mid, w, h = r.take("iiQQ")
        if mid not in MODEL_BY_ID:
            raise SatSplatError(f"unknown COLMAP camera model id {mid}", path)
        model = MODEL_BY_ID[mid]
        params = r.take("d" * len(CAMERA_MODELS[model][1]))
        cams[cid] = ColmapCamera(cid, model, w, h, tuple(params))
    r.done()
    return cams


def read_images_binary(path: Path) -> list[ColmapImage]:
    r = _Reader(path)
    images = []
    for _ in range(r.count(64 + 9)):
        vals = r.take("idddddddi")
        name = r.cstring()
        (n2d,) = r.take("Q")
        r.skip(24 * n2d)  # POINTS2D: x, y (double), point3D id (int64)
        q, t = np.array(vals[1:5]), np.array(vals[5:8])
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t))):
            raise SatSplatError(f"image {name!r} has a NaN or infinite pose", path)
        images.append(ColmapImage(vals[0], q, t, vals[8], name))
    r.done()
    return images


def read_points3d_binary(path: Path) -> tuple[np.ndarray, np.ndarray]:
    r = _Reader(path)
    n = r.count(43 + 8)
    xyz = np.zeros((n, 3))
    rgb = np.zeros((n, 3), np.uint8)
    for k in range(n):
        vals = r.take("QdddBBBd")
        xyz[k], rgb[k] = vals[1:4], vals[4:7]
        (tl,) = r.take("Q")
        r.skip(8 * tl)  # TRACK: image id, point2D index (int32 each)
    r.done()
    return xyz, rgb


# ------------------------------------------------------------------------------------ model
def find_model_files(folder: Path) -> tuple[str, dict[str, Path]] | None:
    """('text'|'binary', {cameras, images, points3D}) when ``folder`` holds a COLMAP model."""
    for ext, kind in ((".bin", "binary"), (".txt", "text")):
        files = {k: folder / f"{k}{ext}" for k in ("cameras", "images", "points3D")}
        if files["cameras"].exists() and files["images"].exists():
            return kind, files
    return None


def read_colmap_plain(folder: str | Path) -> ColmapModel:
    folder = Path(folder)
    found = find_model_files(folder)
    if found is None:
        raise SatSplatError("no COLMAP model here (expected cameras.txt/images.txt or cameras.bin/images.bin)", folder)
    kind, files = found
    model = ColmapModel()
    if kind == "text":
        model.cameras = read_cameras_text(files["cameras"])
        model.images = read_images_text(files["images"])
        if files["points3D"].exists():
            model.points_xyz, model.points_rgb = read_points3d_text(files["points3D"])
    else:
        model.cameras = read_cameras_binary(files["cameras"])
        model.images = read_images_binary(files["images"])
        if files["points3D"].exists():
            model.points_xyz, model.points_rgb = read_points3d_binary(files["points3D"])
    return model


def model_to_poseset(model: ColmapModel, folder: Path, image_dir: Path | None = None) -> PoseSet:
    if not model.images:
        raise SatSplatError("the COLMAP model has no registered images", folder)
    warned = set()
    cams = []
    for im in sorted(model.images, key=lambda im: im.image_id):
        cc = model.cameras.get(im.camera_id)
        if cc is None:
            raise SatSplatError(f"image {im.name!r} refers to camera {im.camera_id}, which is not in the model", folder)
        if cc.has_distortion() and cc.model not in warned:
            warned.add(cc.model)
            warn_distortion(folder, cc.model)
        fx, fy, cx, cy = cc.pinhole()
        try:
            R = quat_to_rotmat(im.qvec)
            cams.append(Camera(fx, fy, cx, cy, cc.width, cc.height, R, im.tvec, im.name))
        except SatSplatError as e:
            raise SatSplatError(f"image {im.name!r}: {e}", folder) from None
    xyz = model.points_xyz if len(model.points_xyz) else None
    rgb = model.points_rgb if len(model.points_xyz) else None
    return PoseSet(tuple(cams), folder, image_dir, xyz, rgb, {"format": "colmap"})


# ------------------------------------------------------------------------------------ writing
def poseset_to_model(cameras, points_xyz=None, points_rgb=None) -> ColmapModel:
    """Cameras -> a COLMAP model with one PINHOLE camera per distinct set of intrinsics."""
    model = ColmapModel()
    ids: dict[tuple, int] = {}
    for i, cam in enumerate(cameras, 1):
        key = (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy)
        if key not in ids:
            ids[key] = len(ids) + 1
            model.cameras[ids[key]] = ColmapCamera(ids[key], "PINHOLE", cam.width, cam.height, key[2:])
        name = cam.name or f"image_{i:05d}.png"
        model.images.append(ColmapImage(i, rotmat_to_quat(cam.R), np.array(cam.t), ids[key], name))
    if points_xyz is not None:
        model.points_xyz = np.asarray(points_xyz, dtype=np.float64).reshape(-1, 3)
        model.points_rgb = (np.full((len(model.points_xyz), 3), 128, np.uint8) if points_rgb is None
                            else np.asarray(points_rgb, dtype=np.uint8).reshape(-1, 3))
    return model


def _g(v: float) -> str:
    return repr(float(v))


def write_colmap_text(folder: str | Path, cameras, points_xyz=None, points_rgb=None) -> Path:
    """Write ``cameras.txt``, ``images.txt`` (empty POINTS2D lines) and ``points3D.txt`` atomically."""
    folder = Path(folder)
    model = poseset_to_model(cameras, points_xyz, points_rgb)
    cam_lines = ["# Camera list with one line of data per camera:",
                 "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
                 f"# Number of cameras: {len(model.cameras)}"]
    for c in model.cameras.values():
        cam_lines.append(" ".join([str(c.camera_id), c.model, str(c.width), str(c.height), *map(_g, c.params)]))
    img_lines = ["# Image list with two lines of data per image:",
                 "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
                 "#   POINTS2D[] as (X, Y, POINT3D_ID)",
                 f"# Number of images: {len(model.images)}"]
    for im in model.images:
        img_lines.append(" ".join([str(im.image_id), *map(_g, im.qvec), *map(_g, im.tvec), str(im.camera_id), im.name]))
        img_lines.append("")
    pt_lines = ["# 3D point list with one line of data per point:",
                "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)",
                f"# Number of points: {len(model.points_xyz)}"]
    for k, (p, c) in enumerate(zip(model.points_xyz, model.points_rgb), 1):
        pt_lines.append(f"{k} {_g(p[0])} {_g(p[1])} {_g(p[2])} {int(c[0])} {int(c[1])} {int(c[2])} 0")
    write_text(folder / "cameras.txt", "\n".join(cam_lines) + "\n")
    write_text(folder / "images.txt", "\n".join(img_lines) + "\n")
    write_text(folder / "points3D.txt", "\n".join(pt_lines) + "\n")
    return folder
