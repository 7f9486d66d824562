"""Step 0 of ``registration="depth"``: each render box moved into its real frame through the render's depth.

A render box lives in the render camera's pixel frame. The 2D offset of step 4 moves every box of
a frame by one shift, which is right only while the novel cameras stay close to the real one: at
a rig radius of a quarter of the range, parts at other depths than the body move by parallax
and the shift no longer maps them. With the render's depth the box is mapped through 3D instead:

1. the box's pixels (centres inside the box) that the render covers (accumulated alpha >=
   ``min_alpha``) are back-projected with the render camera at their expected depth (the
   blending-weighted mean view-space depth of the Gaussians, alpha-normalised);
2. only the pixels of the box's *part* are kept: those within ``band`` x the box's size (its
   longer side at the part's depth, in world units) of the part's depth, the alpha-weighted
   ``quantile`` of the covered depths (a low quantile: the part is in front of what shows
   behind it inside its box);
3. the kept 3D points are projected with the real camera, and the mapped box is
   ``extent="points"``: the box of the projected pixel centres, grown by half a projected pixel;
   ``"centre"``: the render box scaled about the points' centroid by the depth ratio of the two
   cameras and moved with the centroid's projection (a similarity: keeps the box's shape).

A box with no covered pixel (a detection on empty space) cannot be mapped: :func:`map_boxes` says
so (``None``), and the ensemble falls back to the 2D offset for it. Points behind the real camera
are dropped; a box none of whose points is in front of it cannot be mapped either.

Plain numpy, deterministic. Cameras are the project's (``cameras.Camera``, COLMAP pixel centres).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..cameras import Camera
from ..errors import SatSplatError

EXTENTS = ("points", "centre")


@dataclass(frozen=True, eq=False)
class RenderView:
    """One render's camera and its depth: ``depth`` (H, W) the expected view-space depth of the blended
    surface (``RenderOutput.expected_depth``; 0 where nothing was hit), ``alpha`` (H, W) its accumulated
    opacity."""

    camera: Camera
    depth: np.ndarray
    alpha: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise SatSplatError(f"a render view needs a Camera, got {type(self.camera).__name__}")
        shape = (self.camera.height, self.camera.width)
        for name in ("depth", "alpha"):
            a = np.asarray(getattr(self, name))
            if a.dtype not in (np.float32, np.float64):  # float32 maps stay float32 (a rig's worth is large)
                a = a.astype(np.float64)
            if a.shape != shape:
                raise SatSplatError(f"render {self.camera.name or '(unnamed)'}: {name} map is {a.shape[::-1]} "
                                    f"(W, H), the camera {shape[::-1]}")
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise SatSplatError(f"render {self.camera.name or '(unnamed)'}: {name} map has negative, NaN or "
                                    f"infinite values")
            object.__setattr__(self, name, a)

    def has_depth(self, min_alpha: float) -> bool:
        """Whether any pixel is covered (alpha >= ``min_alpha``) with a positive depth."""
        return bool(np.any((self.alpha >= min_alpha) & (self.depth > 0)))


@dataclass(frozen=True, eq=False)
class FrameGeometry:
    """What registration needs for one real frame: its camera and one :class:`RenderView` per render,
    in the order of the frame's render detections."""

    real: Camera
    views: tuple

    def __post_init__(self) -> None:
        if not isinstance(self.real, Camera):
            raise SatSplatError(f"frame geometry needs the real frame's Camera, got {type(self.real).__name__}")
        views = tuple(self.views)
        bad = [k for k, v in enumerate(views) if not isinstance(v, RenderView)]
        if bad:
            raise SatSplatError(f"frame geometry: views {bad[:5]} are not RenderView")
        object.__setattr__(self, "views", views)

    def __len__(self) -> int:
        return len(self.views)


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """The smallest value whose cumulative weight reaches ``q`` of the total (``q`` in [0, 1])."""
    order = np.argsort(values, kind="stable")
    v, w = values[order], weights[order]
    cum = np.cumsum(w)
    k = int(np.searchsorted(cum, q * cum[-1] - 1e-12 * cum[-1], side="left"))
    return float(v[min(k, len(v) - 1)])


