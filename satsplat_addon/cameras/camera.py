"""The one camera type of the project (docs/conventions.md, "Cameras").

Pinhole intrinsics ``fx, fy, cx, cy`` in pixels, image ``width`` x ``height``, and the
world-to-camera pose ``R, t`` in the OpenCV/COLMAP convention: x right, y down, z forward,
``x_cam = R @ X + t``, centre ``C = -R.T @ t``. Pixel coordinates follow COLMAP: the centre of
the top-left pixel is (0.5, 0.5), so pixel (col i, row j) covers ``[i, i+1) x [j, j+1)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import SatSplatError

#: How far ``R @ R.T`` may be from the identity before a matrix is refused as "not a rotation".
ROTATION_TOLERANCE = 1e-5


def as_rotation(R, what: str = "rotation", path=None) -> np.ndarray:
    """Return ``R`` as a float64 3x3 rotation matrix, or raise ``SatSplatError`` saying why not."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise SatSplatError(f"{what} must be a 3x3 matrix, got shape {R.shape}", path)
    if not np.all(np.isfinite(R)):
        raise SatSplatError(f"{what} contains NaN or infinite values", path)
    err = np.abs(R @ R.T - np.eye(3)).max()
    if err > ROTATION_TOLERANCE:
        raise SatSplatError(f"{what} is not a rotation matrix (|R R^T - I| = {err:.2e})", path)
    det = np.linalg.det(R)
    if det < 0:
        raise SatSplatError(f"{what} is a reflection, not a rotation (det = {det:.3f})", path)
    return R


def normalize(v, eps: float = 1e-12) -> np.ndarray:
    """Unit vector(s) along the last axis; raises on (near-)zero length."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < eps):
        raise SatSplatError("cannot normalise a zero-length vector")
    return v / n


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera: intrinsics, image size and world-to-camera pose (OpenCV axes)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = ""

    def __post_init__(self) -> None:
        label = f"camera {self.name!r}" if self.name else "camera"
        for key in ("fx", "fy", "cx", "cy"):
            value = float(getattr(self, key))
            if not np.isfinite(value):
                raise SatSplatError(f"{label}: {key} is {value}")
            object.__setattr__(self, key, value)
        if self.fx <= 0 or self.fy <= 0:
            raise SatSplatError(f"{label}: focal lengths must be positive (fx={self.fx}, fy={self.fy})")
        w, h = int(self.width), int(self.height)
        if w != self.width or h != self.height or w < 1 or h < 1:
            raise SatSplatError(f"{label}: image size must be positive integers, got {self.width}x{self.height}")
        object.__setattr__(self, "width", w)
        object.__setattr__(self, "height", h)
        object.__setattr__(self, "R", _readonly(as_rotation(self.R, f"{label}: R")))
        t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise SatSplatError(f"{label}: t must be 3 finite numbers, got {self.t!r}")
        object.__setattr__(self, "t", _readonly(t))
        object.__setattr__(self, "name", str(self.name))

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_K(cls, K, width: int, height: int, R=None, t=None, name: str = "") -> "Camera":
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3):
            raise SatSplatError(f"K must be 3x3, got shape {K.shape}")
        if abs(K[0, 1]) > 1e-9:
            raise SatSplatError("skewed intrinsics (K[0,1] != 0) are not supported")
        return cls(K[0, 0], K[1, 1], K[0, 2], K[1, 2], width, height,
                   np.eye(3) if R is None else R, np.zeros(3) if t is None else t, name)

    @classmethod
    def from_center(cls, R, center, *, like: "Camera", name: str | None = None) -> "Camera":
        """A camera with ``like``'s intrinsics, rotation ``R`` and optical centre ``center``."""
        R = as_rotation(R)
        return replace(like, R=R, t=-R @ np.asarray(center, dtype=np.float64),
                       name=like.name if name is None else name)

    def with_pose(self, R, t, name: str | None = None) -> "Camera":
        return replace(self, R=R, t=t, name=self.name if name is None else name)

    # ----------------------------------------------------------------- properties
    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def center(self) -> np.ndarray:
        return -self.R.T @ self.t

    @property
    def right(self) -> np.ndarray:
        """Camera +x (image right) in world coordinates."""
        return self.R[0].copy()

    @property
    def down(self) -> np.ndarray:
        """Camera +y (image down) in world coordinates."""
        return self.R[1].copy()

    @property
    def up(self) -> np.ndarray:
        """Image up in world coordinates (``-y_cv``)."""
        return -self.R[1]

    @property
    def forward(self) -> np.ndarray:
        """Camera +z (viewing direction) in world coordinates."""
        return self.R[2].copy()

    @property
    def fov_x(self) -> float:
        return 2.0 * np.arctan(self.width / (2.0 * self.fx))

    @property
    def fov_y(self) -> float:
        return 2.0 * np.arctan(self.height / (2.0 * self.fy))

    @property
    def world_to_camera(self) -> np.ndarray:
        """4x4 ``[R | t]``."""
        M = np.eye(4)
        M[:3, :3] = self.R
        M[:3, 3] = self.t
        return M

    # ----------------------------------------------------------------- projection
    def to_camera(self, X) -> np.ndarray:
        """World points (N,3) -> camera coordinates (N,3)."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        return X @ self.R.T + self.t

    def project(self, X) -> tuple[np.ndarray, np.ndarray]:
        """World points (N,3) -> (pixels (N,2) in the COLMAP convention, depths (N,))."""
        Xc = self.to_camera(X)
        z = Xc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.fx * Xc[:, 0] / z + self.cx
            v = self.fy * Xc[:, 1] / z + self.cy
        return np.stack([u, v], axis=1), z

    def ray(self, pixels) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N,2) -> (origin (3,), unit world directions (N,3))."""
        p = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        d_cam = np.stack([(p[:, 0] - self.cx) / self.fx, (p[:, 1] - self.cy) / self.fy, np.ones(len(p))], 1)
        d = d_cam @ self.R  # R.T @ d for each row
        return self.center, d / np.linalg.norm(d, axis=1, keepdims=True)

    def same_as(self, other: "Camera", atol: float = 1e-9) -> bool:
        return (
            self.width == other.width and self.height == other.height
            and np.allclose([self.fx, self.fy, self.cx, self.cy], [other.fx, other.fy, other.cx, other.cy], atol=atol)
            and np.allclose(self.R, other.R, atol=atol) and np.allclose(self.t, other.t, atol=atol)
        )


def look_at_rotation(center, target, up_reference, fallback_right=None) -> np.ndarray:
    """World-to-camera rotation (OpenCV axes) of a camera at ``center`` looking at ``target``.

    Image up follows ``up_reference`` re-orthogonalised against the viewing direction.
    If the view direction is (anti)parallel to ``up_reference``, ``fallback_right`` (projected
    onto the image plane) fixes the roll instead; without one that is an error.
    """
    z = normalize(np.asarray(target, float) - np.asarray(center, float))
    down_ref = -np.asarray(up_reference, dtype=np.float64)
    x = np.cross(down_ref, z)
    nx = np.linalg.norm(x)
    if nx < 1e-9 * max(1.0, np.linalg.norm(down_ref)):
        if fallback_right is None:
            raise SatSplatError("the viewing direction is parallel to the up reference; the roll is undefined")
        fr = np.asarray(fallback_right, dtype=np.float64)
        x = fr - (fr @ z) * z
        nx = np.linalg.norm(x)
        if nx < 1e-9:
            raise SatSplatError("cannot fix the camera roll: both references are parallel to the view direction")
    x = x / nx
    y = np.cross(z, x)
    return np.stack([x, y, z])
