"""What the scene builders need from a renderer (the Blender layer provides one).

A renderer holds one target (a procedural spacecraft or an imported CAD model) built in its
own Blender scene. ``instances`` lists every object index it assigned (one per part; a CAD
instance may span several objects); ``triangles`` gives each instance's world-space mesh for
the unoccluded silhouettes; ``render`` returns the frame's image and its exact passes;
``render_mask`` the passes alone (the labels of any other view of the target, e.g. a rig
camera's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..cameras import Camera
from .lighting import Lighting


@dataclass(frozen=True)
class Instance:
    index: int            # object index (pass_index), >= 1
    name: str
    cls: str | None       # a CLASSES name, or None: rendered, never boxed
    objects: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"index": self.index, "name": self.name, "class": self.cls, "objects": list(self.objects)}


@dataclass(frozen=True, eq=False)
class FrameRender:
    rgb: np.ndarray        # (H, W, 3) uint8, display-referred (the PNG that is written)
    index: np.ndarray      # (H, W) int32 object index through each pixel centre, 0 = background
    position: np.ndarray   # (H, W, 3) float32 world position through each pixel centre (valid where index > 0)


@dataclass(frozen=True, eq=False)
class MaskRender:
    """The exact passes of a view without its image (``render_mask``): enough for its labels."""

    index: np.ndarray      # (H, W) int32 object index through each pixel centre, 0 = background
    position: np.ndarray   # (H, W, 3) float32 world position through each pixel centre (valid where index > 0)


class SceneRenderer(Protocol):
    instances: tuple[Instance, ...]

    def triangles(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """{instance index: (world vertices (V,3), triangles (T,3))}."""

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space min and max corners of everything rendered."""

    def render(self, camera: Camera, lighting: Lighting, motion_to: Camera | None = None) -> FrameRender:
        """Render one frame; ``motion_to`` is where the camera is at the end of the exposure (motion blur)."""

    def render_mask(self, camera: Camera) -> MaskRender:
        """Only the exact passes of a view (labels of novel views; optional for a scene builder)."""

    def close(self) -> None:
        """Remove the renderer's Blender scene and data."""


def design_instances(design) -> tuple[Instance, ...]:
    """Object indices of a procedural design: part ``k`` (in design order) gets index ``k + 1``."""
    return tuple(Instance(k + 1, p.name, p.cls, (p.name,)) for k, p in enumerate(design.parts))
