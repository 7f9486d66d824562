"""Which Gaussians each pixel block blends, in depth order (INRIA's duplicate-and-sort step).

INRIA assigns a Gaussian to every 16x16 tile of its tile rectangle and evaluates it at every
pixel of those tiles (pixels are never tested against the radius). We keep that rule and add
one that cannot change the image: a pixel only receives a Gaussian whose alpha reaches 1/255,
i.e. whose Mahalanobis distance satisfies ``d^T Sigma^-1 d <= 2 ln(255 o)``. So a Gaussian is
paired with a ``block x block`` pixel block (block divides 16) only if the block lies in one of
its tiles and the square of the block's pixel centres may meet that ellipse: it meets the
ellipse's bounding box and is not separated from it along the ellipse's minor axis (two
separating-axis tests, conservative, with a safety margin for rounding). Blocks therefore blend
exactly what INRIA's tiles blend, minus entries INRIA would skip at every pixel of the block.

Pairs are ordered by block, then by depth (stable: equal depths keep the Gaussian order, as
INRIA's stable radix sort of ``tile << 32 | depth`` does).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .constants import ALPHA_MIN, CULL_MARGIN_ABS, CULL_MARGIN_REL, TILE


@dataclass(frozen=True)
class BlockGrid:
    """The image cut into ``size x size`` pixel blocks (INRIA pixel frame: centres at integers)."""

    size: int
    width: int
    height: int

    def __post_init__(self):
        if self.size not in (1, 2, 4, 8, 16):
            raise ValueError(f"block size must divide {TILE}, got {self.size}")

    @property
    def nx(self) -> int:
        return (self.width + self.size - 1) // self.size

    @property
    def ny(self) -> int:
        return (self.height + self.size - 1) // self.size

    @property
    def count(self) -> int:
        return self.nx * self.ny

    def centers(self, blocks: torch.Tensor, dtype) -> torch.Tensor:
        """(P, 2) pixel coordinates of the centres of the given block ids."""
        half = (self.size - 1) / 2.0
        bx = (blocks % self.nx).to(dtype)
        by = (blocks // self.nx).to(dtype)
        return torch.stack([bx * self.size + half, by * self.size + half], dim=-1)

    def local_pixels(self, dtype, device) -> torch.Tensor:
        """(size*size, 3) rows ``(x - cx, y - cy, 1)`` of a block's pixels relative to its centre, row-major."""
        half = (self.size - 1) / 2.0
        r = torch.arange(self.size, dtype=dtype, device=device) - half
        yy, xx = torch.meshgrid(r, r, indexing="ij")
        return torch.stack([xx.reshape(-1), yy.reshape(-1), torch.ones(self.size * self.size, dtype=dtype,
                                                                        device=device)], dim=-1)


@dataclass(frozen=True)
class Pairs:
    """Gaussian-block pairs sorted by (block, depth)."""

    gaussian: torch.Tensor  # (P,) index into the Gaussians given to build_pairs
    block: torch.Tensor  # (P,) block id (row-major over the block grid)
    blocks: torch.Tensor  # (B,) ids of blocks with at least one pair, ascending
    starts: torch.Tensor  # (B,) first pair of each of those blocks
    counts: torch.Tensor  # (B,) number of pairs of each of those blocks


def depth_order(depths: torch.Tensor) -> torch.Tensor:
    """Stable ascending order of positive depths (sorted by their float bits, as INRIA's key does)."""
    bits = {torch.float32: torch.int32, torch.float64: torch.int64}.get(depths.dtype)
    if bits is None:
        return torch.argsort(depths, stable=True)
    return torch.argsort(depths.contiguous().view(bits), stable=True)


