"""What ``satsplat sfm`` may be told besides the images: known intrinsics and pose priors.

Intrinsics (``fx, fy, cx, cy`` in pixels of the images as given, COLMAP convention: the image's
top-left corner at 0, 0) come from ``--camera-params``, ``--focal`` (principal point at the
image centre) or a file: a SatSplat ``scene.json`` or ``transforms.json``, a COLMAP model folder
or ``cameras.txt``/``.bin``, or a JSON ``{"fx", "fy", "cx", "cy", "width", "height"}``. A file's
image size must equal the images'.

Pose priors (e.g. the chaser's nominal trajectory) give each image's camera position in metres
with a 1-sigma uncertainty: CSV lines ``name,x,y,z[,sigma]`` (a header line is allowed) or JSON
``{"sigma": s, "frames": [{"name": ..., "position": [x, y, z], "sigma": s}, ...]}``. Every name
must be one of the images.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from ..io.atomic import read_json


@dataclass(frozen=True)
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int | None = None
    height: int | None = None
    source: str = ""

    def check(self, width: int, height: int) -> "Intrinsics":
        where = f" from {self.source}" if self.source else ""
        if self.width is not None and (self.width, self.height) != (width, height):
            raise SatSplatError(f"the intrinsics{where} are for {self.width}x{self.height} images but the images are "
                                f"{width}x{height}: give intrinsics for this size (or resize the images)")
        if not (self.fx > 0 and self.fy > 0):
            raise SatSplatError(f"the intrinsics{where} have a non-positive focal length (fx={self.fx}, fy={self.fy})")
        if not (0 < self.cx < width and 0 < self.cy < height):
            raise SatSplatError(f"the principal point{where} ({self.cx}, {self.cy}) lies outside the {width}x{height} "
                                "images: give cx, cy in pixels of these images")
        return Intrinsics(self.fx, self.fy, self.cx, self.cy, width, height, self.source)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, s: float) -> tuple[float, float, float, float]:
        return self.fx * s, self.fy * s, self.cx * s, self.cy * s


def parse_camera_params(text: str) -> Intrinsics:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        vals = []
    if len(vals) != 4 or not all(np.isfinite(vals)):
        raise SatSplatError(f"--camera-params must be four numbers fx,fy,cx,cy (pixels), got {text!r}")
    return Intrinsics(*vals, source="--camera-params")


def read_intrinsics(path: str | Path) -> Intrinsics:
    """Intrinsics from a scene.json / transforms.json / COLMAP model / plain JSON (module docstring)."""
    from .loader import load_poses

    path = Path(path)
    if not path.exists():
        raise SatSplatError("intrinsics file not found", path)
    if path.is_file() and path.suffix.lower() == ".json":
        data = read_json(path)
        if isinstance(data, dict) and all(k in data for k in ("fx", "fy", "cx", "cy")):
            try:
                w, h = data.get("width"), data.get("height")
                return Intrinsics(float(data["fx"]), float(data["fy"]), float(data["cx"]), float(data["cy"]),
                                  None if w is None else int(w), None if h is None else int(h), str(path))
            except (TypeError, ValueError):
                raise SatSplatError("fx, fy, cx, cy, width, height must be numbers", path) from None
        if path.name == "scene.json":
            root = path.parent
            for cand in (root / "sparse" / "0", root / "transforms.json"):
                if cand.exists():
                    path = cand
                    break
            else:
                raise SatSplatError("scene.json without sparse/0 or transforms.json beside it: no intrinsics", path)
    cams = load_poses(path).cameras
    c = cams[0]
    if any((k.fx, k.fy, k.cx, k.cy, k.width, k.height) != (c.fx, c.fy, c.cx, c.cy, c.width, c.height) for k in cams):
        raise SatSplatError("the cameras in this file have different intrinsics; give one camera's fx,fy,cx,cy "
                            "with --camera-params", path)
    return Intrinsics(c.fx, c.fy, c.cx, c.cy, c.width, c.height, str(path))


@dataclass(frozen=True)
class PosePriors:
    names: tuple[str, ...]
    positions: np.ndarray  # (N, 3)
    sigmas: np.ndarray  # (N,) metres, 1 sigma
    source: str


def read_pose_priors(path: str | Path, image_names: list[str]) -> PosePriors:
    path = Path(path)
    if not path.is_file():
        raise SatSplatError("pose-prior file not found", path)
    rows = []
    if path.suffix.lower() == ".json":
        data = read_json(path)
        if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
            raise SatSplatError('a pose-prior JSON needs "frames": [{"name", "position", "sigma"}, ...]', path)
        default = data.get("sigma")
        for f in data["frames"]:
            try:
                rows.append((str(f["name"]), *[float(v) for v in f["position"]], float(f.get("sigma", default))))
            except (KeyError, TypeError, ValueError):
                raise SatSplatError(f"bad pose-prior frame {f!r}: needs name, position [x, y, z] and sigma "
                                    "(per frame or top level)", path) from None
    else:
        with open(path, newline="") as fh:
            for k, line in enumerate(csv.reader(fh)):
                if not line or line[0].strip().startswith("#"):
                    continue
                try:
                    vals = [float(v) for v in line[1:]]
                except ValueError:
                    if k == 0:
                        continue  # a header
                    raise SatSplatError(f"line {k + 1}: expected name,x,y,z[,sigma]", path) from None
                if len(vals) not in (3, 4):
                    raise SatSplatError(f"line {k + 1}: expected name,x,y,z[,sigma]", path)
                rows.append((line[0].strip(), *vals[:3], vals[3] if len(vals) == 4 else float("nan")))
    if not rows:
        raise SatSplatError("no pose priors in the file", path)
    names = [r[0] for r in rows]
    known = set(image_names)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SatSplatError(f"{len(unknown)} pose-prior names are not among the images (e.g. {unknown[0]!r}; the "
                            f"images are named like {image_names[0]!r}): make the names match the image files", path)
    if len(set(names)) != len(names):
        raise SatSplatError("an image has more than one pose prior", path)
    pos = np.array([r[1:4] for r in rows], np.float64)
    sig = np.array([r[4] for r in rows], np.float64)
    if not np.all(np.isfinite(pos)):
        raise SatSplatError("pose-prior positions must be finite numbers", path)
    if not np.all(np.isfinite(sig) & (sig > 0)):
        raise SatSplatError("every pose prior needs a positive sigma (a 5th CSV column or a JSON sigma)", path)
    return PosePriors(tuple(names), pos, sig, str(path))


def write_pose_priors_csv(path: str | Path, names, positions, sigma) -> Path:
    from ..io.atomic import write_text

    lines = ["name,x,y,z,sigma"] + [f"{n},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{float(sigma):.6f}"
                                    for n, p in zip(names, np.asarray(positions))]
    return write_text(path, "\n".join(lines) + "\n")


def focal_intrinsics(focal: float, images: str | Path) -> Intrinsics:
    """A known focal length (pixels) with the principal point at the centre of the folder's first image."""
    import cv2

    from .sfm import list_images

    first = Path(images) / list_images(Path(images))[0]
    im = cv2.imread(str(first))
    if im is None:
        raise SatSplatError("cannot read this image", first)
    return Intrinsics(float(focal), float(focal), im.shape[1] / 2, im.shape[0] / 2, source="--focal")
