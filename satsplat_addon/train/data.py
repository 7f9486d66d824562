"""Training data: posed images of a scene, the held-out split, the void (black space) masks,
the scene's extent and bound, and image pyramids for the coarse-to-fine schedule.

Any pose source ``load_poses`` reads works (a scene folder, a COLMAP model with images beside it,
a transforms.json); images come from ``PoseSet.image_dir / camera.name`` or an explicit folder.

Void pixels (black space) are where nothing of the satellite is seen: from the image's alpha
channel when it has one (alpha < 0.5), else where every channel is <= ``void_threshold``. The
mask is shrunk by ``void_erode`` pixels so anti-aliased silhouette edges are never void.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from ..cameras import Camera
from ..errors import SatSplatError
from ..io.images import read_image
from ..poses import PoseSet, load_poses


@dataclass
class View:
    """One posed image at one resolution."""

    camera: Camera
    image: torch.Tensor  # (H, W, 3) float in [0, 1]
    void: torch.Tensor  # (H, W) bool, black space
    alpha: torch.Tensor | None  # (H, W) ground-truth coverage when the image file has an alpha channel
    index: int  # position in the pose source


@dataclass
class SceneData:
    poses: PoseSet
    train: list[View]
    test: list[View]
    extent: float  # INRIA's getNerfppNorm radius: 1.1 x the largest camera distance to their centroid
    centre: np.ndarray  # (3,) centre of the scene bound
    radius: float  # radius of the scene bound (the object, not the cameras)
    _pyramid: dict = field(default_factory=dict, repr=False)

    @property
    def points(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        return self.poses.points_xyz, self.poses.points_rgb

    def train_views(self, scale: float) -> list[View]:
        """Training views at ``scale`` of their size (cached; 1.0 is the originals)."""
        return self._scaled("train", scale)

    def test_views(self, scale: float) -> list[View]:
        return self._scaled("test", scale)

    def _scaled(self, which: str, scale: float) -> list[View]:
        views = self.train if which == "train" else self.test
        if scale == 1.0:
            return views
        key = (which, float(scale))
        if key not in self._pyramid:
            self._pyramid[key] = [downscale_view(v, scale) for v in views]
        return self._pyramid[key]


def scene_extent(cameras) -> float:
    """INRIA's ``getNerfppNorm`` radius: 1.1 x the largest distance of a camera centre to their centroid."""
    C = np.array([c.center for c in cameras])
    d = np.linalg.norm(C - C.mean(axis=0), axis=1).max()
    return float(1.1 * d) if d > 0 else 1.0


def scale_camera(cam: Camera, scale: float) -> Camera:
    """The camera of an image resized to ``round(scale * size)`` (intrinsics scaled per axis)."""
    w, h = max(1, round(cam.width * scale)), max(1, round(cam.height * scale))
    sx, sy = w / cam.width, h / cam.height
    return replace(cam, fx=cam.fx * sx, fy=cam.fy * sy, cx=cam.cx * sx, cy=cam.cy * sy, width=w, height=h)


def _resize(img: np.ndarray, w: int, h: int) -> np.ndarray:
    import cv2

    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def downscale_view(view: View, scale: float) -> View:
    cam = scale_camera(view.camera, scale)
    img = _resize(view.image.cpu().numpy(), cam.width, cam.height)
    # a low-resolution pixel is void only if all the pixels it covers are
    void = _resize(view.void.cpu().numpy().astype(np.float32), cam.width, cam.height) > 0.999
    alpha = None if view.alpha is None else _resize(view.alpha.cpu().numpy(), cam.width, cam.height)
    dev = view.image.device
    return View(cam, torch.from_numpy(np.ascontiguousarray(img)).to(dev), torch.from_numpy(void).to(dev),
                None if alpha is None else torch.from_numpy(alpha).to(dev), view.index)


def void_mask(rgb: np.ndarray, alpha: np.ndarray | None, threshold: float, erode: int) -> np.ndarray:
    """(H, W) bool black-space mask (module docstring)."""
    void = (alpha < 0.5) if alpha is not None else np.all(rgb <= threshold, axis=-1)
    if erode > 0 and void.any():
        # erosion by a (2 erode + 1)^2 square = dilation of the complement; outside the image counts as void
        solid = torch.from_numpy(~void).float()[None, None]
        grown = torch.nn.functional.max_pool2d(solid, 2 * erode + 1, stride=1, padding=erode)
        void = grown[0, 0].numpy() < 0.5
    return void


