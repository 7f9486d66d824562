"""The pipeline's stages for one scene, each cached on disk and resumable.

```
out/
  real/                 detections of the real frames (detect_files: JSON, YOLO txt, drawn PNG)
  rigs/<rig key>/
    rig/                the rig (COLMAP text + transforms.json + rig.json + rig.png)
    renders/            one RGBA PNG per rig camera (render_rig), and its .depth.npz when asked
    detections/         detections of the renders (detect_files, not drawn)
```

Every stage skips outputs that exist and match their inputs (the stage's manifest), so a run
that is interrupted resumes where it stopped and a second run only redoes what changed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..detect import Detector, detect_files, read_result, result_path
from ..detections import Detections
from ..errors import SatSplatError
from ..io.progress import ProgressCallback
from ..rig import Rig, attention_centre, build_rig, write_rig
from ..rig.rigs import METHODS, RADIUS_UNITS, world_radius
from .scene import Scene


@dataclass(frozen=True)
class RigConfig:
    """One rig: a generator, its radius (``radius_unit`` 'distance': a fraction of the mean camera
    distance to the attention centre; 'world': world units), m cameras per real camera, a seed.
    The defaults are every front end's (``satsplat run``/``rig``, the panel, the headless scripts)."""

    method: str = "spherical-fibonacci"
    radius: float = 0.1
    m: int = 8
    seed: int = 0
    radius_unit: str = "distance"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise SatSplatError(f"unknown rig method {self.method!r}; choose one of {', '.join(METHODS)}")
        if self.radius_unit not in RADIUS_UNITS:
            raise SatSplatError(f"unknown radius unit {self.radius_unit!r} ({', '.join(RADIUS_UNITS)})")

    @property
    def key(self) -> str:
        unit = "" if self.radius_unit == "distance" else "w"
        return f"{self.method}_r{self.radius:g}{unit}_m{self.m}_s{self.seed}"

    @classmethod
    def from_key(cls, key: str) -> "RigConfig":
        """The configuration a :attr:`key` names (``circular-random_r0.5_m8_s0``)."""
        parts = str(key).split("_")
        try:
            method, r, m, seed = parts
            if not (r[0] == "r" and m[0] == "m" and seed[0] == "s"):
                raise ValueError
            unit = "world" if r.endswith("w") else "distance"
            return cls(method, float(r[1:].rstrip("w")), int(m[1:]), int(seed[1:]), unit)
        except (ValueError, IndexError):
            raise SatSplatError(f"{key!r} is not a rig key (METHOD_rRADIUS_mM_sSEED, e.g. "
                                f"circular-random_r0.5_m8_s0)") from None


def scene_attention(scene: Scene):
    """The attention centre of the whole orbit (all the scene's cameras, not only the selected frames)."""
    cams = scene.cameras
    try:
        return attention_centre([c.center for c in cams], [c.forward for c in cams], names=[c.name for c in cams])
    except SatSplatError as e:
        raise (SatSplatError(str(e), scene.poses.source) if e.path is None else e) from None


def make_rig(scene: Scene, frames: list[int], cfg: RigConfig, out_dir: Path) -> Rig:
    """Build and write the rig of ``cfg`` around the selected real frames."""
    ac = scene_attention(scene)
    real = [scene.cameras[i] for i in frames]
    radius = world_radius(cfg.radius, cfg.radius_unit, scene.cameras, ac.point)
    rig = build_rig(real, ac.point, cfg.method, radius, cfg.m, cfg.seed)
    write_rig(out_dir, rig, real, extra=rig_record(scene, frames, cfg))
    return rig


def rig_record(scene: Scene, frames: list[int], cfg: RigConfig) -> dict:
    """What rig.json records beyond the rig itself (the scene, the radius as given, the frames)."""
    return {"scene": str(scene.root), "radius_input": cfg.radius, "radius_unit": cfg.radius_unit, "frames": frames}


def detect_images(detector: Detector, paths: list[Path], out_dir: Path, draw: bool,
                  progress: ProgressCallback | None = None, batch: int = 64, executor=None) -> list[Detections]:
    """Detections of ``paths`` (cached in ``out_dir``), in the order of ``paths``; ``executor``
    (default in process) runs the batches."""
    detect_files(detector, paths, out_dir, batch=batch, draw=draw, progress=progress, executor=executor)
    return read_detections(out_dir, paths)


