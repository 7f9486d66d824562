"""``run_scene``: poses -> attention centre -> rigs -> renders -> detections -> ensembles -> metrics.

One scene, one detector, one or more rigs. Every method of :mod:`satsplat_addon.ensemble` that
was asked for is applied: ``real`` (the real frame alone) and ``tta`` once per frame; ``satsplat``
and ``wbf`` once per rig. Results come back as plain data (:class:`SceneRun`) and are written to
``out/results.json``; the expensive stages are cached (:mod:`.stages`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..detect import Detector
from ..ensemble import SatSplatParams, TTAParams, WBFParams, ensemble_frames
from ..ensemble.result import EnsembleResult
from ..errors import SatSplatError
from ..evaluate.metrics import EvalResult, evaluate_detections
from ..io.atomic import write_json
from ..io.cache import file_digest
from ..io.progress import ProgressCallback
from .partmap_stage import partmap_boxes, partmap_results
from .scene import Scene
from .stages import (RigConfig, as_dict, detect_real, frame_names, ground_truth, load_geometry, load_images,
                     make_rig, render_and_detect, scene_attention)

ALL_METHODS = ("real", "tta", "satsplat", "wbf")
#: Methods a run gives only when asked for: ``partmap`` (the whole orbit lifted into the 3DGS model,
#: :mod:`.partmap_stage`) adds the results ``partmap`` and ``partmap-fused``.
OPTIONAL_METHODS = ("partmap",)
KNOWN_METHODS = ALL_METHODS + OPTIONAL_METHODS
PER_RIG = ("satsplat", "wbf")
NO_RIG = "-"


@dataclass(frozen=True)
class RunSettings:
    rigs: tuple[RigConfig, ...]
    methods: tuple[str, ...] = ALL_METHODS
    frames: int | None = None  # evenly spaced subset of the orbit (None: all)
    frame_step: int | None = None
    satsplat: SatSplatParams = field(default_factory=SatSplatParams)
    wbf: WBFParams = field(default_factory=WBFParams)
    tta: TTAParams = field(default_factory=TTAParams)
    device: str | None = None  # renderer device (None: CPU tensors as read)
    depth: bool = False  # also render each rig camera's depth (registration 'depth'; implied by it)
    # 'partmap' that cannot be lifted (e.g. no confident detection on the model): False, the run
    # stops with the reason; True, its rows are left out and the reason kept (SceneRun.partmap_skipped)
    partmap_optional: bool = False

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in KNOWN_METHODS]
        if bad:
            raise SatSplatError(f"unknown ensemble method(s) {bad}; choose from {', '.join(KNOWN_METHODS)}")
        if any(m in PER_RIG for m in self.methods) and not self.rigs:
            raise SatSplatError("the satsplat and wbf methods need at least one rig")

    def params_for(self, method: str):
        return {"satsplat": self.satsplat, "wbf": self.wbf, "tta": self.tta}.get(method)

    @property
    def wants_depth(self) -> bool:
        """Whether the rigs are rendered with depth: asked for, or needed by the SatSplatYOLO parameters."""
        return self.depth or ("satsplat" in self.methods and self.satsplat.registration == "depth")


@dataclass
class SceneRun:
    """Everything a run produced, keyed by (rig key or '-', method)."""

    scene: Scene
    out: Path
    frames: list[int]
    names: list[str]
    real: list
    renders: dict[str, list]  # rig key -> per frame, its renders' Detections
    results: dict[tuple[str, str], list[EnsembleResult]]
    metrics: dict[tuple[str, str], EvalResult]
    rigs: dict[str, RigConfig]
    timings: dict[str, float]
    rig_objects: dict = field(default_factory=dict)  # rig key -> its Rig (cameras, parents)
    depth_rigs: tuple = ()  # rig keys rendered with depth
    partmap: list | None = None  # per frame, the part map's boxes (method 'partmap'), else None
    partmap_skipped: str | None = None  # why the part map was left out (RunSettings.partmap_optional)

    def geometry(self, key: str) -> list | None:
        """Rig ``key``'s per-frame geometry (cameras and render depth) read from disk, or None when
        it was rendered without depth. Read on demand: a rig's depth maps are large."""
        if key not in self.depth_rigs:
            return None
        return load_geometry(self.scene, self.frames, self.rig_objects[key], self.out / "rigs" / key / "renders")

    def to_json(self) -> dict:
        return {
            "scene": str(self.scene.root),
            "frames": self.names,
            "rigs": {k: dataclasses.asdict(c) for k, c in self.rigs.items()},
            "timings_s": self.timings,
            "metrics": [{"rig": k[0], "method": k[1], **m.to_json()} for k, m in self.metrics.items()],
            # per frame: boxes and where each came from; the per-group trace stays out (it is large
            # for m = 64: rerun satsplat_yolo on one frame to see it)
            "outputs": {f"{k[0]}|{k[1]}": [_compact(r.to_json()) for r in v] for k, v in self.results.items()},
        }


def _compact(record: dict) -> dict:
    info = {k: v for k, v in record.get("info", {}).items() if k != "groups"}
    return {**record, "info": info}


