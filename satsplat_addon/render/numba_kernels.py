"""The compiled CPU rasterizer: INRIA's pipeline as numba kernels, forward and backward, float64.

The same rules as the torch path (:mod:`.projection`, :mod:`.sh`, :mod:`.tiles`,
:mod:`.rasterize`), written as per-Gaussian and per-pixel loops:

* :func:`preprocess` (parallel over Gaussians): near cull, 2D mean in INRIA's pixel frame, EWA
  covariance with the clamped Jacobian and the 0.3 dilation, conic, radius, tile rectangle, SH
  colour ``max(SH + 0.5, 0)``, opacity.
* :func:`bin_tiles`: every visible Gaussian in each 16x16 tile of its rectangle whose pixels may
  reach alpha 1/255 (the torch path's conservative ellipse tests, at tile size), in depth order
  (stable: equal depths keep the Gaussian order).
* :func:`thread_order`: the blocks dealt to the threads' runs of the parallel loops by cost
  (entries for the forward, :func:`block_walks` for the backward).
* :func:`blend_forward` (parallel over tiles): per pixel the sequential front-to-back loop with
  the ``power > 0`` and 1/255 skips, the 0.99 clamp and the stop before T falls below 1e-4
  (walked entry by entry over a block's pixels at once).
* :func:`blend_backward` (parallel over tiles): per pixel back to front from the last
  contributing entry, T rebuilt by division as INRIA's backward does; the exact gradient of the
  forward (none through the 0.99 clamp); walked entry by entry over a block's pixels at once,
  like the forward. Gradients land per pair and are summed per Gaussian in
  pair order, so results do not depend on the thread schedule.
* :func:`preprocess_backward` (parallel over Gaussians): the chain rule back to the raw
  parameters and INRIA's screen-space (viewspace) gradient.

Everything is computed in float64 whatever the model's dtype (float32 inputs are read as they
are and widened, exactly, on use; each input dtype is its own compiled specialization). The per-Gaussian table ``gd``
holds ``mx, my, conic (3), opacity, skip threshold, features (4: rgb, depth)``; the skip
threshold ``log(1/255 / o)`` lets a pixel skip a far entry without an ``exp``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .constants import (ALPHA_MAX, ALPHA_MIN, CULL_MARGIN_ABS, CULL_MARGIN_REL, DILATION, DIVIDE_EPS,
                        FRUSTUM_CLAMP, NEAR, SH_C0, SH_C1, SH_C2, SH_C3, T_MIN, TILE)

#: Columns of the per-Gaussian table.
GD_COLS = 11
N_FEAT = 4
#: A power below the skip threshold minus this is skipped without evaluating alpha exactly.
SKIP_MARGIN = 1e-6
#: Gaussians per parallel work item in the per-Gaussian kernels.
CHUNK = 256
#: :func:`thread_order` keeps image order while its heaviest run is within this factor of the mean.
IMAGE_ORDER_SLACK = 1.1

C1 = SH_C1
C20, C21, C22, C23, C24 = SH_C2
C30, C31, C32, C33, C34, C35, C36 = SH_C3


@njit(cache=True, inline="always")
def _sh_basis(x, y, z, degree, out):
    out[0] = SH_C0
    if degree > 0:
        out[1] = -C1 * y
        out[2] = C1 * z
        out[3] = -C1 * x
    if degree > 1:
        xx, yy, zz, xy, yz, xz = x * x, y * y, z * z, x * y, y * z, x * z
        out[4] = C20 * xy
        out[5] = C21 * yz
        out[6] = C22 * (2 * zz - xx - yy)
        out[7] = C23 * xz
        out[8] = C24 * (xx - yy)
        if degree > 2:
            out[9] = C30 * y * (3 * xx - yy)
            out[10] = C31 * xy * z
            out[11] = C32 * y * (4 * zz - xx - yy)
            out[12] = C33 * z * (2 * zz - 3 * xx - 3 * yy)
            out[13] = C34 * x * (4 * zz - xx - yy)
            out[14] = C35 * z * (xx - yy)
            out[15] = C36 * x * (xx - 3 * yy)


@njit(cache=True, inline="always")
def _sh_basis_grad(x, y, z, degree, dx, dy, dz):
    """d basis_k / d(x, y, z) for k >= 1 (index k)."""
    if degree > 0:
        dy[1] = -C1
        dz[2] = C1
        dx[3] = -C1
    if degree > 1:
        xx, yy, zz, xy, yz, xz = x * x, y * y, z * z, x * y, y * z, x * z
        dx[4], dy[4] = C20 * y, C20 * x
        dy[5], dz[5] = C21 * z, C21 * y
        dx[6], dy[6], dz[6] = -2 * C22 * x, -2 * C22 * y, 4 * C22 * z
        dx[7], dz[7] = C23 * z, C23 * x
        dx[8], dy[8] = 2 * C24 * x, -2 * C24 * y
        if degree > 2:
            dx[9], dy[9] = 6 * C30 * xy, C30 * (3 * xx - 3 * yy)
            dx[10], dy[10], dz[10] = C31 * yz, C31 * xz, C31 * xy
            dx[11], dy[11], dz[11] = -2 * C32 * xy, C32 * (4 * zz - xx - 3 * yy), 8 * C32 * yz
            dx[12], dy[12], dz[12] = -6 * C33 * xz, -6 * C33 * yz, C33 * (6 * zz - 3 * xx - 3 * yy)
            dx[13], dy[13], dz[13] = C34 * (4 * zz - 3 * xx - yy), -2 * C34 * xy, 8 * C34 * xz
            dx[14], dy[14], dz[14] = 2 * C35 * xz, -2 * C35 * yz, C35 * (xx - yy)
            dx[15], dy[15] = C36 * (3 * xx - 3 * yy), -6 * C36 * xy


@njit(cache=True, inline="always")
def _rotation(qw, qx, qy, qz, Rq):
    Rq[0, 0] = 1 - 2 * (qy * qy + qz * qz)
    Rq[0, 1] = 2 * (qx * qy - qw * qz)
    Rq[0, 2] = 2 * (qx * qz + qw * qy)
    Rq[1, 0] = 2 * (qx * qy + qw * qz)
    Rq[1, 1] = 1 - 2 * (qx * qx + qz * qz)
    Rq[1, 2] = 2 * (qy * qz - qw * qx)
    Rq[2, 0] = 2 * (qx * qz - qw * qy)
    Rq[2, 1] = 2 * (qy * qz + qw * qx)
    Rq[2, 2] = 1 - 2 * (qx * qx + qy * qy)


@njit(cache=True)
def _window(fx, fy, cx, cy, W, H):
    mx = 0.5 * (FRUSTUM_CLAMP - 1) * W
    my = 0.5 * (FRUSTUM_CLAMP - 1) * H
    return -(cx + mx) / fx, (W + mx - cx) / fx, -(cy + my) / fy, (H + my - cy) / fy


@njit(parallel=True, cache=True)
def preprocess(means, log_scales, quats, logit, f_dc, f_rest, offset, degree, R, t, center, fx, fy, cx, cy, W, H):
    """Per Gaussian: (gd table (N, 11), cull (N, 6): the alpha >= 1/255 ellipse's tests (see
    :func:`_cull_params`), radii int32, rect (N, 4) x0 y0 x1 y1, means2d (N, 2)).

    ``offset`` (N, 2) is added to the 2D mean (the viewspace points, in pixels)."""
    n = means.shape[0]
    gd = np.zeros((n, GD_COLS))
    cull = np.zeros((n, 6))
    m2d = np.zeros((n, 2))
    radii = np.zeros(n, np.int32)
    rect = np.zeros((n, 4), np.int64)
    gx, gy = (W + TILE - 1) // TILE, (H + TILE - 1) // TILE
    lox, hix, loy, hiy = _window(fx, fy, cx, cy, W, H)
    n_basis = (degree + 1) * (degree + 1)
    for chunk in prange((n + CHUNK - 1) // CHUNK):  # scratch arrays once per chunk, not per Gaussian
        Rq = np.empty((3, 3))
        basis = np.zeros(16)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            X0, X1, X2 = float(means[i, 0]), float(means[i, 1]), float(means[i, 2])
            x = R[0, 0] * X0 + R[0, 1] * X1 + R[0, 2] * X2 + t[0]
            y = R[1, 0] * X0 + R[1, 1] * X1 + R[1, 2] * X2 + t[1]
            z = R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2 + t[2]
            u = fx * x / (z + DIVIDE_EPS) + (cx - 0.5) + offset[i, 0]
            v = fy * y / (z + DIVIDE_EPS) + (cy - 0.5) + offset[i, 1]
            m2d[i, 0], m2d[i, 1] = u, v
            if not z > NEAR:
                continue
            tx = min(max(x / z, lox), hix) * z
            ty = min(max(y / z, loy), hiy) * z
            inv_z = 1.0 / z
            ux, uz = fx * inv_z, -fx * tx * inv_z * inv_z
            vy, vz = fy * inv_z, -fy * ty * inv_z * inv_z
            qw, qx, qy, qz = float(quats[i, 0]), float(quats[i, 1]), float(quats[i, 2]), float(quats[i, 3])
            qn = max(math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz), 1e-12)
            _rotation(qw / qn, qx / qn, qy / qn, qz / qn, Rq)
            a = DILATION
            b = 0.0
            c = DILATION
            for k in range(3):
                s = math.exp(float(log_scales[i, k]))
                A0 = 0.0
                A1 = 0.0
                for j in range(3):
                    A0 += (ux * R[0, j] + uz * R[2, j]) * Rq[j, k]
                    A1 += (vy * R[1, j] + vz * R[2, j]) * Rq[j, k]
                A0 *= s
                A1 *= s
                a += A0 * A0
                b += A0 * A1
                c += A1 * A1
            det = a * c - b * b
            if det == 0 or not np.isfinite(det) or not np.isfinite(u) or not np.isfinite(v):
                continue
            mid = 0.5 * (a + c)
            radius = math.ceil(3.0 * math.sqrt(mid + math.sqrt(max(mid * mid - det, 0.1))))
            if not np.isfinite(radius):
                continue
            # (int) truncates toward zero; bounding the float first keeps the cast defined
            x0 = min(max(int(min(max((u - radius) / TILE, -1.0), gx + 1.0)), 0), gx)
            y0 = min(max(int(min(max((v - radius) / TILE, -1.0), gy + 1.0)), 0), gy)
            x1 = min(max(int(min(max((u + radius + TILE - 1) / TILE, -1.0), gx + 1.0)), 0), gx)
            y1 = min(max(int(min(max((v + radius + TILE - 1) / TILE, -1.0), gy + 1.0)), 0), gy)
            if (x1 - x0) * (y1 - y0) <= 0:
                continue
            radii[i] = np.int32(radius)
            rect[i, 0], rect[i, 1], rect[i, 2], rect[i, 3] = x0, y0, x1, y1
            o = 1.0 / (1.0 + math.exp(-float(logit[i])))
            gd[i, 0], gd[i, 1] = u, v
            gd[i, 2], gd[i, 3], gd[i, 4] = c / det, -b / det, a / det
            gd[i, 5] = o
            gd[i, 6] = math.log(ALPHA_MIN / o) - SKIP_MARGIN if o > 0 else -np.inf
            # colour from SH along the unit direction camera centre -> mean
            dx, dy, dz = X0 - center[0], X1 - center[1], X2 - center[2]
            dn = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-12)
            _sh_basis(dx / dn, dy / dn, dz / dn, degree, basis)
            for ch in range(3):
                col = SH_C0 * f_dc[i, ch]
                for k in range(1, n_basis):
                    col += basis[k] * f_rest[i, k - 1, ch]
                gd[i, 7 + ch] = max(col + 0.5, 0.0)
            gd[i, 10] = z
            cull[i, 0], cull[i, 1], cull[i, 2], cull[i, 3], cull[i, 4], cull[i, 5] = _cull_params(o, u, v, a, b, c)
    return gd, cull, radii, rect, m2d


@njit(cache=True, inline="always")
def _cull_params(o, mx, my, a, b, c):
    """(hx, hy, ex, ey, e.m, reach) of the alpha >= 1/255 ellipse of a Gaussian (opacity o,
    mean (mx, my), dilated 2D covariance (a, b, c)), or hx < 0 when it is empty: the half sizes
    of its bounding box, its minor axis e, e.mean and its half-width along e (with the margins)."""
    bound = 2.0 * math.log(max(o, 1e-30) / ALPHA_MIN)
    if not bound > 0:
        return -1.0, -1.0, 0.0, 0.0, 0.0, 0.0
    bound = bound * (1 + CULL_MARGIN_REL) + CULL_MARGIN_ABS
    hx = math.sqrt(max(bound * a, 0.0))
    hy = math.sqrt(max(bound * c, 0.0))
    mid = 0.5 * (a + c)
    lam = mid - math.sqrt(max(mid * mid - (a * c - b * b), 0.0))
    e1x, e1y = b, lam - a
    e2x, e2y = lam - c, b
    n1 = math.sqrt(e1x * e1x + e1y * e1y)
    n2 = math.sqrt(e2x * e2x + e2y * e2y)
    if n1 >= n2:
        ex, ey, nn = e1x, e1y, n1
    else:
        ex, ey, nn = e2x, e2y, n2
    nn = max(nn, 1e-30)
    ex, ey = ex / nn, ey / nn
    if not math.sqrt(ex * ex + ey * ey) > 0.5:
        ex, ey = 1.0, 0.0
    reach = math.sqrt(max(bound * lam, 0.0)) * (1 + CULL_MARGIN_REL) + CULL_MARGIN_ABS
    return hx, hy, ex, ey, ex * mx + ey * my, reach


@njit(cache=True, inline="always")
def _block_range(gd_i, hx, hy, rect_i, s, nbx, nby):
    """Range (x0, x1, y0, y1) of the s x s blocks inside the tile rectangle that the ellipse's
    bounding box meets (block k holds pixel centres k s .. k s + s - 1)."""
    per = TILE // s
    mx, my = gd_i[0], gd_i[1]
    x0 = max(rect_i[0] * per, int(math.ceil((mx - hx - (s - 1)) / s)))
    x1 = min(min(rect_i[2] * per, nbx), int(math.floor((mx + hx) / s)) + 1)
    y0 = max(rect_i[1] * per, int(math.ceil((my - hy - (s - 1)) / s)))
    y1 = min(min(rect_i[3] * per, nby), int(math.floor((my + hy) / s)) + 1)
    return x0, x1, y0, y1


@njit(cache=True, inline="always")
def _block_meets(kx, ky, ex, ey, em, reach, s):
    half = 0.5 * (s - 1)
    r = reach + half * (abs(ex) + abs(ey))
    return abs(ex * (kx * s + half) + ey * (ky * s + half) - em) <= r


@njit(parallel=True, cache=True)
def _count_blocks(radii, gd, cull, rect, counts, s, nbx, nby):
    for i in prange(radii.shape[0]):  # in index order: the per-Gaussian rows are read sequentially
        if radii[i] == 0:
            continue
        hx, hy, ex, ey, em, reach = cull[i, 0], cull[i, 1], cull[i, 2], cull[i, 3], cull[i, 4], cull[i, 5]
        if hx < 0:
            continue
        x0, x1, y0, y1 = _block_range(gd[i], hx, hy, rect[i], s, nbx, nby)
        m = 0
        for ky in range(y0, y1):
            for kx in range(x0, x1):
                if _block_meets(kx, ky, ex, ey, em, reach, s):
                    m += 1
        counts[i] = m


@njit(parallel=True, cache=True)
def _write_pairs(radii, gd, cull, rect, offsets, pair_tile, s, nbx, nby):
    for i in prange(radii.shape[0]):
        if offsets[i + 1] == offsets[i]:
            continue
        hx, hy, ex, ey, em, reach = cull[i, 0], cull[i, 1], cull[i, 2], cull[i, 3], cull[i, 4], cull[i, 5]
        x0, x1, y0, y1 = _block_range(gd[i], hx, hy, rect[i], s, nbx, nby)
        p = offsets[i]
        for ky in range(y0, y1):
            for kx in range(x0, x1):
                if _block_meets(kx, ky, ex, ey, em, reach, s):
                    pair_tile[p] = ky * nbx + kx
                    p += 1


@njit(cache=True)
def _argsort_positive(keys):
    """Stable ascending argsort of positive floats: LSD radix sort of their bits (for positive
    IEEE numbers the bit patterns, read as integers, are in the same order)."""
    n = keys.shape[0]
    bits = keys.view(np.int64)
    idx = np.arange(n)
    tmp = np.empty(n, np.int64)
    count = np.empty(65537, np.int64)
    for shift in range(0, 64, 16):
        count[:] = 0
        for i in range(n):
            count[((bits[i] >> shift) & 0xFFFF) + 1] += 1
        if count.max() == n:  # every key has this digit: the pass would not move anything
            continue
        for d in range(65536):
            count[d + 1] += count[d]
        for i in range(n):
            j = idx[i]
            d = (bits[j] >> shift) & 0xFFFF
            tmp[count[d]] = j
            count[d] += 1
        idx, tmp = tmp, idx
    return idx


@njit(cache=True)
def bin_tiles(gd, cull, radii, rect, W, H, s):
    """(tile_start (blocks + 1,), pair_gauss (P,)): each s x s pixel block's Gaussians in depth
    order (s divides the 16-pixel tile; blocks are row-major over the image)."""
    nx, ny = (W + s - 1) // s, (H + s - 1) // s
    n = radii.shape[0]
    counts = np.zeros(n, np.int64)
    _count_blocks(radii, gd, cull, rect, counts, s, nx, ny)
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    total = offsets[n]
    pair_tile = np.empty(total, np.int64)
    _write_pairs(radii, gd, cull, rect, offsets, pair_tile, s, nx, ny)
    # depth order of the Gaussians with pairs
    vis = np.nonzero(counts > 0)[0]
    depth = np.empty(vis.shape[0])
    for k in range(vis.shape[0]):
        depth[k] = gd[vis[k], 10]
    order = vis[_argsort_positive(depth)]
    # stable counting sort by block, visiting the Gaussians in depth order
    tile_start = np.zeros(nx * ny + 1, np.int64)
    for p in range(total):
        tile_start[pair_tile[p] + 1] += 1
    for k in range(nx * ny):
        tile_start[k + 1] += tile_start[k]
    fill = tile_start[:-1].copy()
    pair_gauss = np.empty(total, np.int64)
    for oi in range(order.shape[0]):
        g = order[oi]
        for p in range(offsets[g], offsets[g + 1]):
            tl = pair_tile[p]
            pair_gauss[fill[tl]] = g
            fill[tl] += 1
    return tile_start, pair_gauss


@njit(cache=True)
def thread_order(cost, n_threads):
    """The order in which the blend kernels take the blocks, balancing ``cost`` (per block) over
    ``n_threads``: numba's static schedule gives thread ``k`` the ``k``-th of ``n_threads`` equal,
    contiguous runs of a parallel loop's iterations (the last also the remainder), and the blocks
    of a satellite on black space are not spread evenly over the image (in a training step, the
    lower half of the image held two thirds of the work). Image order is kept when no run of it
    costs more than ``IMAGE_ORDER_SLACK`` times the mean; otherwise the blocks go, by decreasing
    cost, to the run with the least cost so far that has room, and each run then keeps image order.
    The order changes no pixel: every block is computed on its own."""
    n = cost.shape[0]
    t = max(1, min(n_threads, n))
    size = n // t
    cap = np.full(t, size, np.int64)
    cap[t - 1] = n - size * (t - 1)
    heaviest = 0.0  # image order when it is balanced already (a centred target): it keeps the cache warm
    for k in range(t):
        heaviest = max(heaviest, float(cost[k * size:k * size + cap[k]].sum()))
    if heaviest <= IMAGE_ORDER_SLACK * float(cost.sum()) / t:
        return np.arange(n)
    fill = np.zeros(t, np.int64)
    load = np.zeros(t)
    order = np.empty(n, np.int64)
    for b in np.argsort(-cost.astype(np.float64), kind="mergesort"):
        best = -1
        for k in range(t):
            if fill[k] < cap[k] and (best < 0 or load[k] < load[best]):
                best = k
        order[best * size + fill[best]] = b
        fill[best] += 1
        load[best] += cost[b]
    for k in range(t):  # each run in image order: neighbouring blocks share Gaussians (cache)
        order[k * size:k * size + cap[k]] = np.sort(order[k * size:k * size + cap[k]])
    return order


@njit(cache=True)
def block_walks(last, tile_start, W, H, s):
    """Per block, the entries its backward walks: one past the last entry any of its pixels used
    (``last`` from :func:`blend_forward`), the backward's cost for :func:`thread_order`."""
    nx = (W + s - 1) // s
    walk = np.zeros(tile_start.shape[0] - 1, np.int64)
    for py in range(H):
        for px in range(W):
            tl = (py // s) * nx + px // s
            walk[tl] = max(walk[tl], last[py, px] - tile_start[tl])
    return walk


@njit(parallel=True, cache=True)
def blend_forward(gd, tile_start, pair_gauss, W, H, s, order):
    """(acc (H, W, 4), T (H, W), last (H, W) one past the last contributing pair, evaluations per
    block), for s x s blocks binned by :func:`bin_tiles`.

    Each block walks its entries once, front to back, and each entry is evaluated at every pixel
    of the block still blending (the power for the whole block first, a loop without branches
    that compiles to SIMD, then the list of the pixels the entry reaches, also without branches,
    then the per-pixel rules for those); a pixel leaves at its own stop, the block when
    every pixel has left. Every pixel sees the same operations in the same order as a per-pixel
    loop, so the images are the same bits. ``order``: the blocks in the order the threads take them
    (:func:`thread_order`; any permutation gives the same result)."""
    nx = (W + s - 1) // s
    ntiles = tile_start.shape[0] - 1
    acc = np.zeros((H, W, N_FEAT))
    T_out = np.ones((H, W))
    last = np.zeros((H, W), np.int64)
    evals = np.zeros(ntiles, np.int64)
    for it in prange(ntiles):
        tl = order[it]
        start, end = tile_start[tl], tile_start[tl + 1]
        if start == end:
            continue
        px0, py0 = (tl % nx) * s, (tl // nx) * s
        bw, bh = min(s, W - px0), min(s, H - py0)
        n = bw * bh  # the block's pixels, row-major
        fx, fy = np.empty(n), np.empty(n)
        for q in range(n):
            fx[q], fy[q] = px0 + q % bw, py0 + q // bw
        T = np.ones(n)
        c0, c1, c2, c3 = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        stop = np.zeros(n, np.int64)  # one past the pixel's last contributing entry
        seen = np.full(n, end - start, np.int64)  # entries the pixel evaluated
        live = np.ones(n, np.bool_)
        power = np.empty(n)
        hit = np.empty(n, np.int64)  # the pixels an entry reaches, in row-major order
        n_live = n
        for j in range(end - start):
            g = pair_gauss[start + j]
            mx, my, ca, cb, cc, op, cut = gd[g, 0], gd[g, 1], gd[g, 2], gd[g, 3], gd[g, 4], gd[g, 5], gd[g, 6]
            for q in range(n):
                dx = mx - fx[q]
                dy = my - fy[q]
                power[q] = -0.5 * (ca * dx * dx + cc * dy * dy) - cb * dx * dy
            m = 0
            for q in range(n):  # without branches: most entries miss most of a block's pixels
                pw = power[q]
                hit[m] = q
                m += live[q] & (not pw > 0.0) & (not pw < cut)
            f0, f1, f2, f3 = gd[g, 7], gd[g, 8], gd[g, 9], gd[g, 10]
            for k in range(m):
                q = hit[k]
                alpha = min(ALPHA_MAX, op * math.exp(power[q]))
                if alpha < ALPHA_MIN:
                    continue
                test_T = T[q] * (1.0 - alpha)
                if test_T < T_MIN:
                    live[q] = False
                    seen[q] = j + 1
                    n_live -= 1
                    continue
                w = alpha * T[q]
                c0[q] += w * f0
                c1[q] += w * f1
                c2[q] += w * f2
                c3[q] += w * f3
                T[q] = test_T
                stop[q] = j + 1
            if n_live == 0:
                break
        ev = 0
        for q in range(n):
            py, px = py0 + q // bw, px0 + q % bw
            acc[py, px, 0], acc[py, px, 1], acc[py, px, 2], acc[py, px, 3] = c0[q], c1[q], c2[q], c3[q]
            T_out[py, px] = T[q]
            last[py, px] = start + stop[q]
            ev += seen[q]
        evals[tl] = ev
    return acc, T_out, last, evals


@njit(parallel=True, cache=True)
def blend_backward(gd, tile_start, pair_gauss, last, T_final, grad_acc, grad_T, W, H, s, order):
    """Per-pair gradients (P, 10): d mx, d my, d conic (3), d opacity, d features (4).

    Each block walks its entries once, back to front from the last any of its pixels used, as
    :func:`blend_forward` walks them forward: the power for every pixel of the block first (a
    loop without branches, SIMD), then each pixel still behind its own last entry that the entry
    reaches (listed without branches) goes one step back. A pixel sees the same operations in the
    same order as a per-pixel loop, and each entry's gradient is summed over the pixels in
    row-major order, so the result is the same bits.
    ``order`` as in :func:`blend_forward` (balanced by :func:`block_walks`)."""
    nx = (W + s - 1) // s
    ntiles = tile_start.shape[0] - 1
    d_pair = np.zeros((pair_gauss.shape[0], 10))
    for it in prange(ntiles):
        tl = order[it]
        start, end = tile_start[tl], tile_start[tl + 1]
        if start == end:
            continue
        px0, py0 = (tl % nx) * s, (tl // nx) * s
        bw, bh = min(s, W - px0), min(s, H - py0)
        n = bw * bh  # the block's pixels, row-major
        fx, fy = np.empty(n), np.empty(n)
        G0, G1, G2, G3 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        T, ET = np.empty(n), np.empty(n)
        S = np.zeros(n)  # sum of w_k g_k over contributing k after the current entry
        stop = np.empty(n, np.int64)  # one past the pixel's last contributing entry
        power = np.empty(n)
        hit = np.empty(n, np.int64)
        walk = 0
        for q in range(n):
            py, px = py0 + q // bw, px0 + q % bw
            fx[q], fy[q] = px, py
            G0[q], G1[q], G2[q], G3[q] = grad_acc[py, px, 0], grad_acc[py, px, 1], grad_acc[py, px, 2], grad_acc[py, px, 3]
            Tf = T_final[py, px]
            T[q] = Tf
            ET[q] = Tf * grad_T[py, px]  # T_f dL/dT_f
            stop[q] = last[py, px] - start
            walk = max(walk, stop[q])
        for j in range(walk - 1, -1, -1):
            g = pair_gauss[start + j]
            mx, my, ca, cb, cc, op, cut = gd[g, 0], gd[g, 1], gd[g, 2], gd[g, 3], gd[g, 4], gd[g, 5], gd[g, 6]
            f0, f1, f2, f3 = gd[g, 7], gd[g, 8], gd[g, 9], gd[g, 10]
            for q in range(n):
                dx = mx - fx[q]
                dy = my - fy[q]
                power[q] = -0.5 * (ca * dx * dx + cc * dy * dy) - cb * dx * dy
            m = 0
            for q in range(n):  # without branches, as in the forward
                pw = power[q]
                hit[m] = q
                m += (j < stop[q]) & (not pw > 0.0) & (not pw < cut)
            d0 = d1 = d2 = d3 = d4 = d5 = d6 = d7 = d8 = d9 = 0.0
            for k in range(m):
                q = hit[k]
                pw = power[q]
                ex = math.exp(pw)
                raw = op * ex
                alpha = min(ALPHA_MAX, raw)
                if alpha < ALPHA_MIN:
                    continue
                om = 1.0 - alpha
                Tq = T[q] / om  # transmittance before this entry
                T[q] = Tq
                w = alpha * Tq
                gj = f0 * G0[q] + f1 * G1[q] + f2 * G2[q] + f3 * G3[q]
                d6 += w * G0[q]
                d7 += w * G1[q]
                d8 += w * G2[q]
                d9 += w * G3[q]
                if raw <= ALPHA_MAX:
                    dx = mx - fx[q]
                    dy = my - fy[q]
                    d_alpha = Tq * gj - (S[q] + ET[q]) / om
                    d_power = d_alpha * alpha
                    d0 -= d_power * (ca * dx + cb * dy)
                    d1 -= d_power * (cb * dx + cc * dy)
                    d2 -= 0.5 * d_power * dx * dx
                    d3 -= d_power * dx * dy
                    d4 -= 0.5 * d_power * dy * dy
                    d5 += d_alpha * ex
                S[q] += w * gj
            p = start + j
            d_pair[p, 0], d_pair[p, 1], d_pair[p, 2], d_pair[p, 3], d_pair[p, 4] = d0, d1, d2, d3, d4
            d_pair[p, 5], d_pair[p, 6], d_pair[p, 7], d_pair[p, 8], d_pair[p, 9] = d5, d6, d7, d8, d9
    return d_pair


@njit(cache=True)
def sum_pairs(d_pair, pair_gauss, n):
    """Per-Gaussian sums of per-pair rows, in pair order."""
    out = np.zeros((n, d_pair.shape[1]))
    for p in range(pair_gauss.shape[0]):
        g = pair_gauss[p]
        for j in range(d_pair.shape[1]):
            out[g, j] += d_pair[p, j]
    return out


@njit(parallel=True, cache=True)
def preprocess_backward(d_gd, means, log_scales, quats, logit, f_dc, f_rest, radii, degree, R, t, center,
                        fx, fy, cx, cy, W, H):
    """Chain rule from the per-Gaussian gradients ``d_gd`` (N, 10: as :func:`blend_backward`) to
    (d means, d log_scales, d quats, d logit, d f_dc, d f_rest, d means2d (N, 2))."""
    n = means.shape[0]
    d_means = np.zeros((n, 3))
    d_ls = np.zeros((n, 3))
    d_q = np.zeros((n, 4))
    d_logit = np.zeros(n)
    d_dc = np.zeros((n, 3))
    d_rest = np.zeros(f_rest.shape)
    d_m2d = np.zeros((n, 2))
    lox, hix, loy, hiy = _window(fx, fy, cx, cy, W, H)
    n_basis = (degree + 1) * (degree + 1)
    for chunk in prange((n + CHUNK - 1) // CHUNK):  # scratch arrays once per chunk, not per Gaussian
        Rq = np.empty((3, 3))
        T0 = np.empty(3)
        T1 = np.empty(3)
        A0 = np.empty(3)
        A1 = np.empty(3)
        s = np.empty(3)
        dT0 = np.empty(3)
        dT1 = np.empty(3)
        dRq = np.empty((3, 3))
        basis = np.zeros(16)
        gbx = np.zeros(16)
        gby = np.zeros(16)
        gbz = np.zeros(16)
        for i in range(chunk * CHUNK, min(n, (chunk + 1) * CHUNK)):
            if radii[i] == 0:
                continue
            dg = d_gd[i]
            X0, X1, X2 = float(means[i, 0]), float(means[i, 1]), float(means[i, 2])
            x = R[0, 0] * X0 + R[0, 1] * X1 + R[0, 2] * X2 + t[0]
            y = R[1, 0] * X0 + R[1, 1] * X1 + R[1, 2] * X2 + t[1]
            z = R[2, 0] * X0 + R[2, 1] * X1 + R[2, 2] * X2 + t[2]
            # ---- recompute the forward
            rx, ry = x / z, y / z
            cl_x = rx < lox or rx > hix
            cl_y = ry < loy or ry > hiy
            tx = min(max(rx, lox), hix) * z
            ty = min(max(ry, loy), hiy) * z
            inv_z = 1.0 / z
            ux, uz = fx * inv_z, -fx * tx * inv_z * inv_z
            vy, vz = fy * inv_z, -fy * ty * inv_z * inv_z
            qw, qx, qy, qz = float(quats[i, 0]), float(quats[i, 1]), float(quats[i, 2]), float(quats[i, 3])
            qlen = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            qn = max(qlen, 1e-12)
            nw, nx_, ny_, nz = qw / qn, qx / qn, qy / qn, qz / qn
            _rotation(nw, nx_, ny_, nz, Rq)
            for j in range(3):
                T0[j] = ux * R[0, j] + uz * R[2, j]
                T1[j] = vy * R[1, j] + vz * R[2, j]
            A0[:] = 0.0
            A1[:] = 0.0
            a = DILATION
            b = 0.0
            c = DILATION
            for k in range(3):
                s[k] = math.exp(float(log_scales[i, k]))
                for j in range(3):
                    A0[k] += T0[j] * Rq[j, k]
                    A1[k] += T1[j] * Rq[j, k]
                a += (A0[k] * s[k]) ** 2
                b += A0[k] * s[k] * A1[k] * s[k]
                c += (A1[k] * s[k]) ** 2
            det = a * c - b * b
            # ---- conic -> 2D covariance
            dca, dcb, dcc = dg[2], dg[3], dg[4]
            inv_det = 1.0 / det
            d_det = -(dca * c - dcb * b + dcc * a) * inv_det * inv_det
            da = dcc * inv_det + d_det * c
            db = -dcb * inv_det - 2.0 * b * d_det
            dc = dca * inv_det + d_det * a
            # ---- covariance -> TM = A diag(s) -> T rows, rotation, scales
            dT0[:] = 0.0
            dT1[:] = 0.0
            dRq[:] = 0.0
            for k in range(3):
                tm0, tm1 = A0[k] * s[k], A1[k] * s[k]
                d_tm0 = 2.0 * da * tm0 + db * tm1
                d_tm1 = 2.0 * dc * tm1 + db * tm0
                d_ls[i, k] = (d_tm0 * A0[k] + d_tm1 * A1[k]) * s[k]
                dA0, dA1 = d_tm0 * s[k], d_tm1 * s[k]
                for j in range(3):
                    dT0[j] += dA0 * Rq[j, k]
                    dT1[j] += dA1 * Rq[j, k]
                    dRq[j, k] += T0[j] * dA0 + T1[j] * dA1
            d_ux = dT0[0] * R[0, 0] + dT0[1] * R[0, 1] + dT0[2] * R[0, 2]
            d_uz = dT0[0] * R[2, 0] + dT0[1] * R[2, 1] + dT0[2] * R[2, 2]
            d_vy = dT1[0] * R[1, 0] + dT1[1] * R[1, 1] + dT1[2] * R[1, 2]
            d_vz = dT1[0] * R[2, 0] + dT1[1] * R[2, 1] + dT1[2] * R[2, 2]
            iz2 = inv_z * inv_z
            dz = -d_ux * fx * iz2 - d_vy * fy * iz2 + 2.0 * (d_uz * fx * tx + d_vz * fy * ty) * iz2 * inv_z
            d_tx = -d_uz * fx * iz2
            d_ty = -d_vz * fy * iz2
            dx_ = 0.0
            dy_ = 0.0
            if cl_x:  # tx = limit * z
                dz += d_tx * min(max(rx, lox), hix)
            else:  # tx = x
                dx_ += d_tx
            if cl_y:
                dz += d_ty * min(max(ry, loy), hiy)
            else:
                dy_ += d_ty
            # ---- 2D mean and depth
            du, dv = dg[0], dg[1]
            d_m2d[i, 0], d_m2d[i, 1] = du, dv
            ze = z + DIVIDE_EPS
            dx_ += du * fx / ze
            dy_ += dv * fy / ze
            dz += -(du * fx * x + dv * fy * y) / (ze * ze) + dg[9]
            # ---- rotation -> normalised quaternion -> quaternion
            gw = 2.0 * (-nz * dRq[0, 1] + ny_ * dRq[0, 2] + nz * dRq[1, 0] - nx_ * dRq[1, 2] - ny_ * dRq[2, 0]
                        + nx_ * dRq[2, 1])
            gx = 2.0 * (ny_ * dRq[0, 1] + nz * dRq[0, 2] + ny_ * dRq[1, 0] - 2 * nx_ * dRq[1, 1] - nw * dRq[1, 2]
                        + nz * dRq[2, 0] + nw * dRq[2, 1] - 2 * nx_ * dRq[2, 2])
            gy = 2.0 * (-2 * ny_ * dRq[0, 0] + nx_ * dRq[0, 1] + nw * dRq[0, 2] + nx_ * dRq[1, 0] + nz * dRq[1, 2]
                        - nw * dRq[2, 0] + nz * dRq[2, 1] - 2 * ny_ * dRq[2, 2])
            gz = 2.0 * (-2 * nz * dRq[0, 0] - nw * dRq[0, 1] + nx_ * dRq[0, 2] + nw * dRq[1, 0] - 2 * nz * dRq[1, 1]
                        + ny_ * dRq[1, 2] + nx_ * dRq[2, 0] + ny_ * dRq[2, 1])
            if qlen > 1e-12:
                dot = nw * gw + nx_ * gx + ny_ * gy + nz * gz
                d_q[i, 0] = (gw - nw * dot) / qlen
                d_q[i, 1] = (gx - nx_ * dot) / qlen
                d_q[i, 2] = (gy - ny_ * dot) / qlen
                d_q[i, 3] = (gz - nz * dot) / qlen
            else:
                d_q[i, 0], d_q[i, 1], d_q[i, 2], d_q[i, 3] = gw / qn, gx / qn, gy / qn, gz / qn
            # ---- opacity
            o = 1.0 / (1.0 + math.exp(-float(logit[i])))
            d_logit[i] = dg[5] * o * (1.0 - o)
            # ---- SH colour -> coefficients and direction
            ddx, ddy, ddz = X0 - center[0], X1 - center[1], X2 - center[2]
            dlen = math.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
            dn = max(dlen, 1e-12)
            ex, ey, ez = ddx / dn, ddy / dn, ddz / dn
            _sh_basis(ex, ey, ez, degree, basis)
            _sh_basis_grad(ex, ey, ez, degree, gbx, gby, gbz)
            g_ex = 0.0
            g_ey = 0.0
            g_ez = 0.0
            for ch in range(3):
                col = SH_C0 * f_dc[i, ch]
                for k in range(1, n_basis):
                    col += basis[k] * f_rest[i, k - 1, ch]
                if col + 0.5 < 0.0:
                    continue
                gc = dg[6 + ch]
                d_dc[i, ch] = SH_C0 * gc
                for k in range(1, n_basis):
                    coef = f_rest[i, k - 1, ch]
                    d_rest[i, k - 1, ch] = basis[k] * gc
                    g_ex += gbx[k] * coef * gc
                    g_ey += gby[k] * coef * gc
                    g_ez += gbz[k] * coef * gc
            if dlen > 1e-12:
                dot = ex * g_ex + ey * g_ey + ez * g_ez
                g_ex, g_ey, g_ez = (g_ex - ex * dot) / dlen, (g_ey - ey * dot) / dlen, (g_ez - ez * dot) / dlen
            else:
                g_ex, g_ey, g_ez = g_ex / dn, g_ey / dn, g_ez / dn
            # ---- view point -> world mean (x_cam = R X + t)
            for j in range(3):
                d_means[i, j] = R[0, j] * dx_ + R[1, j] * dy_ + R[2, j] * dz
            d_means[i, 0] += g_ex
            d_means[i, 1] += g_ey
            d_means[i, 2] += g_ez
    return d_means, d_ls, d_q, d_logit, d_dc, d_rest, d_m2d
