"""View-dependent colour from real spherical harmonics, degree 0..3, as INRIA evaluates it.

Constants and sign conventions follow INRIA's ``sh_utils.py`` / ``computeColorFromSH``:
the direction is the unit vector from the camera centre to the Gaussian's mean, and the
colour is ``max(SH(dir) + 0.5, 0)`` per channel.
"""

from __future__ import annotations

import torch

from .constants import SH_C0, SH_C1, SH_C2, SH_C3  # noqa: F401 (re-exported)


def sh_basis(dirs: torch.Tensor, degree: int) -> torch.Tensor:
    """(N, (degree+1)^2) real SH basis values (INRIA's signs) at unit directions (N, 3)."""
    x, y, z = dirs.unbind(-1)
    basis = [torch.full_like(x, SH_C0)]
    if degree > 0:
        basis += [-SH_C1 * y, SH_C1 * z, -SH_C1 * x]
    if degree > 1:
        xx, yy, zz, xy, yz, xz = x * x, y * y, z * z, x * y, y * z, x * z
        basis += [SH_C2[0] * xy, SH_C2[1] * yz, SH_C2[2] * (2 * zz - xx - yy), SH_C2[3] * xz, SH_C2[4] * (xx - yy)]
    if degree > 2:
        basis += [
            SH_C3[0] * y * (3 * xx - yy),
            SH_C3[1] * xy * z,
            SH_C3[2] * y * (4 * zz - xx - yy),
            SH_C3[3] * z * (2 * zz - 3 * xx - 3 * yy),
            SH_C3[4] * x * (4 * zz - xx - yy),
            SH_C3[5] * z * (xx - yy),
            SH_C3[6] * x * (xx - 3 * yy),
        ]
    return torch.stack(basis, dim=-1)


def sh_to_rgb(f_dc: torch.Tensor, f_rest: torch.Tensor, dirs: torch.Tensor, degree: int) -> torch.Tensor:
    """RGB (N, 3) = max(sum_k basis_k(dir) * coeff_k + 0.5, 0) using the first (degree+1)^2 coefficients.

    ``f_dc`` (N, 3), ``f_rest`` (N, K, 3) coefficient-major, ``dirs`` (N, 3) unit vectors.
    """
    basis = sh_basis(dirs, degree)
    rgb = basis[:, 0:1] * f_dc
    if degree > 0:
        m = (degree + 1) ** 2 - 1
        rgb = rgb + torch.einsum("nk,nkc->nc", basis[:, 1:], f_rest[:, :m])
    return torch.clamp_min(rgb + 0.5, 0.0)
