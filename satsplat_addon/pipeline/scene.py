"""A scene on disk (docs/conventions.md, "A scene on disk") as plain data for the pipeline.

```
scene/
  images/frame_00000.png ...   the real frames
  sparse/0/ | transforms.json  poses
  annotations.json | labels/   ground truth (COCO preferred; YOLO txt per image otherwise)
  scene.json                   what made it (optional)
  gaussians.ply                the 3DGS model (optional; --model overrides)
```
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..detections import Detections
from ..errors import SatSplatError
from ..io.atomic import read_json
from ..poses import PoseSet, load_poses


@dataclass(frozen=True, eq=False)
class Scene:
    root: Path
    poses: PoseSet
    image_dir: Path
    ground_truth: dict[str, Detections] | None  # image file name -> boxes (no scores)
    model_path: Path | None
    metadata: dict = field(default_factory=dict)

    @property
    def cameras(self) -> tuple[Camera, ...]:
        return self.poses.cameras

    def image_path(self, cam: Camera) -> Path:
        return self.image_dir / cam.name

    @property
    def name(self) -> str:
        return self.root.name

    def select(self, frames: int | None = None, step: int | None = None) -> list[int]:
        """Indices of the frames to use: every ``step``-th, or ``frames`` evenly spaced, or all."""
        return select_frames(len(self.cameras), frames, step)


def select_frames(n: int, frames: int | None = None, step: int | None = None) -> list[int]:
    """Indices of ``n`` frames to use: every ``step``-th, or ``frames`` evenly spaced, or all."""
    if frames is not None and step is not None:
        raise SatSplatError("give either a number of frames or a step, not both")
    if step is not None:
        if step < 1:
            raise SatSplatError(f"frame step must be at least 1, got {step}")
        return list(range(0, n, step))
    if frames is None or frames >= n:
        return list(range(n))
    if frames < 1:
        raise SatSplatError(f"the number of frames must be at least 1, got {frames}")
    return sorted({int(round(v)) for v in np.linspace(0, n - 1, frames)})


def scene_root(poses_path: str | Path) -> Path:
    """The scene folder a pose source belongs to: the folder itself, the folder holding a
    transforms.json / cameras.json, or SCENE for SCENE/sparse/0 (and SCENE/sparse)."""
    p = Path(poses_path)
    if p.is_file():
        p = p.parent
    if p.parent.name == "sparse" and p.name.isdigit():
        return p.parent.parent
    if p.name == "sparse":
        return p.parent
    return p


def _read_ground_truth(root: Path, cams) -> dict[str, Detections] | None:
    from ..labels.coco import read_coco_gt
    from ..labels.yolo import read_yolo

    coco = root / "annotations.json"
    if coco.exists():
        gt = read_coco_gt(coco)
        return {rec.file_name: rec.detections for rec in gt.images}
    labels = root / "labels"
    if labels.is_dir():
        return {c.name: read_yolo(labels / f"{Path(c.name).stem}.txt", c.width, c.height)
                if (labels / f"{Path(c.name).stem}.txt").exists() else Detections.empty(with_scores=False)
                for c in cams}
    return None


def load_scene(root: str | Path, model: str | Path | None = None, require_images: bool = True) -> Scene:
    """Read a scene folder; ``model`` overrides ``root/gaussians.ply``."""
    root = Path(root)
    if not root.is_dir():
        raise SatSplatError("scene folder not found", root)
    poses = load_poses(root)
    image_dir = poses.image_dir or root / "images"
    if require_images:
        missing = [c.name for c in poses.cameras if not (image_dir / c.name).exists()]
        if missing:
            raise SatSplatError(f"{len(missing)} of {len(poses.cameras)} images are missing, e.g. {missing[:3]}",
                                image_dir)
    model_path = Path(model) if model is not None else root / "gaussians.ply"
    if model is not None and not model_path.exists():
        raise SatSplatError("3DGS model not found", model_path)
    meta = read_json(root / "scene.json") if (root / "scene.json").exists() else {}
    gt = _read_ground_truth(root, poses.cameras)
    return Scene(root, poses, image_dir, gt, model_path if model_path.exists() else None, meta)
