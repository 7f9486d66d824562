"""INRIA's per-Gaussian preprocessing: cull, project, EWA covariance, screen radius, tile rectangle.

Conventions (docs/conventions.md, "Cameras" and "Rendering"):

* The camera is the project's (OpenCV axes, ``x_cam = R X + t``). INRIA's rasterizer puts pixel
  centres on integer coordinates, the project's camera (COLMAP) at ``i + 0.5``. Everything on the
  screen here is in **INRIA's pixel frame**: ``p = fx * x / (z + 1e-7) + cx - 0.5`` (the 1e-7 is
  INRIA's guard in the perspective divide), and pixel (i, j) is evaluated at (i, j). For
  ``cx = W/2`` this is exactly INRIA's ``ndc2Pix`` of its projection matrix; an off-centre
  principal point (our extension) shifts the image plane by ``cx - W/2``.
* Near cull: a Gaussian is dropped unless its view-space depth ``z > 0.2``.
* 3D covariance ``Sigma = R(q/|q|) diag(exp(s))^2 R^T``; 2D covariance ``J W Sigma W^T J^T + 0.3 I``
  (evaluated as ``(J W M)(J W M)^T`` with ``M = R diag(exp(s))``), W the world-to-camera
  rotation, the Jacobian J evaluated at the view-space mean whose ``x/z`` and ``y/z`` are
  clamped to 1.3 x the half field of view. With an off-centre principal
  point the window is the image extended by 15 % of its width (height) on each side, which is
  INRIA's ``+-1.3 tan(fov/2)`` when the point is centred.
* ``det == 0`` culls; radius ``ceil(3 sqrt(lambda_max))`` with
  ``lambda = mid +- sqrt(max(0.1, mid^2 - det))``; tile rectangle (16x16 tiles)
  ``min = int((p - r) / 16)``, ``max = int((p + r + 15) / 16)`` clamped to the grid; a Gaussian
  whose rectangle is empty is culled. ``radii`` is 0 for every culled Gaussian (INRIA's
  visibility filter is ``radii > 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..cameras import Camera
from ..gaussians.activations import rotation_entries
from .constants import DILATION, DIVIDE_EPS, FRUSTUM_CLAMP, NEAR, TILE



@dataclass(frozen=True)
class CameraTensors:
    """A :class:`Camera` as tensors in the renderer's dtype and device."""

    R: torch.Tensor  # (3, 3) world-to-camera rotation
    t: torch.Tensor  # (3,)
    center: torch.Tensor  # (3,) camera centre in world coordinates
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def of(cls, camera: Camera, dtype: torch.dtype, device) -> "CameraTensors":
        def t(a):
            return torch.tensor(np.array(a, dtype=np.float64), dtype=dtype, device=device)

        return cls(t(camera.R), t(camera.t), t(camera.center), camera.fx, camera.fy, camera.cx, camera.cy,
                   camera.width, camera.height)

    @property
    def tile_grid(self) -> tuple[int, int]:
        return (self.width + TILE - 1) // TILE, (self.height + TILE - 1) // TILE


@dataclass
class Projection:
    """Per-Gaussian screen-space quantities (all N Gaussians; use ``visible`` to select)."""

    means2d: torch.Tensor  # (N, 2) INRIA pixel frame, differentiable
    cov2d: torch.Tensor  # (N, 3) dilated 2D covariance (xx, xy, yy), differentiable
    depths: torch.Tensor  # (N,) view-space z, differentiable
    radii: torch.Tensor  # (N,) int32, 0 where culled
    rect_min: torch.Tensor  # (N, 2) int64 first tile (x, y)
    rect_max: torch.Tensor  # (N, 2) int64 one past the last tile (x, y)
    visible: torch.Tensor  # (N,) bool


