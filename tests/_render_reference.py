"""Independent float64 reference of INRIA's 3DGS forward pass, for the tests only.

Written from INRIA's rasterizer as documented (docs/conventions.md, "Rendering"), following its structure rather
than the renderer's: the view and projection matrices with ``ndc2Pix`` and integer pixel
centres, the glm-style quaternion matrix, the conic and its ``power`` formula, and per pixel the
sequential front-to-back loop (one Gaussian after the other, in depth order, over the pixels of
its tile rectangle) with the 1/255 skip and the early stop. Torch is used as the array library
so that autograd of this reference gives the exact gradient of the same piecewise function;
nothing from ``satsplat_addon.render`` is imported.

The off-centre principal point (the project's extension) is a shift of the image plane by
``(cx - W/2, cy - H/2)`` pixels: of the 2D mean and of the Jacobian's clamp window.
"""

from __future__ import annotations

import math

import numpy as np
import torch

C0 = 0.28209479177387814
C1 = 0.4886025119029199
C2 = [1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792, 0.5462742152960396]
C3 = [-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154, -0.4570457994644658,
      1.445305721320277, -0.5900435899266435]
#: Relative distance to a threshold (alpha 1/255, T 1e-4, near plane, integer rounding) within
#: which float32 arithmetic may take the other branch; such pixels are reported as ``fragile``.
FRAGILE_REL = 1e-4
KEYS = ("means", "f_dc", "f_rest", "opacity", "log_scales", "quats")


def _projection_matrix(znear, zfar, tan_x, tan_y):
    """INRIA's getProjectionMatrix (column-vector convention)."""
    top, right = tan_y * znear, tan_x * znear
    bottom, left = -top, -right
    P = np.zeros((4, 4))
    P[0, 0] = 2 * znear / (right - left)
    P[1, 1] = 2 * znear / (top - bottom)
    P[0, 2] = (right + left) / (right - left)
    P[1, 2] = (top + bottom) / (top - bottom)
    P[3, 2] = 1.0
    P[2, 2] = zfar / (zfar - znear)
    P[2, 3] = -(zfar * znear) / (zfar - znear)
    return P


def _ndc2pix(v, S):
    return ((v + 1.0) * S - 1.0) * 0.5


def _sh_color(sh, d, degree):
    """sh (N, 16, 3) coefficient-major, d (N, 3) unit directions -> (N, 3)."""
    x, y, z = (d[:, i:i + 1] for i in range(3))
    res = C0 * sh[:, 0]
    if degree > 0:
        res = res - C1 * y * sh[:, 1] + C1 * z * sh[:, 2] - C1 * x * sh[:, 3]
    if degree > 1:
        xx, yy, zz, xy, yz, xz = x * x, y * y, z * z, x * y, y * z, x * z
        res = (res + C2[0] * xy * sh[:, 4] + C2[1] * yz * sh[:, 5] + C2[2] * (2 * zz - xx - yy) * sh[:, 6]
               + C2[3] * xz * sh[:, 7] + C2[4] * (xx - yy) * sh[:, 8])
    if degree > 2:
        res = (res + C3[0] * y * (3 * xx - yy) * sh[:, 9] + C3[1] * xy * z * sh[:, 10]
               + C3[2] * y * (4 * zz - xx - yy) * sh[:, 11] + C3[3] * z * (2 * zz - 3 * xx - 3 * yy) * sh[:, 12]
               + C3[4] * x * (4 * zz - xx - yy) * sh[:, 13] + C3[5] * z * (xx - yy) * sh[:, 14]
               + C3[6] * x * (xx - 3 * yy) * sh[:, 15])
    return torch.clamp(res + 0.5, min=0.0)


def _glm_cov3d(scale, q):
    """INRIA computeCov3D: R = glm::mat3(a0..a8) (column-major), M = S * R, Sigma = M^T M."""
    q = q / q.norm(dim=1, keepdim=True)
    r, x, y, z = q.unbind(1)
    a = torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - r * z), 2 * (x * z + r * y),
        2 * (x * y + r * z), 1 - 2 * (x * x + z * z), 2 * (y * z - r * x),
        2 * (x * z - r * y), 2 * (y * z + r * x), 1 - 2 * (x * x + y * y),
    ], 1).reshape(-1, 3, 3)  # a[:, j] is glm column j
    R_glm = a.transpose(1, 2)  # as a (row, column) array
    M = scale[:, :, None] * R_glm  # S * R with S diagonal
    return M.transpose(1, 2) @ M


