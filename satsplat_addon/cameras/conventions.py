"""Conversions between the project camera and the other conventions it meets.

Each conversion is one function with its inverse (round-trip tested):

* OpenCV/COLMAP world-to-camera ``[R | t]`` -- the project's own (``Camera.world_to_camera``).
* OpenGL/NeRF camera-to-world (transforms.json): ``c2w_gl = inv([R|t]) @ diag(1,-1,-1,1)``.
* The paper's ``T_i`` (columns right, up, forward, position): the camera-to-world matrix with
  ``u = -y_cv`` and ``f = z_cv``.
* Blender ``matrix_world``: the same matrix as OpenGL (Blender cameras look down -Z, +Y up).
* Blender lens/sensor/shift with ``sensor_fit = 'HORIZONTAL'`` (Blender's viewplane code,
  ``BKE_camera_params_compute_viewplane``): ``lens = fx * sensor_width / W``; the shift is in
  units of the fitted (horizontal) sensor side, so ``shift_x = (W/2 - cx) / W`` and
  ``shift_y = (cy - H/2) * ycor / W`` where ``ycor = aspect_y / aspect_x = fx / fy`` is the pixel
  aspect ratio that represents ``fx != fy`` -- for portrait images too (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SatSplatError
from .camera import Camera, as_rotation

GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def _as_4x4(M, what: str) -> np.ndarray:
    M = np.asarray(M, dtype=np.float64)
    if M.shape == (3, 4):
        M = np.vstack([M, [0.0, 0.0, 0.0, 1.0]])
    if M.shape != (4, 4):
        raise SatSplatError(f"{what} must be 4x4 (or 3x4), got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise SatSplatError(f"{what} contains NaN or infinite values")
    if not np.allclose(M[3], [0, 0, 0, 1], atol=1e-9):
        raise SatSplatError(f"{what}: last row must be [0 0 0 1], got {M[3].tolist()}")
    return M


def _intrinsics(cam: Camera) -> dict:
    return dict(fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy, width=cam.width, height=cam.height)


# ---------------------------------------------------------------------- OpenCV camera-to-world
def cv_c2w(cam: Camera) -> np.ndarray:
    """Camera-to-world 4x4 with OpenCV axes (columns right, down, forward, centre)."""
    M = np.eye(4)
    M[:3, :3] = cam.R.T
    M[:3, 3] = cam.center
    return M


def camera_from_cv_c2w(c2w, *, fx, fy, cx, cy, width, height, name: str = "") -> Camera:
    M = _as_4x4(c2w, "camera-to-world matrix")
    R = as_rotation(M[:3, :3].T, "camera-to-world rotation")
    return Camera(fx, fy, cx, cy, width, height, R, -R @ M[:3, 3], name)


# ---------------------------------------------------------------------- OpenGL / NeRF
def opengl_c2w(cam: Camera) -> np.ndarray:
    """OpenGL/NeRF camera-to-world (x right, y up, z backward), as in transforms.json."""
    return cv_c2w(cam) @ GL_FROM_CV


def camera_from_opengl_c2w(c2w, *, fx, fy, cx, cy, width, height, name: str = "") -> Camera:
    M = _as_4x4(c2w, "transform_matrix")
    return camera_from_cv_c2w(M @ GL_FROM_CV, fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height, name=name)


# ---------------------------------------------------------------------- Blender matrix_world
def blender_matrix_world(cam: Camera) -> np.ndarray:
    """Blender camera object ``matrix_world`` (looks down -Z, +Y up): the OpenGL c2w."""
    return opengl_c2w(cam)


def camera_from_blender_matrix_world(matrix_world, **intrinsics) -> Camera:
    M = _as_4x4(matrix_world, "Blender matrix_world")
    # Blender objects may carry scale; the camera pose is the rotation part.
    S = np.linalg.norm(M[:3, :3], axis=0)
    if np.any(S < 1e-12):
        raise SatSplatError("Blender matrix_world has a zero scale")
    M = M.copy()
    M[:3, :3] /= S
    return camera_from_opengl_c2w(M, **intrinsics)


# ---------------------------------------------------------------------- the paper's T_i
def paper_T(cam: Camera) -> np.ndarray:
    """The paper's 4x4 ``T_i``: columns right ``r``, up ``u``, forward ``f``, position ``p``."""
    T = np.eye(4)
    T[:3, 0] = cam.right
    T[:3, 1] = cam.up
    T[:3, 2] = cam.forward
    T[:3, 3] = cam.center
    return T


def camera_from_paper_T(T, *, fx, fy, cx, cy, width, height, name: str = "") -> Camera:
    T = _as_4x4(T, "paper T matrix")
    r, u, f, p = T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3]
    R = as_rotation(np.stack([r, -u, f]), "paper T rotation (right, -up, forward)")
    return Camera(fx, fy, cx, cy, width, height, R, -R @ p, name)


# ---------------------------------------------------------------------- Blender lens
@dataclass(frozen=True)
class BlenderLens:
    """Blender camera data + render settings equivalent to a pinhole ``K`` (sensor_fit HORIZONTAL)."""

    lens: float  # mm
    sensor_width: float  # mm
    shift_x: float
    shift_y: float
    resolution_x: int
    resolution_y: int
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    sensor_fit: str = "HORIZONTAL"


def blender_lens(cam: Camera, sensor_width: float = 36.0) -> BlenderLens:
    W, H = cam.width, cam.height
    ycor = cam.fx / cam.fy  # = pixel_aspect_y / pixel_aspect_x
    # Blender keeps both aspects >= 1.
    ax, ay = (1.0, ycor) if ycor >= 1.0 else (1.0 / ycor, 1.0)
    return BlenderLens(
        lens=cam.fx * sensor_width / W,
        sensor_width=float(sensor_width),
        shift_x=(W / 2.0 - cam.cx) / W,
        shift_y=(cam.cy - H / 2.0) * ycor / W,
        resolution_x=W,
        resolution_y=H,
        pixel_aspect_x=ax,
        pixel_aspect_y=ay,
    )


def intrinsics_from_blender_lens(bl: BlenderLens) -> dict:
    """Inverse of :func:`blender_lens`: ``dict(fx, fy, cx, cy, width, height)``."""
    if bl.sensor_fit != "HORIZONTAL":
        raise SatSplatError(f"only sensor_fit HORIZONTAL is supported, got {bl.sensor_fit!r}")
    if bl.lens <= 0 or bl.sensor_width <= 0:
        raise SatSplatError(f"lens and sensor width must be positive (lens={bl.lens}, sensor={bl.sensor_width})")
    W, H = int(bl.resolution_x), int(bl.resolution_y)
    ycor = bl.pixel_aspect_y / bl.pixel_aspect_x
    fx = bl.lens * W / bl.sensor_width
    fy = fx / ycor
    return dict(fx=fx, fy=fy, cx=W / 2.0 - bl.shift_x * W, cy=H / 2.0 + bl.shift_y * W / ycor, width=W, height=H)


def intrinsics_of(cam: Camera) -> dict:
    """``dict(fx, fy, cx, cy, width, height)`` of a camera, to build another with the same K."""
    return _intrinsics(cam)
