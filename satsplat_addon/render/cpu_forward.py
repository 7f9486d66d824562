"""The compiled CPU rasterizer's forward pass on numpy arrays: rendering without torch.

:func:`forward` runs the kernels of :mod:`.numba_kernels` (preprocess -> tile binning ->
blending) on plain arrays; :mod:`.numba_render` wraps it for torch models (and adds the
backward), and :func:`render_arrays` renders a :class:`~..gaussians.arrays.GaussianArrays` into
numpy images. Both give the same pixels for the same float32 model (the kernels are the same
and compute in float64; the outputs are rounded to the model's dtype the same way), so a render
made inside Blender without torch is the file ``satsplat render`` writes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cameras import Camera
from ..errors import SatSplatError

#: Pixel block the Gaussians are binned to (a divisor of INRIA's 16-pixel tile: the image does
#: not depend on it; smaller blocks cull more entries per pixel and cost more pairs).
BLOCK = 8


def camera_args(camera: Camera) -> tuple:
    """The camera as the kernels take it: R, t, centre, fx, fy, cx, cy, width, height."""
    return (np.ascontiguousarray(camera.R, dtype=np.float64), np.ascontiguousarray(camera.t, dtype=np.float64),
            np.ascontiguousarray(camera.center, dtype=np.float64), float(camera.fx), float(camera.fy),
            float(camera.cx), float(camera.cy), int(camera.width), int(camera.height))


def pixel_scale(camera: Camera) -> np.ndarray:
    """Viewspace (NDC) offsets to pixels: half the image size."""
    return np.array([0.5 * camera.width, 0.5 * camera.height])


def forward(inputs, degree: int, cam_args: tuple, scale: np.ndarray) -> dict:
    """Render ``inputs`` = (means, f_dc, f_rest, opacity, log_scales, quats, viewspace offsets)
    (contiguous float32 or float64 arrays); the kernels' outputs by name (``acc`` (H, W, 4):
    rgb and depth blended; ``T`` (H, W) final transmittance; the tables the backward needs)."""
    import numba

    from . import numba_kernels as K

    means, f_dc, f_rest, opacity, log_scales, quats, offset = inputs
    W, H = cam_args[-2], cam_args[-1]
    gd, cull, radii, rect, m2d = K.preprocess(means, log_scales, quats, opacity, f_dc, f_rest, offset * scale,
                                             degree, *cam_args)
    tile_start, pair_gauss = K.bin_tiles(gd, cull, radii, rect, W, H, BLOCK)
    order = K.thread_order(np.diff(tile_start), numba.get_num_threads())
    acc, T, last, evals = K.blend_forward(gd, tile_start, pair_gauss, W, H, BLOCK, order)
    return dict(gd=gd, radii=radii, m2d=m2d, tile_start=tile_start, pair_gauss=pair_gauss, acc=acc, T=T,
                last=last, evaluations=int(evals.sum()))


@dataclass(frozen=True)
class ArrayRender:
    """One torch-free render: ``rgb`` (H, W, 3) composited over the background (not clamped, as
    ``RenderOutput.rgb``), ``alpha`` (H, W) = 1 - T_final, ``depth`` (H, W) alpha-weighted
    view-space depth (divide by alpha for the expected depth), all in the model's dtype."""

    rgb: np.ndarray
    alpha: np.ndarray
    depth: np.ndarray

    @property
    def expected_depth(self) -> np.ndarray:
        """Depth of the blended surface, ``depth / alpha`` (0 where alpha is 0), as
        ``RenderOutput.expected_depth`` computes it."""
        return np.where(self.alpha > 0, self.depth / np.maximum(self.alpha, self.alpha.dtype.type(1e-12)),
                        self.alpha.dtype.type(0))


def render_arrays(model, camera: Camera, background=(0.0, 0.0, 0.0), sh_degree: int | None = None) -> ArrayRender:
    """Render a :class:`~..gaussians.arrays.GaussianArrays` from ``camera`` on the compiled CPU
    rasterizer, without torch (needs numba: ``SatSplatError`` with what to install otherwise)."""
    from .backends import numba_unavailable

    reason = numba_unavailable()
    if reason is not None:
        raise SatSplatError(f"rendering without torch needs the compiled rasterizer, which cannot load ({reason}); "
                            "install numba (pip install numba; the extension ships its wheel) or torch")
    degree = model.sh_degree if sh_degree is None else int(sh_degree)
    if not 0 <= degree <= model.sh_degree:
        raise SatSplatError(f"sh_degree must be in 0..{model.sh_degree} for this model, got {sh_degree}")
    bg = np.asarray(background, dtype=model.dtype).reshape(-1)
    if bg.size != 3:
        raise SatSplatError(f"background must be 3 numbers (r, g, b), got {background!r}")
    arrays = model.numpy()
    names = ("means", "f_dc", "f_rest", "opacity", "log_scales", "quats")
    inputs = tuple(np.ascontiguousarray(arrays[k]) for k in names) + (np.zeros((len(model), 2), model.dtype),)
    res = forward(inputs, degree, camera_args(camera), pixel_scale(camera))
    acc, T = res["acc"].astype(model.dtype), res["T"].astype(model.dtype)
    return ArrayRender(rgb=acc[..., :3] + T[..., None] * bg, alpha=1.0 - T, depth=acc[..., 3])
