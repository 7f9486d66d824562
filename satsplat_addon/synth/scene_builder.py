"""Build a synthetic scene on disk (docs/conventions.md, "A scene on disk"), resumably.

::

    scene/
      images/frame_00000.png ...   rendered frames
      labels/frame_00000.txt ...   YOLO ground truth
      sparse/0/                    COLMAP text model: true poses, points3D on visible surfaces
      transforms.json              the same poses, OpenGL convention
      annotations.json             COCO ground truth
      scene.json                   everything needed to reproduce it
      .synth/                      per-frame records (labels, sampled points, timing) for resuming

A frame whose image exists and whose fingerprint (target, capture pose, lighting, render
settings, label rules, format version) matches the manifest is not rendered again; the
aggregate files are rewritten from the per-frame records at the end of every run. The
renderer is only built when some frame needs rendering (or, for a CAD target, to read its
bounds the first time).
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__
from ..detections import CLASSES
from ..errors import SatSplatError
from ..io.atomic import write_bytes, write_json
from ..io.cache import Manifest, file_digest, fingerprint
from ..io.images import write_image
from ..io.progress import ProgressCallback, track
from ..poses import write_colmap_text, write_transforms_json
from .cad_file import check_cad_file
from .capture import capture_cameras
from .design import SpacecraftDesign
from .families import get_family
from .frame_labels import instances_from_json, label_frame
from .label_files import CocoImage, class_counts, write_coco_gt, write_yolo
from .labels import PartLabel, to_detections
from .noise import add_sensor_noise
from .points import sample_frame_points
from .render_api import SceneRenderer, design_instances
from .sampler import sample_design
from .scene_spec import SceneSpec, TargetSpec

#: Bump when the meaning of the outputs changes (invalidates resumed frames).
SYNTH_FORMAT = 1

RendererFactory = Callable[[TargetSpec, "SpacecraftDesign | None", object], SceneRenderer]


@dataclass
class SceneResult:
    out: Path
    frames: int
    rendered: int
    reused: int
    seconds: float
    render_seconds: list = field(default_factory=list)  # per frame rendered in this run
    boxes_per_class: dict = field(default_factory=dict)
    points: int = 0


def _target_record(spec: SceneSpec) -> tuple[dict, SpacecraftDesign | None]:
    t = spec.target
    if t.design is not None:
        return {"kind": "design", "family": t.design.family, "role": None, "seed": t.design.seed,
                "given_design": True, "design": t.design.to_json()}, t.design
    if t.kind == "design":
        design = sample_design(t.family, t.seed)
        fam = get_family(t.family)
        rec = {"kind": "design", "family": t.family, "role": fam.role, "seed": t.seed,
               "family_settings": fam.to_json(), "design": design.to_json()}
        if t.dataset is not None:  # a detector dataset's design: which one, and its split there
            rec["dataset"] = t.dataset.to_json()
        return rec, design
    for path, what in ((t.cad_path, "CAD model"), (t.labels_path, "label map")):
        if not Path(path).is_file():
            raise SatSplatError(f"{what} not found", path)
    check_cad_file(t.cad_path)
    return {"kind": "cad", "cad_path": str(Path(t.cad_path).resolve()), "cad_sha256": file_digest(t.cad_path),
            "labels_path": str(Path(t.labels_path).resolve()), "labels_sha256": file_digest(t.labels_path)}, None


def _save_record(path: Path, labels: list[PartLabel], xyz, rgb, seconds: float) -> None:
    buf = io.BytesIO()
    np.savez(buf, xyz=np.asarray(xyz, np.float64), rgb=np.asarray(rgb, np.uint8),
             meta=np.frombuffer(json.dumps({"labels": [lab.to_json() for lab in labels],
                                            "render_seconds": seconds}).encode(), dtype=np.uint8))
    write_bytes(path, buf.getvalue())


def _load_record(path: Path):
    with np.load(path) as z:
        meta = json.loads(bytes(z["meta"]).decode())
        return [PartLabel.from_json(d) for d in meta["labels"]], z["xyz"].copy(), z["rgb"].copy(), meta["render_seconds"]


def build_scene(spec: SceneSpec, out_dir, make_renderer: RendererFactory, progress: ProgressCallback | None = None,
                info: dict | None = None) -> SceneResult:
    """Render ``spec`` into ``out_dir`` (resuming), write the scene layout, return a summary.

    ``make_renderer(target, design, render_settings)`` builds the target in a renderer.
    ``info`` (e.g. the Blender version) is recorded in scene.json.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    target_rec, design = _target_record(spec)
    out.mkdir(parents=True, exist_ok=True)
    cache = out / ".synth"
    renderer: SceneRenderer | None = None

    def get_renderer() -> SceneRenderer:
        nonlocal renderer
        if renderer is None:
            renderer = make_renderer(spec.target, design, spec.render)
        return renderer

    try:
        target_fp = fingerprint(target_rec)
        inst_path = cache / "instances.json"
        if design is not None:
            instances = design_instances(design)
            centre, radius = design.bounding_sphere()
        else:
            cached = json.loads(inst_path.read_text()) if inst_path.exists() else None
            if cached is not None and cached.get("target") == target_fp:
                instances = instances_from_json(cached["instances"])
                centre, radius = np.asarray(cached["centre"]), float(cached["radius"])
            else:
                r = get_renderer()
                instances = r.instances
                lo, hi = r.bounds()
                centre, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo) / 2.0)
        write_json(inst_path, {"target": target_fp, "instances": [i.to_json() for i in instances],
                               "centre": list(map(float, centre)), "radius": radius})
        W, H = spec.render.width, spec.render.height
        cameras, capture_meta = capture_cameras(spec.capture, W, H, centre, radius)
        manifest = Manifest(out)
        common = fingerprint(SYNTH_FORMAT, target_fp, spec.render.to_json(), spec.lighting.to_json(),
                             spec.labels.to_json(), spec.points_per_frame, spec.seed)
        frames, rendered, reused, times = [], 0, 0, []
        tris = None
        for k in track(range(len(cameras)), total=len(cameras), desc="synth scene", callback=progress):
            cam = cameras[k]
            stem = Path(cam.name).stem
            motion_to = None
            if spec.render.motion_blur > 0 and len(cameras) > 1:
                motion_to = cameras[k + 1] if k + 1 < len(cameras) else cameras[k - 1]
            fp = fingerprint(common, cam.K, cam.R, cam.t, k,
                             None if motion_to is None else [motion_to.R, motion_to.t])
            rec_path = cache / f"{stem}.npz"
            label_path = out / "labels" / f"{stem}.txt"
            names = (f"images/{cam.name}", f"labels/{stem}.txt", f".synth/{stem}.npz")
            kept = _kept_frame(manifest, out, names, fp, rec_path)
            if kept is not None:
                labels, xyz, rgb, secs = kept
                reused += 1
            else:
                r = get_renderer()
                if tris is None:
                    tris = r.triangles()
                ts = time.perf_counter()
                frame = r.render(cam, spec.lighting, motion_to)
                secs = time.perf_counter() - ts
                times.append(secs)
                labels = label_frame(frame, cam, instances, tris, spec.labels)
                xyz, rgb = sample_frame_points(frame.index, frame.position, frame.rgb, spec.points_per_frame,
                                               np.random.default_rng([spec.seed, k, 2]))
                image = frame.rgb
                if spec.render.noise > 0:
                    image = add_sensor_noise(image, spec.render.noise, np.random.default_rng([spec.seed, k, 1]))
                write_image(out / "images" / cam.name, image)
                write_yolo(label_path, to_detections(labels), W, H)
                _save_record(rec_path, labels, xyz, rgb, secs)
                for n in names:
                    manifest.record(n, fp, save=False)
                manifest.save()
                rendered += 1
            frames.append((cam, labels, xyz, rgb, secs))
        info = dict(info or {})
        if renderer is not None:
            info.update(getattr(renderer, "info", {}))
            if getattr(renderer, "report", None):
                target_rec["import_report"] = renderer.report
        result = _write_aggregates(out, spec, target_rec, instances, cameras, capture_meta, frames, info)
        result.rendered, result.reused = rendered, reused
        result.render_seconds = times
        result.seconds = time.perf_counter() - t0
        return result
    finally:
        if renderer is not None:
            renderer.close()


