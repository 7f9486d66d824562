"""``render(model, camera)``: the INRIA 3DGS forward pass in torch (or numba: ``backend``), differentiable.

Pipeline: :func:`.projection.project` (cull, EWA, radius, tile rectangle) -> SH colour
(:mod:`.sh`) -> :func:`.tiles.build_pairs` (Gaussian-block pairs in depth order) ->
:func:`.rasterize.blend` (front-to-back blending, custom backward) -> image.

Pixel convention: the project camera's pixel (i, j) has its centre at (i + 0.5, j + 0.5)
(COLMAP); INRIA evaluates Gaussians at integer pixel centres with the principal point at W/2.
We project with the project camera and evaluate Gaussians at the pixel centres, which is
INRIA's image exactly when ``cx = W/2, cy = H/2`` (tested against an INRIA-style reference);
other principal points shift the image plane.

Outputs: ``rgb`` (H, W, 3) = blended colour + T_final * background (not clamped above 1, as in
INRIA; PNG writing clips), ``alpha`` = 1 - T_final, and
with ``return_depth`` the INRIA-style alpha-blended view depth ``sum_j w_j z_j`` (0 where
nothing is hit; divide by ``alpha`` for the expected depth of the hit surface).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch.profiler import record_function

from ..cameras import Camera
from ..errors import SatSplatError
from ..gaussians.model import GaussianModel
from .projection import CameraTensors, project
from .rasterize import BlendPlan, blend, gaussian_table, pair_data
from .sh import sh_to_rgb
from .backends import resolve_backend
from .tiles import BlockGrid, build_pairs

#: Default pixel block for the dense blending batches (a divisor of INRIA's 16-pixel tile).
BLOCK_SIZE = 8


@dataclass
class RenderOutput:
    rgb: torch.Tensor  # (H, W, 3)
    alpha: torch.Tensor  # (H, W) accumulated opacity 1 - T_final
    depth: torch.Tensor | None  # (H, W) alpha-blended view-space depth, if requested
    viewspace_points: torch.Tensor  # (N, 2) zeros; with grad enabled its .grad is INRIA's screen gradient
    means2d: torch.Tensor  # (N, 2) projected means in the project camera's pixel coordinates (detached)
    radii: torch.Tensor  # (N,) int32 INRIA screen radius, 0 for culled Gaussians
    visible: torch.Tensor  # (N,) bool, radii > 0 (INRIA's visibility filter)
    n_pairs: int  # Gaussian-block pairs blended
    n_evaluations: int  # Gaussian-pixel evaluations performed

    @property
    def expected_depth(self) -> torch.Tensor | None:
        """Depth of the blended surface, ``depth / alpha`` (0 where alpha is 0)."""
        if self.depth is None:
            return None
        return torch.where(self.alpha > 0, self.depth / torch.clamp_min(self.alpha, 1e-12),
                           torch.zeros_like(self.depth))


def _background(background, dtype, device) -> torch.Tensor:
    bg = torch.as_tensor(background, dtype=dtype, device=device).reshape(-1)
    if bg.numel() != 3:
        raise SatSplatError(f"background must be 3 numbers (r, g, b), got {background!r}")
    return bg


def render(model: GaussianModel | Mapping[str, torch.Tensor], camera: Camera, background=(0.0, 0.0, 0.0),
           sh_degree: int | None = None, return_depth: bool = False, block_size: int = BLOCK_SIZE,
           chunk: int = 128, max_elems: int | None = None, backend: str = "auto") -> RenderOutput:
    """Render ``model`` from ``camera``: a :class:`GaussianModel` or a mapping with its six raw
    tensors (``means, f_dc, f_rest, opacity, log_scales, quats``), which may require grad.

    ``sh_degree`` limits the SH degree used (default: the model's). Computation happens in the
    model's dtype on the model's device. ``block_size`` (pixel block side), ``chunk`` (depth
    entries per block per step) and ``max_elems`` (entries x pixels per batch; default 2^19 on
    the CPU, cache-sized, and 2^23 on a GPU) tune speed and memory only; the image does not
    depend on them (up to float rounding).

    ``backend`` (:mod:`.backends`): ``torch``, ``numba`` (the compiled CPU rasterizer: the same
    image and gradients, computed in float64; the three tuning arguments do not apply) or
    ``auto`` (numba on the CPU when it loads, else torch).
    """
    if not isinstance(model, GaussianModel):
        model = GaussianModel(**model)
    dtype, device = model.dtype, model.device
    degree = model.sh_degree if sh_degree is None else int(sh_degree)
    if not 0 <= degree <= model.sh_degree:
        raise SatSplatError(f"sh_degree must be in 0..{model.sh_degree} for this model, got {sh_degree}")
    cam = CameraTensors.of(camera, dtype, device)
    bg = _background(background, dtype, device)
    W, H = cam.width, cam.height
    n = len(model)
    needs_grad = torch.is_grad_enabled() and any(t.requires_grad for t in model.tensors().values())
    viewspace = torch.zeros((n, 2), dtype=dtype, device=device, requires_grad=needs_grad)
    if resolve_backend(backend, device) == "numba":
        return _render_numba(model, camera, bg, degree, return_depth, viewspace)

    with record_function("satsplat.project"):
        proj = project(model.means, model.log_scales, model.quats, cam, viewspace if needs_grad else None)
        vis = torch.nonzero(proj.visible).squeeze(1)

        def take(x):  # the visible Gaussians (all of them, in a typical inspection view)
            return x if vis.numel() == n else torch.index_select(x, 0, vis)

        means2d, cov2d, depths, logit = take(proj.means2d), take(proj.cov2d), take(proj.depths), take(model.opacity)
    with record_function("satsplat.sh"):
        dirs = F.normalize(take(model.means) - cam.center, dim=-1)
        feat = sh_to_rgb(take(model.f_dc), take(model.f_rest), dirs, degree)
        if return_depth:
            feat = torch.cat([feat, depths.unsqueeze(-1)], dim=-1)

    grid = BlockGrid(block_size, W, H)
    with record_function("satsplat.pairs"):
        pairs = build_pairs(means2d.detach(), cov2d.detach(), torch.sigmoid(logit.detach()), depths.detach(),
                            take(proj.rect_min), take(proj.rect_max), grid)
        data = pair_data(gaussian_table(means2d, cov2d, F.logsigmoid(logit), feat), pairs.gaussian,
                         grid.centers(pairs.block, dtype))
    with record_function("satsplat.blend"):
        if max_elems is None:
            max_elems = 1 << 19 if device.type == "cpu" else 1 << 23
        plan = BlendPlan(pairs.starts, pairs.counts, grid.local_pixels(dtype, device), chunk, max_elems)
        acc, T = blend(data, plan)

    with record_function("satsplat.compose"):
        C = feat.shape[1]
        s = grid.size
        acc_full = torch.zeros((grid.count, s * s, C), dtype=dtype, device=device).index_copy(0, pairs.blocks, acc)
        T_full = torch.ones((grid.count, s * s), dtype=dtype, device=device).index_copy(0, pairs.blocks, T)

        def to_image(x):  # (blocks, s*s, ...) -> (H, W, ...)
            x = x.reshape(grid.ny, grid.nx, s, s, *x.shape[2:]).transpose(1, 2)
            return x.reshape(grid.ny * s, grid.nx * s, *x.shape[4:])[:H, :W]

        T_img = to_image(T_full)
        acc_img = to_image(acc_full)
        rgb = acc_img[..., :3] + T_img.unsqueeze(-1) * bg
    return RenderOutput(
        rgb=rgb, alpha=1.0 - T_img, depth=acc_img[..., 3] if return_depth else None,
        viewspace_points=viewspace, means2d=proj.means2d.detach() + 0.5, radii=proj.radii, visible=proj.visible,
        n_pairs=int(pairs.gaussian.numel()), n_evaluations=plan.evaluations,
    )


def _render_numba(model: GaussianModel, camera: Camera, bg: torch.Tensor, degree: int, return_depth: bool,
                  viewspace: torch.Tensor) -> RenderOutput:
    from .numba_render import render_numba

    acc, T, stats = render_numba(model, camera, degree, viewspace)
    radii = stats["radii"]
    return RenderOutput(
        rgb=acc[..., :3] + T.unsqueeze(-1) * bg, alpha=1.0 - T, depth=acc[..., 3] if return_depth else None,
        viewspace_points=viewspace, means2d=stats["means2d"], radii=radii, visible=radii > 0,
        n_pairs=stats["n_pairs"], n_evaluations=stats["evaluations"],
    )