@torch.no_grad()
def build_pairs(means2d: torch.Tensor, cov2d: torch.Tensor, opacities: torch.Tensor, depths: torch.Tensor,
                rect_min: torch.Tensor, rect_max: torch.Tensor, grid: BlockGrid, cull: bool = True) -> Pairs:
    """Pair each Gaussian with the blocks it may colour (module docstring); ``cull=False`` keeps
    INRIA's plain tile rule (every block of every tile of the rectangle). Depths must be positive
    (Gaussians in front of the near plane)."""
    device = means2d.device
    s = grid.size
    per_tile = TILE // s
    bx0, by0 = (rect_min * per_tile).unbind(-1)
    bx1, by1 = torch.minimum(rect_max * per_tile, torch.tensor([grid.nx, grid.ny], device=device)).unbind(-1)
    a, b, c = cov2d.unbind(-1)
    mx, my = means2d.unbind(-1)
    if cull:
        bound = 2.0 * torch.log(torch.clamp_min(opacities, 1e-30) / ALPHA_MIN)
        bound = torch.where(bound > 0, bound * (1 + CULL_MARGIN_REL) + CULL_MARGIN_ABS, bound)
        hx = torch.sqrt(torch.clamp_min(bound * a, 0))
        hy = torch.sqrt(torch.clamp_min(bound * c, 0))
        # blocks whose pixel-centre range [k s, k s + s - 1] meets [m - h, m + h]
        bx0 = torch.maximum(bx0, torch.ceil((mx - hx - (s - 1)) / s).long())
        bx1 = torch.minimum(bx1, torch.floor((mx + hx) / s).long() + 1)
        by0 = torch.maximum(by0, torch.ceil((my - hy - (s - 1)) / s).long())
        by1 = torch.minimum(by1, torch.floor((my + hy) / s).long() + 1)
    wx = torch.clamp_min(bx1 - bx0, 0)
    n = wx * torch.clamp_min(by1 - by0, 0)
    if cull:
        n = torch.where(bound > 0, n, torch.zeros_like(n))

    order = depth_order(depths)
    n_sorted = torch.index_select(n, 0, order)
    total = int(n_sorted.sum())
    gauss = torch.repeat_interleave(order, n_sorted, output_size=total)
    first = torch.cumsum(n_sorted, 0) - n_sorted
    local = torch.arange(total, device=device) - torch.repeat_interleave(first, n_sorted, output_size=total)
    x0, y0, w = torch.index_select(torch.stack([bx0, by0, wx], dim=1), 0, gauss).unbind(1)
    row = torch.div(local, w, rounding_mode="floor")
    kx = x0 + (local - row * w)
    ky = y0 + row
    block = ky * grid.nx + kx

    if cull and total:
        # separating axis along the ellipse's minor axis e: the block (its square of pixel
        # centres) cannot reach the ellipse when |e . (block centre - mean)| exceeds the
        # ellipse's half-width sqrt(bound * lambda_min) plus the square's half-width along e
        mid = 0.5 * (a + c)
        lam = mid - torch.sqrt(torch.clamp_min(mid * mid - (a * c - b * b), 0))
        e1 = torch.stack([b, lam - a], dim=-1)
        e2 = torch.stack([lam - c, b], dim=-1)
        e = torch.where((e1.norm(dim=-1) >= e2.norm(dim=-1))[:, None], e1, e2)
        e = e / torch.clamp_min(e.norm(dim=-1, keepdim=True), 1e-30)
        e = torch.where((e.norm(dim=-1) > 0.5)[:, None], e, torch.tensor([1.0, 0.0], dtype=e.dtype, device=device))
        ex, ey = e.unbind(-1)
        reach = (torch.sqrt(torch.clamp_min(bound * lam, 0)) * (1 + CULL_MARGIN_REL) + CULL_MARGIN_ABS
                 + 0.5 * (s - 1) * (ex.abs() + ey.abs()))
        per_gaussian = torch.stack([ex, ey, ex * mx + ey * my, reach], dim=1)
        gex, gey, gem, greach = torch.index_select(per_gaussian, 0, gauss).unbind(1)
        half = 0.5 * (s - 1)
        keep = (gex * (kx * s + half) + gey * (ky * s + half) - gem).abs() <= greach
        gauss, block = torch.masked_select(gauss, keep), torch.masked_select(block, keep)

    # stable sort by block keeps the depth order within each block (small integer keys sort fastest)
    key_dtype = torch.int16 if grid.count < 2 ** 15 else torch.int32 if grid.count < 2 ** 31 else torch.int64
    block_key, perm = torch.sort(block.to(key_dtype), stable=True)
    block = block_key.long()
    gauss = torch.index_select(gauss, 0, perm)
    blocks, counts = torch.unique_consecutive(block, return_counts=True)
    starts = torch.cumsum(counts, 0) - counts
    return Pairs(gauss, block, blocks, starts, counts)