def box_pixels(box: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Column and row indices of the pixels whose centres ``(i + 0.5, j + 0.5)`` lie in ``box``
    (edges included), clipped to the image."""
    x1, y1, x2, y2 = (float(v) for v in box)
    i0, i1 = max(0, int(np.ceil(x1 - 0.5))), min(width - 1, int(np.floor(x2 - 0.5)))
    j0, j1 = max(0, int(np.ceil(y1 - 0.5))), min(height - 1, int(np.floor(y2 - 0.5)))
    return np.arange(i0, i1 + 1), np.arange(j0, j1 + 1)


def back_project(camera: Camera, u: np.ndarray, v: np.ndarray, z: np.ndarray) -> np.ndarray:
    """World points (N, 3) of pixel positions ``(u, v)`` (COLMAP convention) at view depths ``z``."""
    xc = np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z], axis=1)
    return (xc - camera.t) @ camera.R  # R.T @ (x_cam - t) per row


def part_points(box: np.ndarray, view: RenderView, min_alpha: float, quantile: float, band: float):
    """The box's part as 3D points: (world points (N, 3), their alpha weights (N,), their render pixels
    (N, 2)), or ``None`` when the render covers no pixel of the box."""
    cols, rows = box_pixels(box, view.camera.width, view.camera.height)
    if len(cols) == 0 or len(rows) == 0:
        return None
    d = view.depth[np.ix_(rows, cols)]
    a = view.alpha[np.ix_(rows, cols)]
    ok = (a >= min_alpha) & (d > 0)
    if not ok.any():
        return None
    jj, ii = np.nonzero(ok)
    z, w = d[ok], a[ok]
    z_ref = weighted_quantile(z, w, quantile)
    cam = view.camera
    size = max(float(box[2] - box[0]), float(box[3] - box[1])) * z_ref / (0.5 * (cam.fx + cam.fy))
    keep = np.abs(z - z_ref) <= band * size
    u, v = cols[ii[keep]] + 0.5, rows[jj[keep]] + 0.5
    return back_project(cam, u, v, z[keep]), w[keep], np.stack([u, v], axis=1)


def map_box(box, view: RenderView, real: Camera, min_alpha: float = 0.5, extent: str = "points",
            quantile: float = 0.25, band: float = 0.5) -> np.ndarray | None:
    """``box`` (render pixels) in the real camera's pixels, or ``None`` when it cannot be mapped (no
    covered pixel in it, or none of its part in front of the real camera). See the module docstring."""
    if extent not in EXTENTS:
        raise SatSplatError(f"registration extent must be one of {', '.join(EXTENTS)}; got {extent!r}")
    box = np.asarray(box, dtype=np.float64).reshape(4)
    part = part_points(box, view, min_alpha, quantile, band)
    if part is None:
        return None
    X, w, px = part
    uv, z_real = real.project(X)
    front = z_real > 0
    if not front.any():
        return None
    X, w, px, uv, z_real = X[front], w[front], px[front], uv[front], z_real[front]
    z_render = view.camera.to_camera(X)[:, 2]
    # how much bigger a render pixel appears in the real frame, per point
    scale = (z_render / z_real) * (real.fx + real.fy) / (view.camera.fx + view.camera.fy)
    if extent == "points":
        half = 0.5 * float(np.median(scale))
        return np.array([uv[:, 0].min() - half, uv[:, 1].min() - half, uv[:, 0].max() + half, uv[:, 1].max() + half])
    centroid = (w[:, None] * X).sum(axis=0) / w.sum()
    c_render, zr = view.camera.project(centroid[None])
    c_real, zq = real.project(centroid[None])
    if zq[0] <= 0:
        return None
    s = (zr[0] / zq[0]) * (real.fx + real.fy) / (view.camera.fx + view.camera.fy)
    c0, c1 = c_render[0], c_real[0]
    return np.array([c1[0] + s * (box[0] - c0[0]), c1[1] + s * (box[1] - c0[1]),
                     c1[0] + s * (box[2] - c0[0]), c1[1] + s * (box[3] - c0[1])])


def map_boxes(boxes: np.ndarray, view: RenderView, real: Camera, min_alpha: float = 0.5, extent: str = "points",
              quantile: float = 0.25, band: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Every box of one render mapped into the real frame: (boxes (N, 4), mapped (N,) bool). Rows that
    could not be mapped keep their render coordinates and ``mapped`` is False there."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    out, ok = b.copy(), np.zeros(len(b), bool)
    for k in range(len(b)):
        m = map_box(b[k], view, real, min_alpha, extent, quantile, band)
        if m is not None:
            out[k], ok[k] = m, True
    return out, ok


def check_geometry(geometry: FrameGeometry | None, m: int, min_alpha: float) -> FrameGeometry:
    """The frame's geometry when it fits ``m`` renders and some render has depth; else why not."""
    if geometry is None:
        raise SatSplatError("registration 'depth' needs each frame's geometry (the real camera and, per render, "
                            "its camera and depth map): render the rig with depth, or use registration 'offset'")
    if not isinstance(geometry, FrameGeometry):
        raise SatSplatError(f"frame geometry must be FrameGeometry, got {type(geometry).__name__}")
    if len(geometry) != m:
        raise SatSplatError(f"frame geometry has {len(geometry)} render views for {m} renders")
    if m and not any(v.has_depth(min_alpha) for v in geometry.views):
        raise SatSplatError(f"none of the frame's {m} renders has depth (no pixel with alpha >= {min_alpha:g}): "
                            f"were they rendered with depth, from a model that shows the target?")
    return geometry


def register_renders(boxes_per_render: Sequence[np.ndarray], geometry: FrameGeometry, min_alpha: float,
                     extent: str, quantile: float, band: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per render: (its boxes in the real frame where mapped, else unchanged; which were mapped)."""
    boxes, mapped = [], []
    for b, view in zip(boxes_per_render, geometry.views):
        out, ok = map_boxes(b, view, geometry.real, min_alpha, extent, quantile, band)
        boxes.append(out)
        mapped.append(ok)
    return boxes, mapped