def read_detections(out_dir: Path, paths: list[Path]) -> list[Detections]:
    """The detections :func:`detect_images` stored for ``paths``; says which are missing."""
    records = [result_path(out_dir, p.name) for p in paths]
    missing = [r for r in records if not r.exists()]
    if missing:
        raise SatSplatError(f"{len(missing)} of {len(records)} images have no detections yet (e.g. "
                            f"{missing[0].name}): run the detector first", out_dir)
    return [read_result(r)[1] for r in records]


def detect_real(scene: Scene, frames: list[int], detector: Detector, out: Path,
                progress: ProgressCallback | None = None, executor=None) -> list[Detections]:
    paths = [scene.image_path(scene.cameras[i]) for i in frames]
    return detect_images(detector, paths, out / "real", draw=True, progress=progress, executor=executor)


def render_and_detect(scene: Scene, model, model_id: str, rig: Rig, detector: Detector, rig_out: Path,
                      device=None, progress: ProgressCallback | None = None,
                      executor=None, depth: bool = False) -> list[list[Detections]]:
    """Render every rig camera (``depth``: with its depth) and detect on the renders, both on
    ``executor`` (default in process: blocks of cameras, then batches of renders, as tasks);
    returns per real frame its m Detections."""
    from ..render.rig_render import output_name, render_rig

    render_rig(model, rig.cameras, rig_out / "renders", model_id=model_id, device=device, progress=progress,
               executor=executor, depth=depth)
    paths = [rig_out / "renders" / output_name(c) for c in rig.cameras]
    dets = detect_images(detector, paths, rig_out / "detections", draw=False, progress=progress, executor=executor)
    return by_frame(dets, rig)


def load_geometry(scene: Scene, frames: list[int], rig: Rig, renders_dir: Path, min_alpha: float = 0.5) -> list:
    """Per real frame its :class:`~..ensemble.registration.FrameGeometry`: its camera and, per render
    (rig order), the render camera, its depth (``.depth.npz``) and its alpha (the PNG's A channel).
    A rig none of whose renders has depth (every pixel below ``min_alpha``) is an error."""
    from ..ensemble.registration import FrameGeometry, RenderView
    from ..io.images import read_image
    from ..render.rig_render import depth_name, output_name, read_depth

    views: list[list] = [[] for _ in frames]
    for cam, parent in zip(rig.cameras, rig.parents):
        png = renders_dir / output_name(cam)
        _, alpha = read_image(png, with_alpha=True)
        if alpha is None:
            raise SatSplatError("the render has no alpha channel: not a satsplat render", png)
        depth = read_depth(renders_dir / depth_name(cam))
        if depth.shape != alpha.shape:
            raise SatSplatError(f"depth {depth.shape} and image {alpha.shape} differ in size", png)
        views[int(parent)].append(RenderView(cam, depth, alpha.astype(np.float32)))
    geometry = [FrameGeometry(scene.cameras[f], v) for f, v in zip(frames, views)]
    if rig.cameras and not any(v.has_depth(min_alpha) for g in geometry for v in g.views):
        raise SatSplatError(f"none of the rig's {len(rig.cameras)} renders has depth (no pixel with alpha >= "
                            f"{min_alpha:g}): the model shows nothing from these cameras", renders_dir)
    return geometry


def by_frame(dets: list[Detections], rig: Rig) -> list[list[Detections]]:
    """Per-render detections (rig order) grouped per real frame: frame i gets its m renders'."""
    per_frame: list[list[Detections]] = [[] for _ in range(int(rig.parents.max()) + 1)]
    for d, parent in zip(dets, rig.parents):
        per_frame[int(parent)].append(d)
    return per_frame


def ground_truth(scene: Scene, frames: list[int]) -> list[Detections]:
    if scene.ground_truth is None:
        raise SatSplatError("the scene has no ground truth (annotations.json or labels/)", scene.root)
    out = []
    for i in frames:
        name = scene.cameras[i].name
        if name not in scene.ground_truth:
            raise SatSplatError(f"no ground truth for image {name}", scene.root)
        out.append(scene.ground_truth[name])
    return out


def frame_names(scene: Scene, frames: list[int]) -> list[str]:
    return [scene.cameras[i].name for i in frames]


def as_dict(names: list[str], dets: list[Detections]) -> dict[str, Detections]:
    return dict(zip(names, dets))


def load_images(scene: Scene, frames: list[int]) -> list[np.ndarray]:
    """The real frames as RGB uint8 (for TTA and the report)."""
    from ..detect import read_rgb8

    return [read_rgb8(scene.image_path(scene.cameras[i])) for i in frames]
