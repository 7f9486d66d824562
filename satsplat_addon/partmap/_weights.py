"""Per-Gaussian blending weights summed against pixel masks, through the renderer's backward.

With SH degree 0, ``f_dc = (1 - 0.5) / C0`` and ``f_rest = 0`` every Gaussian's colour is 1 in
each channel, so channel ``c`` of the render is ``sum_g w_g(p)`` and the gradient of
``sum_p rgb_c(p) M_c(p)`` with respect to ``f_dc[g, c]`` is ``C0 * sum_p w_g(p) M_c(p)``: the
weighted overlap of Gaussian ``g`` with mask ``c``, exactly, in one backward pass of three
channels. Rendering features works the same way: ``f_dc = (f - 0.5) / C0`` renders
``sum_g w_g(p) f_g`` for features ``f >= 0``.
"""

from __future__ import annotations

import numpy as np
import torch

from ..cameras import Camera
from ..gaussians.model import GaussianModel
from ..render import render

C0 = 0.28209479177387814


def _tensors(model: GaussianModel, f_dc: torch.Tensor) -> dict:
    t = {k: v.detach() for k, v in model.tensors().items()}
    t["f_dc"] = f_dc
    t["f_rest"] = torch.zeros((len(model), 0, 3), dtype=model.dtype, device=model.device)
    return t


def masked_weights(model: GaussianModel, camera: Camera, masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(N, K)`` sums of each Gaussian's blending weight over each of ``K`` (H, W) masks
    (any non-negative pixel weights), and the render's alpha (H, W)."""
    masks = np.asarray(masks, dtype=np.float64)
    K = masks.shape[0]
    n = len(model)
    out = np.zeros((n, K))
    alpha = None
    for start in range(0, K, 3):
        chunk = masks[start:start + 3]
        k = chunk.shape[0]
        f_dc = torch.full((n, 3), (1.0 - 0.5) / C0, dtype=model.dtype, device=model.device, requires_grad=True)
        with torch.enable_grad():
            res = render(_tensors(model, f_dc), camera, sh_degree=0)
            M = torch.zeros(res.rgb.shape, dtype=model.dtype, device=model.device)
            M[..., :k] = torch.as_tensor(np.moveaxis(chunk, 0, -1), dtype=model.dtype, device=model.device)
            (res.rgb * M).sum().backward()
        out[:, start:start + k] = f_dc.grad[:, :k].double().cpu().numpy() / C0
        if alpha is None:
            alpha = res.alpha.detach().double().cpu().numpy()
    return out, alpha


@torch.no_grad()
def render_features(model: GaussianModel, camera: Camera, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(H, W, F)`` = ``sum_g w_g(p) features[g]`` for non-negative ``features`` (N, F), and alpha."""
    features = np.asarray(features, dtype=np.float64)
    n, F = features.shape
    chans, alpha = [], None
    for start in range(0, F, 3):
        f = np.zeros((n, 3))
        k = min(3, F - start)
        f[:, :k] = features[:, start:start + k]
        f_dc = torch.as_tensor((f - 0.5) / C0, dtype=model.dtype, device=model.device)
        res = render(_tensors(model, f_dc), camera, sh_degree=0)
        chans.append(res.rgb[..., :k].double().cpu().numpy())
        if alpha is None:
            alpha = res.alpha.double().cpu().numpy()
    return np.concatenate(chans, axis=-1), alpha
