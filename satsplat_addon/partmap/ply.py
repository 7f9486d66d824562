"""The labelled model on disk: a point cloud PLY with per-Gaussian class probabilities.

Binary little-endian vertices: ``x y z`` (float32, the Gaussians' means), ``red green blue``
(uchar: the colour of the most probable class, ``CLASS_COLORS``; grey for "none"), and
``prob_<class>`` for every class then ``prob_none`` (float32). Blender's PLY importer reads it
as a point cloud coloured by class; ``read_partmap_ply`` reads it back.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..detections import CLASSES
from ..errors import SatSplatError
from ..io.atomic import write_bytes

#: Display colours (RGB 0-255) of antenna, body, solar_panel, thruster, none.
CLASS_COLORS = np.array([[230, 60, 40], [60, 200, 80], [50, 110, 240], [250, 200, 30], [110, 110, 110]], np.uint8)
COLUMNS = [f"prob_{c}" for c in CLASSES] + ["prob_none"]


def write_partmap_ply(path: str | os.PathLike, means: np.ndarray, probs: np.ndarray) -> Path:
    means = np.asarray(means, dtype=np.float32).reshape(-1, 3)
    probs = np.asarray(probs, dtype=np.float32)
    if probs.shape != (len(means), len(COLUMNS)):
        raise SatSplatError(f"class probabilities must be ({len(means)}, {len(COLUMNS)}), got {probs.shape}")
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
                  + [(c, "<f4") for c in COLUMNS])
    rec = np.empty(len(means), dt)
    rec["x"], rec["y"], rec["z"] = means.T
    rgb = CLASS_COLORS[np.argmax(probs, axis=1)] if len(means) else np.zeros((0, 3), np.uint8)
    rec["red"], rec["green"], rec["blue"] = rgb.T
    for k, c in enumerate(COLUMNS):
        rec[c] = probs[:, k]
    props = "".join(f"property {'float' if dt[n] == np.float32 else 'uchar'} {n}\n" for n in dt.names)
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {len(means)}\n{props}end_header\n"
    return write_bytes(path, header.encode("ascii") + rec.tobytes())


def read_partmap_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """(means (N,3), probabilities (N, C + 1)) of a part-map PLY."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise SatSplatError(f"cannot read the part map: {e.strerror}", path) from None
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise SatSplatError("not a PLY file", path)
    lines = data[:end].decode("ascii", "replace").splitlines()
    try:
        n = int(next(ln.split()[2] for ln in lines if ln.startswith("element vertex")))
    except (StopIteration, ValueError, IndexError):
        raise SatSplatError("PLY without a vertex count", path) from None
    names = [ln.split()[2] for ln in lines if ln.startswith("property")]
    if names[:3] != ["x", "y", "z"] or any(c not in names for c in COLUMNS):
        raise SatSplatError(f"not a part-map PLY (needs x y z and {', '.join(COLUMNS)})", path)
    dt = np.dtype([(nm, "u1" if nm in ("red", "green", "blue") else "<f4") for nm in names])
    body = data[end + len(b"end_header\n"):]
    if len(body) != n * dt.itemsize:
        raise SatSplatError(f"PLY body holds {len(body) // dt.itemsize} vertices, the header says {n}", path)
    rec = np.frombuffer(body, dt)
    return np.stack([rec["x"], rec["y"], rec["z"]], 1).astype(np.float64), \
        np.stack([rec[c] for c in COLUMNS], 1).astype(np.float64)
