"""A tiny scene folder rendered from a synthetic Gaussian satellite (the scene layout of docs/conventions.md).

``images/`` (renders of the model), ``sparse/0`` (COLMAP text), ``annotations.json`` (COCO:
the alpha mask's box as one 'body') and ``gaussians.ply``. Shared by the pipeline and the
Blender tests so both run the same scene.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from conftest import orbit_cameras
from satsplat_addon.detections import Detections
from satsplat_addon.gaussians import write_ply
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.io.images import write_image
from satsplat_addon.labels.coco import ImageRecord, write_coco_gt
from satsplat_addon.poses import write_colmap_text
from satsplat_addon.render import render

TINY_DETECTOR = Path(__file__).parent / "fixtures" / "ultralytics" / "tiny.onnx"


def build_tiny_scene(root: Path, n: int = 8, width: int = 128, height: int = 96, gaussians: int = 3000,
                     seed: int = 1) -> Path:
    """Write the scene into ``root`` and return it (focal length scales with the width)."""
    root = Path(root)
    model = satellite_model(gaussians, seed=seed, sh_degree=1)
    cams = orbit_cameras(n, radius=12.0, width=width, height=height, f=110.0 * width / 128)
    records = []
    for cam in cams:
        with torch.inference_mode():
            out = render(model, cam)
        write_image(root / "images" / cam.name, out.rgb.numpy())
        ys, xs = np.nonzero(out.alpha.numpy() > 0.5)
        box = [[xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]]
        records.append(ImageRecord(cam.name, cam.width, cam.height, Detections(box, [1])))
    write_colmap_text(root / "sparse" / "0", cams)
    write_coco_gt(root / "annotations.json", records)
    write_ply(root / "gaussians.ply", model)
    return root
