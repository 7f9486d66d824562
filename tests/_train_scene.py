"""A tiny synthetic scene for the trainer's tests: a ground-truth Gaussian model (coloured blobs on
a box's faces) rendered with the project renderer from an orbit, written in the scene layout of docs/conventions.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from conftest import orbit_cameras
from satsplat_addon.gaussians import GaussianModel
from satsplat_addon.io.images import write_image
from satsplat_addon.poses import write_colmap_text, write_transforms_json
from satsplat_addon.render import render


def ground_truth(n: int = 400, seed: int = 0) -> GaussianModel:
    """Flat-ish coloured Gaussians on the faces of a 1.6 m box (colour varies per face and position)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-0.8, 0.8, (n, 3))
    face = rng.integers(0, 3, n)
    pts[np.arange(n), face] = rng.choice([-0.8, 0.8], n)
    rgb = np.clip(0.5 + 0.45 * np.stack([np.sin(3 * pts[:, 0] + face), np.cos(2 * pts[:, 1] - face),
                                          np.sin(2.5 * pts[:, 2] + 1.0)], 1), 0.05, 0.95)
    log_s = np.full((n, 3), np.log(0.09))
    log_s[np.arange(n), face] = np.log(0.01)  # flat along the face normal
    return GaussianModel.from_numpy(means=pts, f_dc=(rgb - 0.5) / 0.28209479177387814, opacity=np.full(n, 2.5),
                                    log_scales=log_s, quats=np.tile([1.0, 0, 0, 0], (n, 1)))


def make_scene(folder: Path, views: int = 10, width: int = 48, height: int = 36, points: int = 300,
               point_noise: float = 0.05, seed: int = 0, with_points: bool = True,
               with_alpha: bool = False) -> tuple[Path, GaussianModel]:
    """Render the ground truth from ``views`` orbit cameras into ``folder`` (images/, sparse/0, transforms.json).

    The 3D points are noisy samples of the ground truth's means with noisy colours (a stand-in for SfM).
    ``with_alpha``: RGBA images (straight alpha = the render's coverage, as Cycles' transparent film).
    """
    rng = np.random.default_rng(seed + 1)
    gt = ground_truth(seed=seed)
    cams = orbit_cameras(views, radius=4.5, width=width, height=height, f=0.9 * width, seed=seed)
    (folder / "images").mkdir(parents=True, exist_ok=True)
    with torch.no_grad():
        for cam in cams:
            out = render(gt, cam)
            rgb, alpha = out.rgb.clamp(0, 1).numpy(), out.alpha.numpy()
            if with_alpha:  # un-premultiply (the trainer premultiplies again)
                rgb = np.where(alpha[..., None] > 1e-6, rgb / np.maximum(alpha[..., None], 1e-6), 0.0)
            write_image(folder / "images" / cam.name, np.clip(rgb, 0, 1), alpha if with_alpha else None)
    xyz = rgb = None
    if with_points:
        idx = rng.choice(len(gt), size=min(points, len(gt)), replace=False)
        xyz = gt.means[idx].numpy() + rng.normal(scale=point_noise, size=(len(idx), 3))
        col = gt.f_dc[idx].numpy() * 0.28209479177387814 + 0.5 + rng.normal(scale=0.1, size=(len(idx), 3))
        rgb = (np.clip(col, 0, 1) * 255).astype(np.uint8)
    write_colmap_text(folder / "sparse" / "0", cams, xyz, rgb)
    write_transforms_json(folder / "transforms.json", cams)
    return folder, gt
