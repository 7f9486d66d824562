"""Detect on every image of a folder and write per-image results, resumably.

Output folder layout (one entry per image ``<stem>``)::

    detections/<stem>.json   image name, size, model digest, class names, settings, detections
    labels/<stem>.txt        YOLO txt with a score column (class cx cy w h score)
    drawn/<stem>.png         the image with boxes drawn (unless drawing is off)

An image whose outputs exist and were made from the same model file, image bytes and settings
(the fingerprint in the folder's manifest) is skipped, so an interrupted run resumes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..detections import Detections
from ..errors import SatSplatError
from ..io.atomic import read_json, write_json
from ..io.cache import Manifest, file_digest, fingerprint
from ..io.images import IMAGE_EXTENSIONS, list_images, write_image  # noqa: F401 (re-exported)
from ..io.progress import ProgressCallback, track
from ..labels.yolo import write_yolo
from .detector import DEFAULT_BATCH, Detector, read_rgb8
from .draw import draw_detections

RESULT_VERSION = "satsplat-detect/1"


@dataclass(frozen=True)
class FolderRun:
    images: int
    detected: int
    skipped: int
    out_dir: Path
    removed: int = 0  # images whose outputs were removed because the image is gone


def result_record(image_name: str, width: int, height: int, detector: Detector, dets: Detections) -> dict:
    """The per-image JSON record (``detections`` is ``Detections.to_json()``)."""
    return {
        "format": RESULT_VERSION,
        "image": image_name,
        "width": int(width),
        "height": int(height),
        "model": {"file": detector.path.name, "sha256": detector.digest, "layout": detector.layout.kind},
        "names": list(detector.names),
        "settings": detector.settings(),
        "detections": dets.to_json(),
    }


def detect_folder(detector: Detector, images_dir: str | os.PathLike, out_dir: str | os.PathLike,
                  batch: int = DEFAULT_BATCH, draw: bool = True,
                  progress: ProgressCallback | None = None) -> FolderRun:
    """Run ``detector`` on every image in ``images_dir``; write results under ``out_dir`` (see module doc).
    The outputs of images no longer in the folder are removed (``FolderRun.removed`` counts them)."""
    files = list_images(images_dir)
    res = detect_files(detector, files, out_dir, batch, draw, progress)
    keep = {n for f in files for n in _output_names(f.stem, True)}
    manifest = Manifest(out_dir)
    removed = manifest.forget(sorted(set(manifest.names()) - keep))
    return FolderRun(res.images, res.detected, res.skipped, res.out_dir, len({Path(n).stem for n in removed}))


def detect_files(detector: Detector, files, out_dir: str | os.PathLike, batch: int = DEFAULT_BATCH,
                 draw: bool = True, progress: ProgressCallback | None = None, executor=None) -> FolderRun:
    """Run ``detector`` on the image ``files`` (distinct stems); write results under ``out_dir``.

    ``executor`` (:mod:`..render.executors`; default in process) runs each batch of out-of-date
    images as one task (on Ray: a worker makes the detector again from :meth:`Detector.spec`
    and writes the batch's files atomically); the manifest is recorded here in image order, so
    the folder is the in-process run's, byte for byte."""
    files = [Path(f) for f in files]
    if len({f.stem for f in files}) != len(files):
        raise SatSplatError("two images share a file stem; their outputs would collide", out_dir)
    if batch < 1:
        raise SatSplatError(f"the batch size must be at least 1 image, got {batch}")
    out_dir = Path(out_dir)
    manifest = Manifest(out_dir)
    settings = detector.settings()
    todo = []
    for path in files:
        fp = fingerprint(RESULT_VERSION, detector.digest, file_digest(path), settings)
        names = _output_names(path.stem, draw)
        if not all(manifest.is_fresh(n, fp) for n in names):
            todo.append((path, fp, names))
    blocks = [todo[start:start + batch] for start in range(0, len(todo), batch)]
    if executor is None or executor.name == "inprocess":
        done = (_detect_block_with(detector, out_dir, draw, [p for p, _, _ in b]) for b in blocks)
    else:
        shared = (detector.spec(), str(out_dir), draw)
        done = executor.map(_detect_block, shared, [[str(p) for p, _, _ in b] for b in blocks])
    for block, _ in zip(blocks, track(done, total=len(blocks), desc="detect", callback=progress)):
        for _, fp, names in block:  # in image order, whichever task finished first
            for n in names:
                manifest.record(n, fp, save=False)
        manifest.save()
    return FolderRun(len(files), len(todo), len(files) - len(todo), out_dir)


def _detect_block_with(detector: Detector, out_dir: Path, draw: bool, paths: list[Path]) -> int:
    """Detect on ``paths`` (one batch) and write their outputs atomically; how many were done."""
    images = [read_rgb8(p) for p in paths]
    for path, image, dets in zip(paths, images, detector.detect_batch(images)):
        h, w = image.shape[:2]
        names = _output_names(path.stem, draw)
        if draw:
            write_image(out_dir / names[2], draw_detections(image, dets, detector.names))
        write_yolo(out_dir / names[1], dets, w, h)
        write_json(out_dir / names[0], result_record(path.name, w, h, detector, dets))
    return len(paths)


def _detect_block(shared, paths) -> int:
    """One executor task: the detector made from its spec, then :func:`_detect_block_with`."""
    spec, out_dir, draw = shared
    return _detect_block_with(Detector(**spec), Path(out_dir), draw, [Path(p) for p in paths])


def _output_names(stem: str, draw: bool) -> list[str]:
    names = [f"detections/{stem}.json", f"labels/{stem}.txt"]
    return names + [f"drawn/{stem}.png"] if draw else names


def result_path(out_dir: str | os.PathLike, image_name: str) -> Path:
    """Where :func:`detect_files` writes the JSON record of image ``image_name``."""
    return Path(out_dir) / "detections" / f"{Path(image_name).stem}.json"


def read_result(path: str | os.PathLike) -> tuple[dict, Detections]:
    """Read a per-image JSON record written by :func:`detect_folder` -> (record, detections)."""
    rec = read_json(path)
    if not isinstance(rec, dict) or "detections" not in rec:
        raise SatSplatError("not a satsplat detection record (no 'detections')", path)
    try:
        return rec, Detections.from_json(rec["detections"])
    except SatSplatError as e:
        raise SatSplatError(str(e), path) from None