def load_model(scene: Scene, device: str | None = None):
    """The scene's 3DGS model and its file digest (the render cache key)."""
    from ..gaussians import read_ply

    if scene.model_path is None:
        raise SatSplatError("the scene has no 3DGS model (gaussians.ply): train one with `satsplat train` "
                            "or pass --model", scene.root)
    model = read_ply(scene.model_path)
    return (model if device is None else model.to(device=device)), file_digest(scene.model_path)


def real_results(real: list, settings: RunSettings, images=None, detector: Detector | None = None,
                 progress: ProgressCallback | None = None) -> dict[tuple[str, str], list[EnsembleResult]]:
    """The methods that need no rig (``real``; ``tta``, which re-detects on ``images()``, a callable)."""
    results: dict[tuple[str, str], list[EnsembleResult]] = {}
    if "real" in settings.methods:
        results[(NO_RIG, "real")] = ensemble_frames(real, None, method="real")
    if "tta" in settings.methods:
        results[(NO_RIG, "tta")] = ensemble_frames(real, None, settings.tta, "tta", images(), detect=detector,
                                                   progress=progress)
    return results


def rig_results(real: list, renders: list, key: str, settings: RunSettings,
                geometry: list | None = None) -> dict[tuple[str, str], list[EnsembleResult]]:
    """The per-rig methods (``satsplat``, ``wbf``) on one rig's render detections (``geometry``: its
    per-frame cameras and render depth, for SatSplatYOLO's registration 'depth')."""
    return {(key, m): ensemble_frames(real, renders, settings.params_for(m), m,
                                      geometry=geometry if m == "satsplat" else None)
            for m in PER_RIG if m in settings.methods}


def score_results(scene: Scene, frames: list[int], results: dict) -> dict[tuple[str, str], EvalResult]:
    """Every result (one entry per frame of ``frames``) evaluated against the ground truth ({} without any)."""
    if scene.ground_truth is None:
        return {}
    names = frame_names(scene, frames)
    gt = as_dict(names, ground_truth(scene, frames))
    return {k: evaluate_detections(as_dict(names, [r.detections for r in v]), gt) for k, v in results.items()}


def run_scene(scene: Scene, detector: Detector, settings: RunSettings, out: str | Path,
              progress: ProgressCallback | None = None, log=print,
              render_detector: Detector | None = None, executor=None) -> SceneRun:
    """Run the pipeline; ``detector`` runs on the real frames (and TTA), ``render_detector``
    (default: the same) on the renders -- e.g. a low evaluation threshold for the real frames and
    the usual inference threshold for the renders, whose boxes are the ensemble's evidence.
    ``executor`` (:mod:`..render.executors`, default in process) renders the rigs and detects
    on the real frames and the renders."""
    out = Path(out)
    render_detector = detector if render_detector is None else render_detector
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    frames = scene.select(settings.frames, settings.frame_step)
    names = frame_names(scene, frames)
    ac = scene_attention(scene)
    log(f"{scene.name}: {len(frames)} of {len(scene.cameras)} frames; attention centre "
        f"{ac.point.round(3).tolist()} (conditioning {ac.rcond:.2f})")
    real = detect_real(scene, frames, detector, out, progress, executor=executor)
    timings["detect_real"] = time.perf_counter() - t0
    t = time.perf_counter()
    results = real_results(real, settings, lambda: load_images(scene, frames), detector, progress)
    if "tta" in settings.methods:
        timings["tta"] = time.perf_counter() - t
    renders: dict[str, list] = {}
    rigs: dict = {}
    partmap = partmap_skipped = None
    if settings.rigs or "partmap" in settings.methods:
        model, model_id = load_model(scene, settings.device)
    if "partmap" in settings.methods:
        t = time.perf_counter()
        cams = [scene.cameras[i] for i in frames]
        try:
            partmap = partmap_boxes(model, model_id, cams, real, out, progress=progress, log=log)
        except SatSplatError as e:
            if not settings.partmap_optional:
                raise
            partmap_skipped = str(e)
            log(f"  part map: left out ({e})")
        else:
            results.update({(NO_RIG, m): v for m, v in partmap_results(real, partmap).items()})
        timings["partmap"] = time.perf_counter() - t
    if settings.rigs:
        for cfg in settings.rigs:
            t = time.perf_counter()
            rig_out = out / "rigs" / cfg.key
            rig = rigs[cfg.key] = make_rig(scene, frames, cfg, rig_out / "rig")
            renders[cfg.key] = render_and_detect(scene, model, model_id, rig, render_detector, rig_out,
                                                 settings.device, progress, executor=executor,
                                                 depth=settings.wants_depth)
            timings[f"render+detect {cfg.key}"] = time.perf_counter() - t
            geometry = load_geometry(scene, frames, rig, rig_out / "renders") if settings.wants_depth else None
            results.update(rig_results(real, renders[cfg.key], cfg.key, settings, geometry))
            del geometry
            log(f"  {cfg.key}: {len(rig.cameras)} renders in {timings[f'render+detect {cfg.key}']:.0f} s")
    metrics = score_results(scene, frames, results)
    timings["total"] = time.perf_counter() - t0
    run = SceneRun(scene, out, frames, names, real, renders, results, metrics, {c.key: c for c in settings.rigs},
                   timings, rigs, tuple(rigs) if settings.wants_depth else (), partmap, partmap_skipped)
    write_json(out / "results.json", run.to_json(), indent=None)
    return run
