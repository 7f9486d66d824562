"""Initial Gaussians: from the scene's 3D points with colours (INRIA), or random in the view volume.

From points (INRIA's ``create_from_pcd``): means = points, ``f_dc = RGB2SH(rgb) = (rgb - 0.5) / C0``,
higher SH zero, opacity ``logit(0.1)``, identity rotation, isotropic scale = sqrt of the mean
squared distance to the 3 nearest other points (INRIA's ``distCUDA2``, floored at 1e-7), computed
here exactly with chunked ``torch.cdist`` + ``topk`` over Z-order boxes instead of simple_knn.

Without points: ``count`` means uniform in the sphere every camera sees around the attention
centre (:func:`.data.view_sphere`), random colours, the same scale rule.
"""

from __future__ import annotations

import numpy as np
import torch

from ..gaussians import GaussianModel
from ..gaussians.activations import inverse_sigmoid
from ..render.sh import SH_C0


def rgb_to_sh(rgb):
    return (rgb - 0.5) / SH_C0


def _morton_order(p: torch.Tensor, bits: int = 10) -> torch.Tensor:
    """Permutation sorting points along a Z-order curve of a 2^bits grid over their bounding box."""
    lo, hi = p.min(0).values, p.max(0).values
    q = ((p - lo) / torch.clamp_min(hi - lo, 1e-12) * (2 ** bits - 1)).long()
    code = torch.zeros(p.shape[0], dtype=torch.long, device=p.device)
    for b in range(bits):
        for axis in range(3):
            code |= ((q[:, axis] >> b) & 1) << (3 * b + axis)
    return torch.argsort(code)


def mean_sq_dist_knn(points: torch.Tensor, k: int = 3, chunk: int = 256, max_elems: int = 1 << 23) -> torch.Tensor:
    """(N,) mean squared distance of each point to its ``k`` nearest other points (exact).

    Points are sorted along a Z-order curve and taken ``chunk`` at a time; a chunk's k-th
    nearest distance within itself bounds its true one, so only the points inside the chunk's
    bounding box grown by that bound can be neighbours, and ``cdist`` + ``topk`` runs against
    those alone (the idea of INRIA's simple_knn boxes). Fewer than ``k + 1`` points: the mean over
    the others; a single point gets 1.0.
    """
    n = points.shape[0]
    if n == 1:
        return torch.ones(1, dtype=points.dtype, device=points.device)
    k = min(k, n - 1)
    p = points.double()
    order = _morton_order(p)
    sp = p[order]
    out = torch.empty(n, dtype=torch.float64, device=points.device)
    for s in range(0, n, chunk):
        q = sp[s:s + chunk]
        if q.shape[0] > k:
            inner = torch.cdist(q, q).square_().fill_diagonal_(float("inf"))
            bound = torch.topk(inner, k, dim=1, largest=False).values[:, -1].max().sqrt()
            lo, hi = q.min(0).values - bound, q.max(0).values + bound
            cand = torch.nonzero(((sp >= lo) & (sp <= hi)).all(dim=1)).squeeze(1)
        else:
            cand = torch.arange(n, device=points.device)
        rows = max(1, max_elems // max(int(cand.numel()), 1))
        for r in range(0, q.shape[0], rows):
            d2 = torch.cdist(q[r:r + rows], sp[cand]).square_()
            own = torch.arange(s + r, s + r + d2.shape[0], device=points.device)
            d2[cand.unsqueeze(0) == own.unsqueeze(1)] = float("inf")  # the point itself
            out[s + r:s + r + d2.shape[0]] = torch.topk(d2, k, dim=1, largest=False).values.mean(dim=1)
    result = torch.empty_like(out)
    result[order] = out
    return result.to(points.dtype)


def gaussians_from_points(xyz, rgb, sh_degree: int, opacity: float = 0.1, dtype=torch.float32,
                          device=None) -> GaussianModel:
    """INRIA's initialisation from points ``xyz`` (N, 3) with colours ``rgb`` (N, 3) in [0, 1]."""
    means = torch.as_tensor(np.asarray(xyz, dtype=np.float64), dtype=dtype, device=device)
    colours = torch.as_tensor(np.asarray(rgb, dtype=np.float64), dtype=dtype, device=device)
    n = means.shape[0]
    dist2 = torch.clamp_min(mean_sq_dist_knn(means), 1e-7)
    k = (sh_degree + 1) ** 2 - 1
    return GaussianModel(
        means=means,
        f_dc=rgb_to_sh(colours),
        f_rest=torch.zeros((n, k, 3), dtype=dtype, device=device),
        opacity=torch.full((n,), float(inverse_sigmoid(np.float64(opacity))), dtype=dtype, device=device),
        log_scales=torch.log(torch.sqrt(dist2)).unsqueeze(1).repeat(1, 3),
        quats=torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=dtype, device=device).repeat(n, 1),
    )


def random_points_in_sphere(count: int, centre, radius: float, rng: np.random.Generator) -> np.ndarray:
    """``count`` points uniform in a ball."""
    d = rng.normal(size=(count, 3))
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    r = radius * rng.random(count) ** (1.0 / 3.0)
    return np.asarray(centre, dtype=np.float64) + d * r[:, None]


def initial_gaussians(points_xyz, points_rgb, sh_degree: int, centre, radius: float, rng: np.random.Generator,
                      max_points: int = 100_000, random_count: int = 20_000, opacity: float = 0.1,
                      dtype=torch.float32, device=None) -> tuple[GaussianModel, str]:
    """(model, how) from the scene's points (subsampled to ``max_points``), or random ones when there are none."""
    if points_xyz is not None and len(points_xyz) > 0:
        xyz = np.asarray(points_xyz, dtype=np.float64)
        rgb = np.asarray(points_rgb, dtype=np.float64) / 255.0
        how = f"{len(xyz)} scene points"
        if max_points and len(xyz) > max_points:
            keep = np.sort(rng.choice(len(xyz), size=max_points, replace=False))
            xyz, rgb = xyz[keep], rgb[keep]
            how += f" subsampled to {max_points}"
        return gaussians_from_points(xyz, rgb, sh_degree, opacity, dtype, device), how
    xyz = random_points_in_sphere(random_count, centre, radius, rng)
    rgb = rng.random((random_count, 3))
    how = f"{random_count} random points in the view sphere (centre {np.round(centre, 3).tolist()}, " \
          f"radius {radius:.3g}): the scene has no 3D points"
    return gaussians_from_points(xyz, rgb, sh_degree, opacity, dtype, device), how