def _kept_frame(manifest: Manifest, out: Path, names, fp: str, rec_path: Path):
    """The stored frame when its image, label file and record are whole and made from ``fp``
    (the label file and record of earlier versions, unrecorded, must at least exist and load)."""
    if not manifest.is_fresh(names[0], fp):
        return None
    for n in names[1:]:
        if not (manifest.is_fresh(n, fp) if n in manifest else (out / n).is_file()):
            return None
    try:
        return _load_record(rec_path)
    except Exception:  # a damaged record (any numpy/zip error) is redone
        return None


def _write_aggregates(out: Path, spec: SceneSpec, target_rec: dict, instances, cameras, capture_meta: dict,
                      frames, info: dict) -> SceneResult:
    W, H = spec.render.width, spec.render.height
    xyz = np.concatenate([f[2] for f in frames]) if frames else np.zeros((0, 3))
    rgb = np.concatenate([f[3] for f in frames]) if frames else np.zeros((0, 3), np.uint8)
    if len(xyz) > spec.max_points:
        keep = np.sort(np.random.default_rng([spec.seed, 3]).choice(len(xyz), spec.max_points, replace=False))
        xyz, rgb = xyz[keep], rgb[keep]
    if len(xyz) == 0:
        raise SatSplatError("no frame shows the target: check the range, the field of view and the trajectory", out)
    write_colmap_text(out / "sparse" / "0", cameras, xyz, rgb)
    write_transforms_json(out / "transforms.json", cameras, "images")
    coco, dets_all, frame_recs = [], [], []
    for cam, labels, _, _, secs in frames:
        dets = to_detections(labels)
        dets_all.append(dets)
        coco.append(CocoImage(cam.name, W, H, dets, [lab.visible_px for lab in labels if lab.kept]))
        frame_recs.append({"image": f"images/{cam.name}", "labels": [lab.to_json() for lab in labels],
                           "render_seconds": secs})
    write_coco_gt(out / "annotations.json", coco, CLASSES)
    counts = class_counts(dets_all)
    rendered_times = [f[4] for f in frames]
    write_json(out / "scene.json", {
        "generator": "satsplat.synth", "satsplat_version": __version__, "format": SYNTH_FORMAT,
        "classes": list(CLASSES), "spec": spec.to_json(), "target": target_rec,
        "instances": [i.to_json() for i in instances], "capture_resolved": capture_meta,
        "label_rules": spec.labels.to_json(), "renderer": info,
        "boxes_per_class": counts, "points3D": int(len(xyz)),
        "mean_render_seconds": float(np.mean(rendered_times)) if rendered_times else None,
        "frames": frame_recs,
    })
    return SceneResult(out, len(frames), 0, 0, 0.0, [], counts, int(len(xyz)))
