"""``render`` on the compiled CPU rasterizer (:mod:`.numba_kernels`), differentiable.

The six raw tensors (and the viewspace points) enter one ``torch.autograd.Function`` whose
forward runs preprocess -> tile binning -> blending and whose backward runs the two compiled
backward kernels, so the trainer's loss reaches every parameter and ``viewspace_points.grad``
is INRIA's screen gradient, as on the torch path. Computation is float64 on the CPU; outputs
come back in the model's dtype.
"""

from __future__ import annotations

import numpy as np
import torch

from ..cameras import Camera
from ..gaussians.model import GaussianModel
from . import numba_kernels as K
from .cpu_forward import BLOCK, camera_args, pixel_scale
from .cpu_forward import forward as forward_pass


def _np(t: torch.Tensor) -> np.ndarray:
    """The tensor's data without a copy where it can (float32 and float64 stay as they are)."""
    t = t.detach().cpu()
    if t.dtype not in (torch.float32, torch.float64):
        t = t.double()
    return np.ascontiguousarray(t.numpy())


def _set_threads() -> None:
    import numba

    numba.set_num_threads(max(1, min(torch.get_num_threads(), numba.config.NUMBA_NUM_THREADS)))


class _NumbaRender(torch.autograd.Function):
    @staticmethod
    def forward(ctx, means, f_dc, f_rest, opacity, log_scales, quats, viewspace, setup):
        inputs = tuple(_np(t) for t in (means, f_dc, f_rest, opacity, log_scales, quats, viewspace))
        res = forward_pass(inputs, setup["degree"], setup["cam"], setup["scale"])
        setup["result"] = res
        ctx.setup, ctx.inputs, ctx.res = setup, inputs, res
        ctx.dtypes = [t.dtype for t in (means, f_dc, f_rest, opacity, log_scales, quats, viewspace)]
        dtype = means.dtype
        return torch.from_numpy(res["acc"]).to(dtype), torch.from_numpy(res["T"]).to(dtype)

    @staticmethod
    def backward(ctx, grad_acc, grad_T):
        import numba

        res, setup = ctx.res, ctx.setup
        W, H = setup["cam"][-2], setup["cam"][-1]
        ga = np.zeros((H, W, K.N_FEAT)) if grad_acc is None else _np(grad_acc).astype(np.float64, copy=False)
        gt = np.zeros((H, W)) if grad_T is None else _np(grad_T).astype(np.float64, copy=False)
        order = K.thread_order(K.block_walks(res["last"], res["tile_start"], W, H, BLOCK), numba.get_num_threads())
        d_pair = K.blend_backward(res["gd"], res["tile_start"], res["pair_gauss"], res["last"], res["T"], ga, gt,
                                  W, H, BLOCK, order)
        means, f_dc, f_rest, opacity, log_scales, quats, _ = ctx.inputs
        d_gd = K.sum_pairs(d_pair, res["pair_gauss"], means.shape[0])
        d_means, d_ls, d_q, d_logit, d_dc, d_rest, d_m2d = K.preprocess_backward(
            d_gd, means, log_scales, quats, opacity, f_dc, f_rest, res["radii"], setup["degree"], *setup["cam"])
        d_view = d_m2d * setup["scale"]
        grads = (d_means, d_dc, d_rest, d_logit, d_ls, d_q, d_view)
        out = [torch.from_numpy(g).to(dt) if need else None
               for g, dt, need in zip(grads, ctx.dtypes, ctx.needs_input_grad[:7])]
        return (*out, None)


def render_numba(model: GaussianModel, camera: Camera, degree: int, viewspace: torch.Tensor):
    """(acc (H, W, 4): rgb and depth blended, T (H, W), stats dict with radii, means2d, pairs,
    evaluations), differentiable when the model's tensors require grad."""
    _set_threads()
    cam_args = camera_args(camera)
    scale = pixel_scale(camera)
    tensors = (model.means, model.f_dc, model.f_rest, model.opacity, model.log_scales, model.quats)
    needs_grad = torch.is_grad_enabled() and any(t.requires_grad for t in tensors)
    if needs_grad:
        setup = dict(degree=degree, cam=cam_args, scale=scale)
        acc, T = _NumbaRender.apply(*tensors, viewspace, setup)
        res = setup["result"]
    else:
        inputs = tuple(_np(t) for t in (*tensors, viewspace))
        res = forward_pass(inputs, degree, cam_args, scale)
        acc, T = torch.from_numpy(res["acc"]).to(model.dtype), torch.from_numpy(res["T"]).to(model.dtype)
    stats = dict(radii=torch.from_numpy(res["radii"]), means2d=torch.from_numpy(res["m2d"]).to(model.dtype) + 0.5,
                 n_pairs=int(res["pair_gauss"].shape[0]), evaluations=res["evaluations"])
    return acc, T, stats
