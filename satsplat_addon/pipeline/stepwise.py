"""The pipeline one step at a time, for interactive front ends (Blender's operators).

The long stages are generators doing one unit of work per ``next()`` -- one camera's render,
one batch of detections -- through the same cached stage functions as :func:`.run.run_scene`
(``render_rig``, ``detect_files``), so a step that is interrupted resumes, and the outputs are
the same files in the same layout (:mod:`.stages`):

```
out/
  real/                     detections of the real frames (drawn too)
  rigs/<rig key>/           rig/, renders/, detections/
  views/renders/            renders of cameras that belong to no rig (e.g. a real camera's pose)
  results.json              ensembles + metrics, as `satsplat run` writes it
```

:func:`ensemble_step` finishes a run from the detections on disk; :func:`frame_images` lists
what to show for one frame (the render, each image with its boxes drawn) as plain arrays.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..detect import Detector, detect_files, draw_detections, read_rgb8
from ..detections import Detections
from ..errors import SatSplatError
from ..io.atomic import read_json, write_json
from ..rig import Rig
from .report import shown
from .run import NO_RIG, RunSettings, SceneRun, real_results, rig_results, score_results
from .scene import Scene
from .stages import RigConfig, by_frame, frame_names, load_images, read_detections

VIEWS = "views"
METHOD_LABELS = {"real": "detections", "satsplat": "SatSplatYOLO", "wbf": "WBF", "tta": "TTA"}


def rig_dir(out: Path, key: str) -> Path:
    return Path(out) / "rigs" / key


def render_dir(out: Path, key: str | None) -> Path:
    """Where renders go: the rig's ``renders/`` (``key``), or ``views/renders`` for cameras of no rig."""
    return (rig_dir(out, key) if key else Path(out) / VIEWS) / "renders"


def render_name(cam: Camera) -> str:
    """The file ``render_rig`` writes for ``cam`` (``<stem>.png``), known without importing the
    torch renderer, so the torch-free steps (detection, ensembles) find the renders."""
    stem = Path(cam.name).stem if cam.name else ""
    if not stem:
        raise SatSplatError("a camera has no name; cannot name its render")
    return f"{stem}.png"


def render_file(out: Path, key: str | None, cam: Camera) -> Path:
    return render_dir(out, key) / render_name(cam)


def _stem(name: str) -> str:
    return Path(name).stem


def render_steps(model, cameras: list[Camera], folders: list[Path], model_id: str,
                 device=None) -> Iterator[tuple[Path, bool]]:
    """Render camera i into ``folders[i]`` (``render_rig``'s cache: up-to-date images are kept),
    one camera per ``next()``; yields (image path, whether it was rendered rather than kept)."""
    from ..render.rig_render import output_name, render_rig

    if len(cameras) != len(folders):
        raise SatSplatError(f"{len(cameras)} cameras but {len(folders)} output folders")
    targets = [Path(f) / output_name(c) for c, f in zip(cameras, folders)]
    dup = sorted({str(t) for t in targets if targets.count(t) > 1})
    if dup:
        raise SatSplatError(f"several cameras would write the same file: {dup[:3]}")
    if device is not None:
        model = model.to(device=device)
    for cam, folder, target in zip(cameras, folders, targets):
        result = render_rig(model, [cam], folder, model_id=model_id)
        yield target, bool(result.rendered)


def detect_steps(detector: Detector, paths: list[Path], out_dir: Path, draw: bool,
                 batch: int = 8) -> Iterator[int]:
    """Detect on ``paths`` into ``out_dir`` (``detect_files``' cache), one batch per ``next()``;
    yields how many images are done."""
    paths = [Path(p) for p in paths]
    missing = [p for p in paths if not p.exists()]
    if missing:
        raise SatSplatError(f"{len(missing)} of {len(paths)} images do not exist (e.g. {missing[0].name})",
                            missing[0].parent)
    for start in range(0, len(paths), batch):
        detect_files(detector, paths[start:start + batch], out_dir, batch=batch, draw=draw)
        yield min(start + batch, len(paths))


def rig_render_files(out: Path, key: str, rig: Rig) -> list[Path]:
    return [render_file(out, key, c) for c in rig.cameras]


def ensemble_step(scene: Scene, frames: list[int], out: Path, settings: RunSettings, detector: Detector | None = None,
                  rig: Rig | None = None, cfg: RigConfig | None = None, progress=None) -> SceneRun:
    """The end of :func:`.run.run_scene` from the detections on disk: every method of ``settings``
    (the per-rig ones on ``rig``, whose parents index ``frames``), metrics when the scene has
    ground truth, ``out/results.json``. TTA needs ``detector``."""
    out = Path(out)
    names = frame_names(scene, frames)
    real = read_detections(out / "real", [scene.image_path(scene.cameras[i]) for i in frames])
    if "tta" in settings.methods and detector is None:
        raise SatSplatError("the TTA baseline re-runs the detector: give one")
    results = real_results(real, settings, lambda: load_images(scene, frames), detector, progress)
    renders: dict[str, list] = {}
    rigs: dict[str, RigConfig] = {}
    if rig is not None and cfg is not None and any(m in settings.methods for m in ("satsplat", "wbf")):
        if len(rig.cameras) and int(rig.parents.max()) >= len(frames):
            raise SatSplatError(f"the rig has cameras of {int(rig.parents.max()) + 1} frames, "
                                f"but {len(frames)} frames were given")
        dets = read_detections(rig_dir(out, cfg.key) / "detections", rig_render_files(out, cfg.key, rig))
        renders[cfg.key] = by_frame(dets, rig)
        renders[cfg.key] += [[] for _ in range(len(frames) - len(renders[cfg.key]))]
        results.update(rig_results(real, renders[cfg.key], cfg.key, settings))
        rigs[cfg.key] = cfg
    missing = [m for m in settings.methods if m in ("satsplat", "wbf") and not rigs]
    if missing:
        raise SatSplatError(f"{' and '.join(missing)} need a rig with rendered, detected cameras")
    metrics = score_results(scene, frames, results)
    run = SceneRun(scene, out, frames, names, real, renders, results, metrics, rigs, {})
    write_json(out / "results.json", run.to_json(), indent=None)
    return run