def as_tensors(params: dict) -> dict:
    return {k: torch.as_tensor(np.asarray(params[k]) if not torch.is_tensor(params[k]) else params[k],
                               dtype=torch.float64) for k in KEYS}


def reference_render(params: dict, camera, background=(0.0, 0.0, 0.0), sh_degree=None, mean2d_offset=None,
                     tile_rule=True):
    """Render raw INRIA parameters (dict of numpy arrays or float64 tensors: means, f_dc, f_rest
    (N, K, 3), opacity, log_scales, quats) from a project ``Camera``.

    Returns dict(rgb (H, W, 3), alpha, depth (alpha-blended), radii (N,), stopped_pixels, fragile):
    ``fragile`` (H, W) marks pixels where a decision (skip, stop, radius, tile rectangle, near
    plane) is within ``FRAGILE_REL`` of its threshold, so float32 may legitimately differ there.
    ``mean2d_offset`` (N, 2) pixels is added to the projected means (finite differences of the
    screen gradient); ``tile_rule=False`` evaluates every Gaussian at every pixel.
    """
    p = as_tensors(params) if not all(torch.is_tensor(params[k]) for k in KEYS) else params
    means, f_dc, f_rest = p["means"], p["f_dc"], p["f_rest"]
    n = means.shape[0]
    sh_all = torch.cat([f_dc[:, None, :], f_rest], dim=1)
    degree = int(round(math.sqrt(sh_all.shape[1]))) - 1 if sh_degree is None else sh_degree
    opac = torch.sigmoid(p["opacity"])
    scale = torch.exp(p["log_scales"])

    W, H = camera.width, camera.height
    fx, fy = camera.fx, camera.fy
    tan_x, tan_y = W / (2 * fx), H / (2 * fy)
    shift = torch.tensor([camera.cx - W / 2.0, camera.cy - H / 2.0], dtype=torch.float64)
    view = np.eye(4)
    view[:3, :3] = camera.R
    view[:3, 3] = camera.t
    full = torch.tensor(_projection_matrix(0.01, 100.0, tan_x, tan_y) @ view)
    view = torch.tensor(view)
    campos = torch.tensor(-camera.R.T @ camera.t)
    gx, gy = (W + 15) // 16, (H + 15) // 16

    Xh = torch.cat([means, torch.ones(n, 1, dtype=torch.float64)], 1)
    p_view = Xh @ view.T
    p_hom = Xh @ full.T
    p_proj = p_hom[:, :3] / (p_hom[:, 3:4] + 1e-7)
    Sigma = _glm_cov3d(scale, p["quats"])
    tz = p_view[:, 2]
    limx, limy = 1.3 * tan_x, 1.3 * tan_y
    ox, oy = float(shift[0]) / fx, float(shift[1]) / fy  # the window moves with the principal point
    tx = torch.clamp(p_view[:, 0] / tz, -limx - ox, limx - ox) * tz
    ty = torch.clamp(p_view[:, 1] / tz, -limy - oy, limy - oy) * tz
    J = torch.zeros(n, 2, 3, dtype=torch.float64)
    J[:, 0, 0] = fx / tz
    J[:, 0, 2] = -fx * tx / (tz * tz)
    J[:, 1, 1] = fy / tz
    J[:, 1, 2] = -fy * ty / (tz * tz)
    Tm = J @ view[:3, :3]
    cov = Tm @ Sigma @ Tm.transpose(1, 2)
    a, b, c = cov[:, 0, 0] + 0.3, cov[:, 0, 1], cov[:, 1, 1] + 0.3
    det = a * c - b * b
    conic = torch.stack([c / det, -b / det, a / det], 1)
    point = torch.stack([_ndc2pix(p_proj[:, 0], W), _ndc2pix(p_proj[:, 1], H)], 1) + shift
    if mean2d_offset is not None:
        point = point + torch.as_tensor(mean2d_offset, dtype=torch.float64)
    d = means - campos
    color = _sh_color(sh_all, d / d.norm(dim=1, keepdim=True), degree)

    gauss = []
    radii = np.zeros(n, dtype=np.int64)
    fragile = torch.zeros(H, W, dtype=torch.bool)  # pixels where a float32 renderer may decide otherwise

    def near_integer(v, lo=-math.inf, hi=math.inf):  # rounding that float32 may take the other way
        return lo < v < hi and abs(v - round(v)) < 0.01 * FRAGILE_REL * max(1.0, abs(v))
    tz_, det_, a_, c_, point_ = (v.detach() for v in (tz, det, a, c, point))
    for i in range(n):  # INRIA's per-Gaussian culling, one at a time
        if float(tz_[i]) <= 0.2 or float(det_[i]) == 0.0:
            continue
        mid = 0.5 * float(a_[i] + c_[i])
        lam1 = mid + math.sqrt(max(0.1, mid * mid - float(det_[i])))
        lam2 = mid - math.sqrt(max(0.1, mid * mid - float(det_[i])))
        radius = math.ceil(3.0 * math.sqrt(max(lam1, lam2)))
        px, py = float(point_[i, 0]), float(point_[i, 1])
        rmin = (min(gx, max(0, int((px - radius) / 16))), min(gy, max(0, int((py - radius) / 16))))
        rmax = (min(gx, max(0, int((px + radius + 15) / 16))), min(gy, max(0, int((py + radius + 15) / 16))))
        if abs(float(tz_[i]) - 0.2) < FRAGILE_REL or near_integer(3.0 * math.sqrt(max(lam1, lam2))) or any(
                near_integer(v, 0, g) for v, g in (((px - radius) / 16, gx), ((py - radius) / 16, gy),
                                                   ((px + radius + 15) / 16, gx), ((py + radius + 15) / 16, gy))):
            r = radius + 1
            fragile[max(0, int((py - r) / 16)) * 16:max(0, int((py + r + 15) / 16)) * 16,
                    max(0, int((px - r) / 16)) * 16:max(0, int((px + r + 15) / 16)) * 16] = True
        if (rmax[0] - rmin[0]) * (rmax[1] - rmin[1]) == 0:
            continue
        radii[i] = radius
        gauss.append((float(tz_[i]), i, rmin, rmax))

    gauss.sort(key=lambda g: (g[0], g[1]))
    ys, xs = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64),
                            indexing="ij")
    T = torch.ones(H, W, dtype=torch.float64)
    C = torch.zeros(H, W, 3, dtype=torch.float64)
    D = torch.zeros(H, W, dtype=torch.float64)
    done = torch.zeros(H, W, dtype=torch.bool)
    for _, i, rmin, rmax in gauss:
        if tile_rule:
            sl = (slice(rmin[1] * 16, rmax[1] * 16), slice(rmin[0] * 16, rmax[0] * 16))
        else:
            sl = (slice(0, H), slice(0, W))
        dx = point[i, 0] - xs[sl]
        dy = point[i, 1] - ys[sl]
        power = -0.5 * (conic[i, 0] * dx * dx + conic[i, 2] * dy * dy) - conic[i, 1] * dx * dy
        alpha = torch.clamp(opac[i] * torch.exp(power), max=0.99)
        skip = (power > 0) | (alpha < 1.0 / 255.0) | done[sl]
        T_sl = T[sl]
        test_T = T_sl * (1 - alpha)
        stop = ~skip & (test_T < 1e-4)
        with torch.no_grad():
            live = ~done[sl]
            fragile[sl] |= live & ((alpha - 1.0 / 255.0).abs() < FRAGILE_REL / 255.0)
            fragile[sl] |= live & (alpha >= 1.0 / 255.0) & ((test_T - 1e-4).abs() < FRAGILE_REL * 1e-4)
        add = ~skip & ~stop
        weight = torch.where(add, alpha * T_sl, torch.zeros_like(alpha))
        C = C.clone()
        C[sl] = C[sl] + weight[..., None] * color[i]
        D = D.clone()
        D[sl] = D[sl] + weight * tz[i]
        T = T.clone()
        T[sl] = torch.where(add, test_T, T_sl)
        done[sl] |= stop
    rgb = C + T[..., None] * torch.tensor(background, dtype=torch.float64)
    return dict(rgb=rgb, alpha=1.0 - T, depth=D, radii=radii, stopped_pixels=int(done.sum()), fragile=fragile)
