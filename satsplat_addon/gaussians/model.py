"""The 3DGS model: raw INRIA parameters as torch tensors (docs/conventions.md, "Gaussians: the PLY layout").

``GaussianModel`` holds exactly what an INRIA ``point_cloud.ply`` stores, before activation:

* ``means``      (N, 3)    world positions
* ``f_dc``       (N, 3)    SH degree-0 coefficient per colour channel
* ``f_rest``     (N, K, 3) higher SH coefficients, coefficient-major in memory (INRIA's
  ``_features_rest`` layout); K = (degree + 1)^2 - 1 in {0, 3, 8, 15}. The PLY file stores
  them channel-major (``f_rest_{c*K + k}``); :mod:`.ply` converts.
* ``opacity``    (N,)      opacity logits (activation: sigmoid)
* ``log_scales`` (N, 3)    log standard deviations along the Gaussian's axes (activation: exp)
* ``quats``      (N, 4)    rotations as quaternions w, x, y, z, not necessarily unit length
  (activation: normalise)

The tensors may live on any device and may require grad (the trainer passes its parameters);
the renderer computes in their dtype on their device.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch

from ..errors import SatSplatError
from .arrays import REST_COUNTS, GaussianFacts, check_shapes, sh_degree_of_rest_count  # noqa: F401 (re-exported)


@dataclass(eq=False)
class GaussianModel(GaussianFacts):
    """Raw INRIA 3DGS parameters (see the module docstring for shapes and activations)."""

    means: torch.Tensor
    f_dc: torch.Tensor
    f_rest: torch.Tensor
    opacity: torch.Tensor
    log_scales: torch.Tensor
    quats: torch.Tensor

    def __post_init__(self) -> None:
        for name, value in self.tensors().items():
            if not torch.is_tensor(value):
                raise SatSplatError(f"GaussianModel.{name} must be a torch tensor, got {type(value).__name__}")
        check_shapes("GaussianModel", self.tensors())
        dtypes = {getattr(self, f.name).dtype for f in fields(self)}
        devices = {getattr(self, f.name).device for f in fields(self)}
        if len(dtypes) != 1 or not next(iter(dtypes)).is_floating_point:
            raise SatSplatError(f"GaussianModel tensors must share one floating dtype, got {sorted(map(str, dtypes))}")
        if len(devices) != 1:
            raise SatSplatError(f"GaussianModel tensors must live on one device, got {sorted(map(str, devices))}")

    # ----------------------------------------------------------------- facts (and GaussianFacts')
    @property
    def device(self) -> torch.device:
        return self.means.device

    @property
    def dtype(self) -> torch.dtype:
        return self.means.dtype

    def tensors(self) -> dict[str, torch.Tensor]:
        """The six parameter tensors by field name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ----------------------------------------------------------------- conversions
    def to(self, device=None, dtype: torch.dtype | None = None) -> "GaussianModel":
        return GaussianModel(**{k: v.to(device=device, dtype=dtype) for k, v in self.tensors().items()})

    def detach(self) -> "GaussianModel":
        return GaussianModel(**{k: v.detach() for k, v in self.tensors().items()})

    def numpy(self) -> dict[str, np.ndarray]:
        """The parameters as CPU numpy arrays (same layout as the tensors)."""
        return {k: v.detach().cpu().numpy() for k, v in self.tensors().items()}

    @classmethod
    def from_numpy(cls, *, means, f_dc, f_rest=None, opacity, log_scales, quats, dtype=torch.float32,
                   device=None) -> "GaussianModel":
        """Build a model from arrays; ``f_rest`` may be omitted (SH degree 0)."""
        means = np.asarray(means)
        if f_rest is None:
            f_rest = np.zeros((means.shape[0], 0, 3))

        def t(a):
            return torch.as_tensor(np.asarray(a), dtype=dtype, device=device)

        return cls(means=t(means), f_dc=t(f_dc), f_rest=t(f_rest), opacity=t(opacity),
                   log_scales=t(log_scales), quats=t(quats))

    def check_finite(self, path=None) -> None:
        """Raise ``SatSplatError`` naming the first parameter with NaN or infinite values."""
        for name, value in self.tensors().items():
            bad = ~torch.isfinite(value.detach())
            if bool(bad.any()):
                rows = bad.reshape(bad.shape[0], -1).any(dim=1)
                first = int(torch.nonzero(rows)[0, 0])
                raise SatSplatError(f"{name} has NaN or infinite values in {int(rows.sum())} Gaussians "
                                    f"(first: Gaussian {first})", path)
