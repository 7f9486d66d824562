"""Held-out image quality of a 3DGS model (detection metrics live in :mod:`satsplat_addon.evaluate`):
SSIM, PSNR (per image, then averaged, as INRIA's ``metrics.py``), LPIPS when a network is
available locally, and how black the void stays.

LPIPS needs ImageNet backbone weights, which cannot be downloaded here. It is computed only from
(a) an LPIPS model file the user gives (``lpips_weights``: TorchScript ``.pt`` or
``torch.export`` ``.pt2``, a module mapping two NCHW images in [-1, 1] to distances, e.g. the
``lpips`` package's network exported where its weights exist), or (b) the ``lpips`` package when its torchvision backbone
weights are already in the torch hub cache. Otherwise the result says LPIPS is unavailable and why.

Void statistics, over the held-out views' void pixels (black space, :mod:`.data`): the mean
rendered alpha and the mean and 99.9th percentile of the rendered brightness; a model with
floaters in black space has visible alpha there.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..errors import SatSplatError
from ..gaussians import GaussianModel
from ..render import render
from .data import View
from .losses import psnr, ssim

_ALEX = "alexnet-owt-7be5be79.pth"  # torchvision's AlexNet weights file, what lpips(net="alex") loads


@dataclass
class LpipsStatus:
    available: bool
    reason: str
    fn: object = None  # callable(img (H,W,3), ref (H,W,3)) -> float


def lpips_status(weights: str | os.PathLike | None = None, device="cpu") -> LpipsStatus:
    """Find an LPIPS network without downloading anything (module docstring)."""
    if weights:
        path = Path(weights)
        if not path.exists():
            raise SatSplatError("LPIPS model file not found", path)
        try:
            if path.suffix == ".pt2":  # torch.export.save
                net = torch.export.load(str(path)).module()
            else:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DeprecationWarning)
                    net = torch.jit.load(str(path), map_location=device).eval()
        except Exception as e:  # torch raises many kinds for a file that is not a model
            raise SatSplatError(f"not a TorchScript or torch.export LPIPS model: {e}", path) from None
        return LpipsStatus(True, f"LPIPS model {path}", _wrap(net))
    try:
        import lpips
    except ImportError:
        return LpipsStatus(False, "LPIPS not computed: the 'lpips' package is not installed and no LPIPS model "
                                  "file was given (its backbone weights cannot be downloaded here)")
    cached = Path(torch.hub.get_dir()) / "checkpoints" / _ALEX
    if not cached.exists():
        return LpipsStatus(False, f"LPIPS not computed: the AlexNet backbone weights are not on disk ({cached}) "
                                  "and cannot be downloaded here")
    net = lpips.LPIPS(net="alex", verbose=False).to(device).eval()
    return LpipsStatus(True, f"lpips package (alex), backbone {cached}", _wrap(net))


def _wrap(net):
    def fn(img: torch.Tensor, ref: torch.Tensor) -> float:
        a = img.permute(2, 0, 1).unsqueeze(0).float() * 2 - 1
        b = ref.permute(2, 0, 1).unsqueeze(0).float() * 2 - 1
        return float(torch.as_tensor(net(a, b)).mean())

    return fn


@dataclass
class ImageQuality:
    psnr: float
    ssim: float
    lpips: float | None
    lpips_note: str
    void_alpha: float  # mean rendered alpha over void pixels
    void_rgb_mean: float  # mean rendered brightness over void pixels
    void_rgb_p999: float  # 99.9th percentile of it
    views: int
    per_view: list = field(default_factory=list)

    def to_json(self) -> dict:
        return {"psnr": self.psnr, "ssim": self.ssim, "lpips": self.lpips, "lpips_note": self.lpips_note,
                "void_alpha": self.void_alpha, "void_rgb_mean": self.void_rgb_mean,
                "void_rgb_p999": self.void_rgb_p999, "views": self.views, "per_view": self.per_view}


def render_views(model: GaussianModel, views: list[View], background=(0.0, 0.0, 0.0), sh_degree=None,
                 block_size: int = 8, backend: str = "auto"):
    """Yield (view, rgb (H,W,3), alpha (H,W)) renders without autograd."""
    with torch.inference_mode():
        for v in views:
            out = render(model, v.camera, background=background, sh_degree=sh_degree, block_size=block_size,
                         backend=backend)
            yield v, out.rgb.clamp(0.0, 1.0), out.alpha


def evaluate(model: GaussianModel, views: list[View], background=(0.0, 0.0, 0.0), sh_degree=None,
             lpips: LpipsStatus | None = None, save_dir: str | os.PathLike | None = None,
             block_size: int = 8, backend: str = "auto") -> ImageQuality:
    """Metrics of ``model`` on ``views`` (module docstring); ``save_dir`` also writes the renders."""
    if not views:
        raise SatSplatError("no held-out views to evaluate (test_every is 0 or the scene is too small)")
    lpips = lpips if lpips is not None else LpipsStatus(False, "LPIPS not requested")
    rows, void_alpha, void_rgb = [], [], []
    for v, rgb, alpha in render_views(model, views, background, sh_degree, block_size, backend):
        ref = v.image
        row = {"name": v.camera.name, "psnr": psnr(rgb, ref), "ssim": float(ssim(rgb, ref))}
        if lpips.available:
            row["lpips"] = lpips.fn(rgb, ref)
        if bool(v.void.any()):
            void_alpha.append(alpha[v.void].double().cpu())
            void_rgb.append(rgb[v.void].max(dim=-1).values.double().cpu())
        rows.append(row)
        if save_dir is not None:
            from ..io.images import write_image

            write_image(Path(save_dir) / v.camera.name, rgb.cpu().numpy())
    va = torch.cat(void_alpha) if void_alpha else torch.zeros(1, dtype=torch.float64)
    vr = torch.cat(void_rgb) if void_rgb else torch.zeros(1, dtype=torch.float64)
    return ImageQuality(
        psnr=float(np.mean([r["psnr"] for r in rows])), ssim=float(np.mean([r["ssim"] for r in rows])),
        lpips=float(np.mean([r["lpips"] for r in rows])) if lpips.available else None, lpips_note=lpips.reason,
        void_alpha=float(va.mean()), void_rgb_mean=float(vr.mean()),
        void_rgb_p999=float(torch.quantile(vr.float()[:1 << 24], 0.999)), views=len(rows), per_view=rows)
