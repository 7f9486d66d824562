"""The 3D part map as a method of a run (``satsplat run --methods ... partmap``, the experiment).

The run's real-frame detections of the whole orbit are lifted into the scene's 3DGS model and
read back in every frame (:mod:`..partmap`, ``docs/partmap.md``). Two methods come out of it:

- ``partmap``: the part map's boxes alone;
- ``partmap-fused``: each frame's own detections, untouched, plus the part map's boxes that no
  confident real box of the same class covers, at half their score (``partmap.fuse_with_frame``).

:func:`fuse_detections` adds the part map the same way to any method's output (the experiment's
``satsplat+partmap`` rows: SatSplatYOLO's local rig ensemble, then the whole orbit).

The part map is lifted from the detections of every frame of the run. It reads the detector's
outputs, never the ground truth, so lifting the test frames' detections is no leak; its settings
are fixed (:class:`PartMapSettings`), not tuned. Its boxes are stored in
``<run>/partmap/partmap.json`` with the fingerprint of what they came from (the model file, the
detections, the settings, the part map's source) and reused while that matches; the labelled
model is written beside them as ``partmap.ply``.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..detections import CLASSES, Detections
from ..ensemble.result import EnsembleResult
from ..errors import SatSplatError
from ..io.atomic import read_json, write_json
from ..io.cache import fingerprint
from ..io.progress import ProgressCallback

PARTMAP = "partmap"
PARTMAP_FUSED = "partmap-fused"
PARTMAP_DIR = "partmap"


@dataclass(frozen=True)
class PartMapSettings:
    """The part map's fixed settings (``satsplat partmap``'s defaults)."""

    conf: float = 0.25           # detections lifted from this score; also "confident" in the fusion
    outside_weight: float = 0.1  # a pixel outside every box against a detected one
    prior: float = 0.5           # "no part" prior, in weighted pixels
    min_alpha: float = 0.5       # boxes read where the model covers this much
    min_pixels: int = 4          # smallest part read off
    fuse_iou: float = 0.5        # a part-map box counts as covered by a real box of its class above this IoU
    fuse_weight: float = 0.5     # the added boxes' scores are scaled by this


@lru_cache(maxsize=1)
def _code_digest() -> str:
    root = Path(__file__).resolve().parents[1] / "partmap"
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _fingerprint(model_id: str, names: list[str], real: list[Detections], settings: PartMapSettings) -> str:
    return fingerprint({"model": model_id, "frames": list(names),
                        "real": [[d.boxes, d.classes, d.scores] for d in real],
                        "settings": asdict(settings), "code": _code_digest()})


def partmap_boxes(model, model_id: str, cameras: list, real: list[Detections], out: str | Path,
                  settings: PartMapSettings = PartMapSettings(), progress: ProgressCallback | None = None,
                  log=None) -> list[Detections]:
    """The part map's boxes in every camera's frame (``real[i]``: camera ``i``'s detections),
    from ``out/partmap/partmap.json`` when it was made from the same inputs."""
    from ..partmap import class_probabilities, collect_evidence, partmap_detections, write_partmap_ply

    if len(cameras) != len(real):
        raise SatSplatError(f"the part map needs one detection record per frame: {len(cameras)} frames, "
                            f"{len(real)} records")
    names = [c.name for c in cameras]
    folder = Path(out) / PARTMAP_DIR
    path = folder / "partmap.json"
    fp = _fingerprint(model_id, names, real, settings)
    if path.is_file():
        try:
            stored = read_json(path)
            if stored.get("fingerprint") == fp:
                return [Detections.from_json(stored["detections"][n]) for n in names]
        except (SatSplatError, KeyError, TypeError, ValueError):
            pass  # damaged or of another version: made again
    ev = collect_evidence(model, cameras, dict(zip(names, real)), conf=settings.conf, where=folder,
                          progress=progress)
    probs = class_probabilities(ev, settings.outside_weight, settings.prior)
    readout = partmap_detections(model, cameras, probs, settings.min_alpha, settings.min_pixels)
    write_partmap_ply(folder / "partmap.ply", model.means.detach().cpu().numpy(), probs)
    labelled = probs[:, :-1].max(axis=1) > probs[:, -1]
    write_json(path, {"fingerprint": fp, "settings": asdict(settings), "evidence": ev.to_json(),
                      "gaussians_per_class": {c: int(((probs.argmax(1) == k) & labelled).sum())
                                              for k, c in enumerate(CLASSES)},
                      "detections": {n: readout[n].to_json() for n in names}})
    if log is not None:
        log(f"  part map: {ev.frames} frames lifted ({ev.frames_with_boxes} with boxes), {int(labelled.sum())} "
            f"of {len(probs)} Gaussians labelled")
    return [readout[n] for n in names]


def fuse_detections(base: Detections, boxes: Detections, settings: PartMapSettings = PartMapSettings()) -> Detections:
    """``base`` untouched plus the part-map ``boxes`` it misses (``partmap.fuse_with_frame``)."""
    from ..partmap import fuse_with_frame

    return fuse_with_frame(base, boxes, conf=settings.conf, iou=settings.fuse_iou, weight=settings.fuse_weight)


def partmap_results(real: list[Detections], boxes: list[Detections],
                    settings: PartMapSettings = PartMapSettings()) -> dict[str, list[EnsembleResult]]:
    """Per frame, the ``partmap`` and ``partmap-fused`` results (origin ``partmap`` for a part-map
    box, ``real`` with its index for a real one)."""
    if len(real) != len(boxes):
        raise SatSplatError(f"{len(real)} real frames but part-map boxes for {len(boxes)}")
    alone, fused = [], []
    for r, b in zip(real, boxes):
        n = len(b)
        alone.append(EnsembleResult(b, (PARTMAP,) * n, np.full(n, -1), np.full(n, -1)))
        f = fuse_detections(r, b, settings)
        added = len(f) - len(r)
        fused.append(EnsembleResult(f, ("real",) * len(r) + (PARTMAP,) * added,
                                    np.concatenate([np.arange(len(r)), np.full(added, -1)]),
                                    np.full(len(f), -1), {"added": added}))
    return {PARTMAP: alone, PARTMAP_FUSED: fused}
