"""The blend backward as it was before the block walk: a per-pixel loop (the baseline of
``blend_backward_bench.py``; the gradients are the same bits as ``numba_kernels.blend_backward``'s)."""

import math

import numpy as np
from numba import njit, prange

from satsplat_addon.render.constants import ALPHA_MAX, ALPHA_MIN
from satsplat_addon.render.numba_kernels import GD_COLS


@njit(parallel=True)
def per_pixel_backward(gd, tile_start, pair_gauss, last, T_final, grad_acc, grad_T, W, H, s):
    """Per-pair gradients (P, 10), as ``numba_kernels.blend_backward``: each pixel walks its entries
    back to front on its own (the kernel before the block walk)."""
    nx = (W + s - 1) // s
    ntiles = tile_start.shape[0] - 1
    d_pair = np.zeros((pair_gauss.shape[0], 10))
    for tl in prange(ntiles):
        start, end = tile_start[tl], tile_start[tl + 1]
        if start == end:
            continue
        px0, py0 = (tl % nx) * s, (tl // nx) * s
        m = end - start
        loc = np.empty((m, GD_COLS))
        for j in range(m):
            loc[j] = gd[pair_gauss[start + j]]
        d = np.zeros((m, 10))  # this block's pair gradients, summed over its pixels
        for py in range(py0, min(py0 + s, H)):
            for px in range(px0, min(px0 + s, W)):
                G0, G1, G2, G3 = grad_acc[py, px, 0], grad_acc[py, px, 1], grad_acc[py, px, 2], grad_acc[py, px, 3]
                Tf = T_final[py, px]
                ET = Tf * grad_T[py, px]  # T_f dL/dT_f
                T = Tf
                S = 0.0  # sum of w_k g_k over contributing k after the current entry
                for j in range(last[py, px] - start - 1, -1, -1):
                    dx = loc[j, 0] - px
                    dy = loc[j, 1] - py
                    power = -0.5 * (loc[j, 2] * dx * dx + loc[j, 4] * dy * dy) - loc[j, 3] * dx * dy
                    if power > 0.0 or power < loc[j, 6]:
                        continue
                    ex = math.exp(power)
                    raw = loc[j, 5] * ex
                    alpha = min(ALPHA_MAX, raw)
                    if alpha < ALPHA_MIN:
                        continue
                    om = 1.0 - alpha
                    T = T / om  # transmittance before this entry
                    w = alpha * T
                    gj = loc[j, 7] * G0 + loc[j, 8] * G1 + loc[j, 9] * G2 + loc[j, 10] * G3
                    d[j, 6] += w * G0
                    d[j, 7] += w * G1
                    d[j, 8] += w * G2
                    d[j, 9] += w * G3
                    if raw <= ALPHA_MAX:
                        d_alpha = T * gj - (S + ET) / om
                        d_power = d_alpha * alpha
                        d[j, 0] -= d_power * (loc[j, 2] * dx + loc[j, 3] * dy)
                        d[j, 1] -= d_power * (loc[j, 3] * dx + loc[j, 4] * dy)
                        d[j, 2] -= 0.5 * d_power * dx * dx
                        d[j, 3] -= d_power * dx * dy
                        d[j, 4] -= 0.5 * d_power * dy * dy
                        d[j, 5] += d_alpha * ex
                    S += w * gj
        d_pair[start:end] = d
    return d_pair