def summary(run: SceneRun) -> dict:
    """A compact, JSON-able digest of a run for a UI: per (rig, method) the overall metrics, the
    per-class AP@0.5 and the number of boxes."""
    rows = []
    for (key, method), res in run.results.items():
        row = {"rig": key, "method": method, "label": METHOD_LABELS.get(method, method),
               "boxes": int(sum(len(r) for r in res))}
        m = run.metrics.get((key, method))
        if m is not None:
            j = m.to_json()
            row.update(j["overall"])
            row["classes"] = {c["name"]: {"ap50": c["ap50"], "instances": c["instances"], "detections": c["detections"]}
                              for c in j["classes"]}
        rows.append(row)
    return {"scene": str(run.scene.root), "frames": len(run.frames), "ground_truth": bool(run.metrics),
            "rigs": list(run.rigs), "rows": rows}


@dataclass(frozen=True)
class FrameImage:
    """One picture to show: ``name`` (unique per run), RGB uint8 (row 0 on top), optional alpha, what it is."""

    name: str
    rgb: np.ndarray
    alpha: np.ndarray | None
    kind: str  # 'render', 'detections', 'ensemble', 'ground truth'
    source: Path


def _read_results(out: Path) -> dict:
    path = Path(out) / "results.json"
    return read_json(path) if path.exists() else {}


def frame_images(scene: Scene, out: Path, frame: int, rig: Rig | None = None, key: str | None = None,
                 pos: int | None = None, min_score: float = 0.0) -> list[FrameImage]:
    """What there is to see of scene frame ``frame`` (index into ``scene.cameras``) in ``out``:
    its ground truth, its detections, each ensemble's boxes (from results.json), and with
    ``rig`` (whose parent ``pos`` is this frame) each render with and without its detections.
    Only what exists on disk is listed; boxes scoring below ``min_score`` are not drawn (as in the
    report); they are labelled with the detector's class names as its records store them."""
    from ..detect import read_result, result_path
    from ..detections import CLASSES
    from ..io.images import read_image, to_uint8

    out = Path(out)
    cam = scene.cameras[frame]
    stem = _stem(cam.name)
    images: list[FrameImage] = []
    real_path = scene.image_path(cam)
    real_rgb = read_rgb8(real_path) if real_path.exists() else None
    names = CLASSES
    rec = result_path(out / "real", cam.name)
    real_rec = read_result(rec) if rec.exists() else None
    if real_rec is not None:
        names = tuple(real_rec[0].get("names") or CLASSES)
    if real_rgb is not None and scene.ground_truth is not None and cam.name in scene.ground_truth:
        images.append(FrameImage(f"{stem} [ground truth]", draw_detections(real_rgb, scene.ground_truth[cam.name], names),
                                 None, "ground truth", real_path))
    if real_rgb is not None and real_rec is not None:
        images.append(FrameImage(f"{stem} [detections]", draw_detections(real_rgb, shown(real_rec[1], min_score), names),
                                 None, "detections", rec))
    results = _read_results(out)
    if real_rgb is not None and cam.name in results.get("frames", []):
        i = results["frames"].index(cam.name)
        for k, outputs in results.get("outputs", {}).items():
            rig_key, method = k.split("|", 1)
            if method == "real" or rig_key not in (NO_RIG, key):
                continue
            dets = shown(Detections.from_json(outputs[i]["detections"]), min_score)
            images.append(FrameImage(f"{stem} [{METHOD_LABELS.get(method, method)}]",
                                     draw_detections(real_rgb, dets, names), None, "ensemble", out / "results.json"))
    if rig is not None and key is not None and pos is not None:
        for c in rig.children(pos):
            png = render_file(out, key, c)
            if not png.exists():
                continue
            rgb, alpha = read_image(png, with_alpha=True)
            rgb8 = to_uint8(rgb)
            images.append(FrameImage(f"{_stem(c.name)} [render]", rgb8, alpha, "render", png))
            rrec = result_path(rig_dir(out, key) / "detections", png.name)
            if rrec.exists():
                rr = read_result(rrec)
                images.append(FrameImage(f"{_stem(c.name)} [detections]",
                                         draw_detections(rgb8, shown(rr[1], min_score), tuple(rr[0].get("names") or names)),
                                         None, "detections", rrec))
    return images
