"""A 3DGS model as plain numpy arrays, for the torch-free path (rendering inside Blender without torch).

:class:`GaussianArrays` holds the same six raw INRIA parameters as
:class:`~satsplat_addon.gaussians.model.GaussianModel`, with the same shapes and meanings
(docs/conventions.md, "Gaussians: the PLY layout"), as CPU numpy arrays of one float dtype.
:func:`~satsplat_addon.gaussians.ply.read_ply_arrays` reads one from a ``.ply`` and
:func:`~satsplat_addon.render.cpu_forward.render_arrays` renders it with the compiled
rasterizer; neither imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..errors import SatSplatError

#: Number of higher-order SH coefficients (per channel) for SH degree 0..3.
REST_COUNTS = {0: 0, 1: 3, 2: 8, 3: 15}


def sh_degree_of_rest_count(k: int, path=None) -> int:
    """SH degree whose (degree+1)^2 - 1 higher coefficients per channel equal ``k``."""
    for degree, count in REST_COUNTS.items():
        if count == k:
            return degree
    raise SatSplatError(f"{k} higher SH coefficients per channel match no SH degree 0..3 "
                        f"(expected one of {sorted(REST_COUNTS.values())})", path)


def check_shapes(kind: str, values: dict) -> None:
    """``SatSplatError`` unless the six parameters (arrays or tensors, by field name) have the
    shapes of the module docstring for one N; ``kind`` names the type in the message."""
    means = values["means"]
    n = means.shape[0] if len(means.shape) == 2 else -1
    expected = {"means": (n, 3), "f_dc": (n, 3), "opacity": (n,), "log_scales": (n, 3), "quats": (n, 4)}
    for name, shape in expected.items():
        got = tuple(values[name].shape)
        if got != shape or n < 0:
            raise SatSplatError(f"{kind}.{name} must have shape {shape}, got {got}")
    r = values["f_rest"]
    if len(r.shape) != 3 or r.shape[0] != n or r.shape[2] != 3:
        raise SatSplatError(f"{kind}.f_rest must have shape (N, K, 3), got {tuple(r.shape)}")
    sh_degree_of_rest_count(r.shape[1])


class GaussianFacts:
    """What both model types (numpy here, torch in :mod:`.model`) say of themselves."""

    def __len__(self) -> int:
        return int(self.means.shape[0])

    @property
    def sh_degree(self) -> int:
        return sh_degree_of_rest_count(self.f_rest.shape[1])


@dataclass(eq=False)
class GaussianArrays(GaussianFacts):
    """Raw INRIA 3DGS parameters as numpy arrays: means (N, 3), f_dc (N, 3), f_rest (N, K, 3)
    coefficient-major, opacity (N,) logits, log_scales (N, 3), quats (N, 4) w, x, y, z."""

    means: np.ndarray
    f_dc: np.ndarray
    f_rest: np.ndarray
    opacity: np.ndarray
    log_scales: np.ndarray
    quats: np.ndarray

    def __post_init__(self) -> None:
        values = self.numpy()
        for name, value in values.items():
            if not isinstance(value, np.ndarray):
                raise SatSplatError(f"GaussianArrays.{name} must be a numpy array, got {type(value).__name__}")
        check_shapes("GaussianArrays", values)
        dtypes = {v.dtype for v in values.values()}
        if len(dtypes) != 1 or next(iter(dtypes)) not in (np.float32, np.float64):
            raise SatSplatError(f"GaussianArrays must share one dtype, float32 or float64; got {sorted(map(str, dtypes))}")

    @property
    def dtype(self) -> np.dtype:
        return self.means.dtype

    def numpy(self) -> dict[str, np.ndarray]:
        """The six arrays by field name (the same keys as ``GaussianModel.numpy()``)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