def cover_mask(rgb: torch.Tensor, alpha: torch.Tensor | None, threshold: float) -> torch.Tensor:
    """(H, W) bool: the pixels at least one pixel inside the satellite's silhouette, the ones the
    trainer's ``cover_alpha_weight`` term keeps opaque. The silhouette is the ground-truth alpha
    above 0.5 when the image has one, else the pixels with a channel above ``threshold`` (the
    complement of the void before :func:`void_mask` shrinks it); a pixel is kept when its 3x3
    neighbourhood is all inside (the anti-aliased edge is left out; outside the image counts as
    outside, and a lone bright pixel of sensor noise is never kept)."""
    inside = (alpha > 0.5) if alpha is not None else (rgb > threshold).any(dim=-1)
    outside = (~inside).float()[None, None]
    near = torch.nn.functional.max_pool2d(torch.nn.functional.pad(outside, (1, 1, 1, 1), value=1.0), 3,
                                          stride=1)[0, 0] > 0.5
    return inside & ~near


def scene_bound(poses: PoseSet, cameras) -> tuple[np.ndarray, float]:
    """(centre, radius) of the object: from the 3D points (median centre, 99th-percentile radius)
    when there are any, else the sphere around the cameras' attention centre that every camera sees."""
    xyz = poses.points_xyz
    if xyz is not None and len(xyz) >= 4:
        centre = np.median(xyz, axis=0)
        radius = float(np.percentile(np.linalg.norm(xyz - centre, axis=1), 99))
        return centre, max(radius, 1e-6)
    return view_sphere(cameras)


def view_sphere(cameras) -> tuple[np.ndarray, float]:
    """The attention centre of the cameras and the largest sphere around it inside every view frustum."""
    from ..rig import attention_centre

    C = np.array([c.center for c in cameras])
    F = np.array([c.forward for c in cameras])
    if len(cameras) >= 2:
        try:
            centre = attention_centre(C, F).point
        except SatSplatError:
            centre = C.mean(axis=0) + F.mean(axis=0)
    else:
        centre = C[0] + F[0]
    radii = []
    for c in cameras:
        d = float(np.linalg.norm(c.center - centre))
        half = 0.5 * min(c.fov_x, c.fov_y)
        radii.append(d * np.sin(half))
    return centre, float(max(min(radii), 1e-6))


def _load_image(path: Path, cam: Camera, cfg_threshold: float, erode: int, device) -> tuple:
    if not path.exists():
        raise SatSplatError(f"image of camera {cam.name!r} not found", path)
    rgb, alpha = read_image(path, with_alpha=True)
    h, w = rgb.shape[:2]
    if (w, h) != (cam.width, cam.height):
        raise SatSplatError(f"image is {w}x{h} but its camera {cam.name!r} says {cam.width}x{cam.height} "
                            "(resize the images or fix the camera model)", path)
    if alpha is not None and np.all(alpha >= 1.0):
        alpha = None  # an opaque alpha channel carries nothing
    void = void_mask(rgb, alpha, cfg_threshold, erode)
    if alpha is not None:
        rgb = rgb * alpha[..., None]  # premultiplied: the satellite over black space
    t = torch.from_numpy(np.ascontiguousarray(rgb, dtype=np.float32)).to(device)
    a = None if alpha is None else torch.from_numpy(alpha.astype(np.float32)).to(device)
    return t, torch.from_numpy(void).to(device), a


def load_scene_data(path, image_dir=None, test_every: int = 8, void_threshold: float = 0.5 / 255, void_erode: int = 1,
               device="cpu", resolution_scale: float = 1.0) -> SceneData:
    """Load a scene for training (module docstring). ``test_every`` = N holds out idx % N == 0."""
    poses = path if isinstance(path, PoseSet) else load_poses(path)
    img_dir = Path(image_dir) if image_dir is not None else poses.image_dir
    if img_dir is None or not Path(img_dir).is_dir():
        raise SatSplatError("no image folder for the poses: expected images/ beside the model "
                            "(or pass the image folder explicitly)", img_dir or poses.source)
    cams = list(poses.cameras)
    views = []
    for i, cam in enumerate(cams):
        img, void, alpha = _load_image(Path(img_dir) / cam.name, cam, void_threshold, void_erode, device)
        views.append(View(cam, img, void, alpha, i))
    if resolution_scale != 1.0:
        views = [downscale_view(v, resolution_scale) for v in views]
    if test_every and len(views) > 1:
        test = [v for v in views if v.index % test_every == 0]
        train = [v for v in views if v.index % test_every != 0]
    else:
        test, train = [], views
    if not train:
        raise SatSplatError(f"no training images left after holding out every {test_every}th", poses.source)
    centre, radius = scene_bound(poses, cams)
    return SceneData(poses, train, test, scene_extent(cams), centre, radius)
