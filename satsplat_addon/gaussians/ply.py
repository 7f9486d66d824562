"""Read and write 3DGS models in the INRIA ``point_cloud.ply`` layout.

The file is a binary PLY with one ``vertex`` element whose float properties are, in INRIA's
order, ``x y z nx ny nz f_dc_0..2 f_rest_0..(M-1) opacity scale_0..2 rot_0..3`` with
M = 3 * ((degree + 1)^2 - 1), channel-major (``f_rest_{c*K + k}`` is channel c, coefficient k).

Reading accepts what gsplat and nerfstudio export in the same layout: properties in any order,
normals absent, extra properties (colours, ...) ignored, float or double values, little- or
big-endian. Elements other than ``vertex`` are skipped. The vertex data is memory-mapped with a
structured dtype and copied once, block by block, straight into the output arrays.

Refused with a ``SatSplatError`` naming the file: not a PLY, ASCII PLY, a missing or unexpected
property set, list properties in the vertex element, zero Gaussians, a truncated file, NaN or
infinite values.

Writing produces exactly INRIA's layout (little-endian float32, normals zero) atomically.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from ..io.atomic import atomic_path
from ..io.ply import map_vertices, vertex_data
from .arrays import REST_COUNTS, GaussianArrays

_BLOCK = 1 << 16  # vertices copied per block

#: Property groups of the INRIA layout, in file order (f_rest sits between f_dc and opacity).
_GROUPS = {
    "means": ("x", "y", "z"),
    "f_dc": ("f_dc_0", "f_dc_1", "f_dc_2"),
    "opacity": ("opacity",),
    "log_scales": ("scale_0", "scale_1", "scale_2"),
    "quats": ("rot_0", "rot_1", "rot_2", "rot_3"),
}


def _rest_names(path: Path, names: set[str]) -> tuple[int, list[str]]:
    """(SH degree, f_rest property names in index order) from the declared properties."""
    indices = sorted(int(n[7:]) for n in names if re.fullmatch(r"f_rest_\d+", n))
    m = len(indices)
    if indices != list(range(m)):
        missing = sorted(set(range(max(indices) + 1)) - set(indices))
        raise SatSplatError(f"f_rest properties are not numbered 0..{m - 1}: missing "
                            f"{['f_rest_%d' % i for i in missing[:5]]}", path)
    for degree, k in REST_COUNTS.items():
        if 3 * k == m:
            return degree, [f"f_rest_{i}" for i in range(m)]
    raise SatSplatError(f"{m} f_rest properties match no SH degree 0..3 (expected 0, 9, 24 or 45)", path)


#: Larger log-scales overflow the renderer's float32 covariances (measured: blank at 25).
MAX_LOG_SCALE = 20.0


def read_ply_arrays(path: str | os.PathLike) -> GaussianArrays:
    """Read an INRIA-layout 3DGS ``.ply`` into float32 numpy arrays (no torch needed)."""
    path = Path(path)
    vd = vertex_data(path)
    names = set(vd.names)
    missing = [n for group in _GROUPS.values() for n in group if n not in names]
    if missing:
        raise SatSplatError(f"not a 3DGS model: vertex properties {missing} are missing "
                            f"(found {sorted(names)[:12]}{' ...' if len(names) > 12 else ''})", path)
    _, rest = _rest_names(path, names)
    n = vd.count
    if n == 0:
        raise SatSplatError("the model contains zero Gaussians", path)
    mm = map_vertices(vd, "Gaussians")
    k = len(rest) // 3
    out = {key: np.empty((n, len(group)), dtype=np.float32) for key, group in _GROUPS.items()}
    f_rest = np.empty((n, k, 3), dtype=np.float32)
    for start in range(0, n, _BLOCK):
        block = mm[start:start + _BLOCK]
        for key, group in _GROUPS.items():
            for j, name in enumerate(group):
                out[key][start:start + len(block), j] = block[name]
        for i, name in enumerate(rest):  # channel-major in the file
            f_rest[start:start + len(block), i % k, i // k] = block[name]
    del mm
    for key, group in _GROUPS.items():
        bad = ~np.isfinite(out[key])
        if bad.any():
            col = int(np.nonzero(bad.any(axis=0))[0][0])
            rows = np.nonzero(bad[:, col])[0]
            raise SatSplatError(f"property {group[col]!r} has {len(rows)} NaN or infinite values "
                                f"(first at Gaussian {int(rows[0])})", path)
    bad = ~np.isfinite(f_rest)
    if bad.any():
        g, kk, c = (int(v[0]) for v in np.nonzero(bad))
        raise SatSplatError(f"property 'f_rest_{c * k + kk}' has NaN or infinite values "
                            f"({int(bad.any(axis=(1, 2)).sum())} Gaussians affected, first {g})", path)
    big = out["log_scales"] > MAX_LOG_SCALE
    if big.any():
        raise SatSplatError(f"{int(big.any(axis=1).sum())} Gaussians have log-scales above {MAX_LOG_SCALE:g} "
                            f"(up to {float(out['log_scales'].max()):.4g}; e^{MAX_LOG_SCALE:g} is already "
                            f"{np.exp(MAX_LOG_SCALE):.1e} world units): they would render the model blank. "
                            "Are the scales stored linear instead of as natural logarithms?", path)
    return GaussianArrays(means=out["means"], f_dc=out["f_dc"], f_rest=f_rest, opacity=out["opacity"][:, 0],
                          log_scales=out["log_scales"], quats=out["quats"])


def read_ply(path: str | os.PathLike, dtype=None, device=None):
    """Read an INRIA-layout 3DGS ``.ply`` into a :class:`~.model.GaussianModel` (raw parameters;
    torch tensors of ``dtype``, default float32, on ``device``)."""
    import torch

    from .model import GaussianModel

    arrays = read_ply_arrays(path)
    model = GaussianModel(**{k: torch.from_numpy(v) for k, v in arrays.numpy().items()})
    dtype = torch.float32 if dtype is None else dtype
    return model if (dtype == torch.float32 and device is None) else model.to(device=device, dtype=dtype)


def ply_property_names(sh_degree: int) -> list[str]:
    """INRIA's vertex property order for a model of ``sh_degree``."""
    m = 3 * REST_COUNTS[sh_degree]
    return (["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"]
            + [f"f_rest_{i}" for i in range(m)] + ["opacity", "scale_0", "scale_1", "scale_2",
                                                   "rot_0", "rot_1", "rot_2", "rot_3"])