def project(means: torch.Tensor, log_scales: torch.Tensor, quats: torch.Tensor, cam: CameraTensors,
            viewspace_points: torch.Tensor | None = None) -> Projection:
    """INRIA's ``preprocessCUDA`` minus the colour (see the module docstring).

    ``viewspace_points`` (N, 2), if given, is added to the 2D means scaled by (W/2, H/2), so its
    gradient is INRIA's ``viewspace_points`` gradient (screen gradient in NDC units).
    """
    p_view = means @ cam.R.T + cam.t
    x, y, z = p_view.unbind(-1)
    in_front = z > NEAR
    # Culled Gaussians get a harmless depth so that no inf/NaN reaches the backward pass.
    zs = torch.where(in_front, z, torch.ones_like(z))

    u = cam.fx * x / (zs + DIVIDE_EPS) + (cam.cx - 0.5)
    v = cam.fy * y / (zs + DIVIDE_EPS) + (cam.cy - 0.5)
    means2d = torch.stack([u, v], dim=-1)
    if viewspace_points is not None:
        scale = torch.tensor([0.5 * cam.width, 0.5 * cam.height], dtype=means.dtype, device=means.device)
        means2d = means2d + viewspace_points * scale

    # the clamp window: the image plus (1.3 - 1) / 2 of its size on each side
    mx, my = 0.5 * (FRUSTUM_CLAMP - 1) * cam.width, 0.5 * (FRUSTUM_CLAMP - 1) * cam.height
    tx = torch.clamp(x / zs, -(cam.cx + mx) / cam.fx, (cam.width + mx - cam.cx) / cam.fx) * zs
    ty = torch.clamp(y / zs, -(cam.cy + my) / cam.fy, (cam.height + my - cam.cy) / cam.fy) * zs
    # Rows of T = J W with J = [[fx/z, 0, -fx tx/z^2], [0, fy/z, -fy ty/z^2]]; Sigma = M M^T with
    # M = R(q) diag(s), so J W Sigma W^T J^T = (T M)(T M)^T. Written per component: on the CPU
    # this is several times faster than batched 3x3 matrix products.
    inv_z = 1.0 / zs
    Wr = cam.R.tolist()
    ux, uz = cam.fx * inv_z, -cam.fx * tx * inv_z * inv_z
    vy, vz = cam.fy * inv_z, -cam.fy * ty * inv_z * inv_z
    T0 = [ux * Wr[0][j] + uz * Wr[2][j] for j in range(3)]
    T1 = [vy * Wr[1][j] + vz * Wr[2][j] for j in range(3)]
    Rq = rotation_entries(quats)
    s = torch.exp(log_scales).unbind(-1)
    TM0 = [(T0[0] * Rq[0][k] + T0[1] * Rq[1][k] + T0[2] * Rq[2][k]) * s[k] for k in range(3)]
    TM1 = [(T1[0] * Rq[0][k] + T1[1] * Rq[1][k] + T1[2] * Rq[2][k]) * s[k] for k in range(3)]
    a = TM0[0] * TM0[0] + TM0[1] * TM0[1] + TM0[2] * TM0[2] + DILATION
    b = TM0[0] * TM1[0] + TM0[1] * TM1[1] + TM0[2] * TM1[2]
    c = TM1[0] * TM1[0] + TM1[1] * TM1[1] + TM1[2] * TM1[2] + DILATION
    cov2d = torch.stack([a, b, c], dim=-1)

    with torch.no_grad():
        det = a * c - b * b
        mid = 0.5 * (a + c)
        lam = mid + torch.sqrt(torch.clamp_min(mid * mid - det, 0.1))
        radius = torch.ceil(3.0 * torch.sqrt(lam))
        ok = in_front & (det != 0) & torch.isfinite(det) & torch.isfinite(means2d).all(-1) & torch.isfinite(radius)
        radius = torch.where(ok, radius, torch.zeros_like(radius))
        p = torch.where(ok[:, None], means2d.detach(), torch.zeros_like(means2d))
        grid = torch.tensor(cam.tile_grid, device=means.device)
        r = radius[:, None]
        # (int) truncates toward zero, as the CUDA cast does; the clamp makes it equal to floor here.
        rect_min = torch.minimum(torch.clamp_min(torch.trunc((p - r) / TILE).long(), 0), grid)
        rect_max = torch.minimum(torch.clamp_min(torch.trunc((p + r + TILE - 1) / TILE).long(), 0), grid)
        area = (rect_max - rect_min).prod(-1)
        visible = ok & (area > 0)
        radii = torch.where(visible, radius, torch.zeros_like(radius)).to(torch.int32)
    return Projection(means2d, cov2d, z, radii, rect_min, rect_max, visible)
