"""Image files: which files are images, PNG/JPEG read and atomic write through OpenCV; RGB float <-> uint8."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from .atomic import write_bytes

#: What the project reads as an image (OpenCV reads them all), compared case-insensitively.
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


def is_image(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in IMAGE_EXTENSIONS


def list_images(folder: str | os.PathLike, minimum: int = 1, what: str = "this") -> list[Path]:
    """Image files directly inside ``folder``, sorted by name; two files may not share a stem.

    Fewer than ``minimum`` is an error (``what`` names what needs them, e.g. "structure from motion").
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise SatSplatError("image folder not found", folder)
    files = sorted(p for p in folder.iterdir() if p.is_file() and is_image(p))
    if len(files) < max(minimum, 1):
        if minimum <= 1:
            raise SatSplatError(f"no images ({', '.join(IMAGE_EXTENSIONS)}) in this folder", folder)
        raise SatSplatError(f"{what} needs at least {minimum} images, found {len(files)}", folder)
    stems: dict[str, Path] = {}
    for p in files:
        if p.stem in stems:
            raise SatSplatError(f"{stems[p.stem].name} and {p.name} share a name; outputs would collide", folder)
        stems[p.stem] = p
    return files


def image_with_stem(path: str | os.PathLike) -> Path | None:
    """The existing file ``path`` + one of the image extensions (lower or upper case), or None."""
    path = Path(path)
    for ext in IMAGE_EXTENSIONS:
        for e in (ext, ext.upper()):
            candidate = path.with_name(path.name + e)
            if candidate.is_file():
                return candidate
    return None


def to_uint8(img: np.ndarray) -> np.ndarray:
    """Float image in [0,1] (or uint8) -> uint8, rounding to nearest."""
    img = np.asarray(img)
    if img.dtype == np.uint8:
        return img
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_image(path: str | os.PathLike, img: np.ndarray, alpha: np.ndarray | None = None) -> Path:
    """Write an RGB image (HxWx3, float in [0,1] or uint8), optionally with alpha (HxW), atomically."""
    import cv2

    rgb = to_uint8(img)
    if rgb.ndim == 2:
        bgr = rgb
    else:
        bgr = rgb[..., ::-1]
        if alpha is not None:
            bgr = np.concatenate([bgr, to_uint8(alpha)[..., None]], axis=2)
    ext = Path(path).suffix.lower() or ".png"
    ok, buf = cv2.imencode(ext, np.ascontiguousarray(bgr))
    if not ok:
        raise SatSplatError(f"OpenCV cannot encode an image as {ext}", path)
    return write_bytes(path, buf.tobytes())


def read_image(path: str | os.PathLike, with_alpha: bool = False):
    """Read an image as RGB float32 in [0,1] (HxWx3); with ``with_alpha`` also return alpha (HxW or None)."""
    import cv2

    p = Path(path)
    if p.is_dir():
        raise SatSplatError("is a folder, not an image file", path)
    if not p.exists():
        raise SatSplatError("image file not found", path)
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as e:
        raise SatSplatError(f"cannot read image: {e.strerror}", path) from None
    if data.size == 0:
        raise SatSplatError("the image file is empty (0 bytes)", path)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise SatSplatError("not a readable image (corrupt or unsupported format)", path)
    if img.dtype == np.uint16:
        img = (img / 257.0).astype(np.uint8)
    alpha = None
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    elif img.shape[2] == 4:
        alpha = img[..., 3].astype(np.float32) / 255.0
        img = img[..., :3]
    rgb = img[..., ::-1].astype(np.float32) / 255.0
    return (rgb, alpha) if with_alpha else rgb


def to_blender_pixels(rgb: np.ndarray, alpha: np.ndarray | None = None) -> np.ndarray:
    """An image (HxWx3 float in [0,1] or uint8; row 0 on top) as ``bpy.types.Image.pixels``:
    a flat float32 RGBA array whose first row is the image's BOTTOM row (Blender's convention).

    Values are copied as they are (uint8 / 255): load them into a 'Non-Color' image so that
    Blender shows the file's values without a view transform. ``alpha`` (HxW) defaults to 1.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] < 3:
        raise SatSplatError(f"expected an HxWx3 image, got shape {rgb.shape}")
    rgbf = rgb[..., :3].astype(np.float32) / 255.0 if rgb.dtype == np.uint8 else np.clip(rgb[..., :3], 0, 1)
    h, w = rgbf.shape[:2]
    out = np.empty((h, w, 4), np.float32)
    out[..., :3] = rgbf
    if alpha is None:
        out[..., 3] = 1.0
    else:
        a = np.asarray(alpha)
        if a.shape != (h, w):
            raise SatSplatError(f"alpha of shape {a.shape} does not match the {w}x{h} image")
        out[..., 3] = a.astype(np.float32) / 255.0 if a.dtype == np.uint8 else np.clip(a, 0, 1)
    return out[::-1].reshape(-1)


def from_blender_pixels(pixels, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`to_blender_pixels`: flat RGBA (bottom row first) -> (HxWx3 RGB, HxW alpha), row 0 on top."""
    a = np.asarray(pixels, dtype=np.float32)
    if a.size != width * height * 4:
        raise SatSplatError(f"{a.size} pixel values do not make a {width}x{height} RGBA image")
    img = a.reshape(height, width, 4)[::-1]
    return np.ascontiguousarray(img[..., :3]), np.ascontiguousarray(img[..., 3])