def write_ply(path: str | os.PathLike, model) -> Path:
    """Write ``model`` (a ``GaussianModel`` or :class:`GaussianArrays`) in INRIA's binary
    little-endian layout (float32, zero normals), atomically."""
    path = Path(path)
    if len(model) == 0:
        raise SatSplatError("refusing to write a model with zero Gaussians", path)
    arrays = model.numpy()
    names = ply_property_names(model.sh_degree)
    header = ("ply\nformat binary_little_endian 1.0\n" f"element vertex {len(model)}\n"
              + "".join(f"property float {name}\n" for name in names) + "end_header\n").encode("ascii")
    row = np.dtype([(name, "<f4") for name in names])
    k = arrays["f_rest"].shape[1]
    columns = {"x": ("means", 0), "y": ("means", 1), "z": ("means", 2), "opacity": ("opacity", None)}
    columns.update({f"f_dc_{i}": ("f_dc", i) for i in range(3)})
    columns.update({f"scale_{i}": ("log_scales", i) for i in range(3)})
    columns.update({f"rot_{i}": ("quats", i) for i in range(4)})
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header)
            for start in range(0, len(model), _BLOCK):
                stop = min(start + _BLOCK, len(model))
                block = np.zeros(stop - start, dtype=row)
                for name, (key, j) in columns.items():
                    a = arrays[key][start:stop]
                    block[name] = a if j is None else a[:, j]
                for i in range(3 * k):
                    block[f"f_rest_{i}"] = arrays["f_rest"][start:stop, i % k, i // k]
                block.tofile(f)
            f.flush()
            os.fsync(f.fileno())
    return path
