"""Poses from images alone: SIFT, matching and incremental mapping with pycolmap (CPU).

``run_sfm(images, out)`` writes a scene in the scene layout (docs/conventions.md) that ``satsplat train`` reads:
``out/images`` (the input images, copied unless ``out/images`` is the input), ``out/sparse/0``
(COLMAP text: cameras, registered images, points3D with colours) and ``out/transforms.json``.
pycolmap's database and raw models stay in ``out/.sfm``. The poses are in COLMAP's arbitrary
frame and scale; only the largest reconstruction is kept and unregistered images are listed.

Choices: one shared camera (an orbit is filmed by one camera); ``PINHOLE`` by default, since the
renderer ignores distortion (``SIMPLE_RADIAL`` etc. are accepted and then warned about when
read); a SIFT peak threshold of 0.002 (COLMAP: 0.0067) because a satellite on black space at
inspection resolution offers few features, and for the same reason lower mapper thresholds
(COLMAP's in brackets): 10 matches per pair (15), 40 inliers for the initial pair (100) with a
triangulation angle of 8 deg (16), 15 inliers to register an image (30); sequential matching (frames of an orbit are in order, ~4x faster than exhaustive) with
loop detection off (it needs a vocabulary tree file) and a generous overlap.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from ..errors import SatSplatError
from ..io.images import list_images
from ..io.progress import ProgressCallback
from .types import PoseSet

MATCHERS = ("sequential", "exhaustive")


@dataclass(frozen=True)
class SfmResult:
    poses: PoseSet
    registered: int
    images: int
    unregistered: tuple[str, ...]
    points: int
    out: Path


def _pycolmap():
    try:
        import pycolmap
    except ImportError:
        raise SatSplatError("pycolmap is not installed (pip install pycolmap); it is needed for `satsplat sfm`") \
            from None
    return pycolmap


def run_sfm(images: str | Path, out: str | Path, matcher: str = "sequential", camera_model: str = "PINHOLE",
            overlap: int = 12, max_image_size: int = 3200, max_features: int = 8192, peak_threshold: float = 0.002,
            threads: int = -1, seed: int = 0, progress: ProgressCallback | None = None) -> SfmResult:
    """Estimate camera poses and a sparse point cloud from ``images`` (module docstring)."""
    pycolmap = _pycolmap()
    if matcher not in MATCHERS:
        raise SatSplatError(f"unknown matcher {matcher!r} (one of {', '.join(MATCHERS)})")
    images, out = Path(images), Path(out)
    names = [p.name for p in list_images(images, minimum=3, what="structure from motion")]
    existed = out.exists()
    try:
        return _run_sfm(pycolmap, images, out, names, matcher, camera_model, overlap, max_image_size, max_features,
                        peak_threshold, threads, seed, progress)
    except BaseException:
        # a failed run leaves nothing behind: neither its work folder nor an output folder it created
        shutil.rmtree(out / ".sfm", ignore_errors=True)
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise


def _run_sfm(pycolmap, images: Path, out: Path, names, matcher, camera_model, overlap, max_image_size, max_features,
             peak_threshold, threads, seed, progress) -> SfmResult:
    work = out / ".sfm"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    db = work / "database.db"

    def step(done):
        if progress is not None and progress(done, 3) is False:
            from ..io.progress import Cancelled

            raise Cancelled(f"structure from motion cancelled after step {done} of 3")

    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = camera_model
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.max_image_size = max_image_size
    extraction.num_threads = threads
    extraction.sift.max_num_features = max_features
    extraction.sift.peak_threshold = peak_threshold
    try:
        pycolmap.extract_features(db, images, image_names=names, camera_mode=pycolmap.CameraMode.SINGLE,
                                  reader_options=reader, extraction_options=extraction,
                                  device=pycolmap.Device.cpu)
        step(1)
        if matcher == "sequential":
            pairing = pycolmap.SequentialPairingOptions()
            pairing.overlap = overlap
            pairing.loop_detection = False
            pycolmap.match_sequential(db, pairing_options=pairing, device=pycolmap.Device.cpu)
        else:
            pycolmap.match_exhaustive(db, device=pycolmap.Device.cpu)
        step(2)
        options = pycolmap.IncrementalPipelineOptions()
        options.num_threads = threads
        options.random_seed = seed
        options.min_num_matches = 10
        options.mapper.init_min_num_inliers = 40
        options.mapper.abs_pose_min_num_inliers = 15
        options.mapper.init_min_tri_angle = 8.0
        maps = pycolmap.incremental_mapping(db, images, work / "sparse", options=options)
    except (RuntimeError, ValueError) as e:
        raise SatSplatError(f"pycolmap failed: {e}", images) from None
    step(3)
    if not maps:
        raise SatSplatError("structure from motion registered no images (too few features or matches: textured, "
                            "overlapping views are needed)", images)
    rec = max(maps.values(), key=lambda r: r.num_reg_images())
    if rec.num_reg_images() < 2:
        raise SatSplatError("structure from motion registered fewer than 2 images", images)
    raw = work / "model"
    raw.mkdir()
    rec.write_text(str(raw))
    return _write_scene(raw, images, out, names)


def _write_scene(raw: Path, images: Path, out: Path, names: list[str]) -> SfmResult:
    from .colmap_model import write_colmap_text
    from .loader import read_colmap
    from .transforms_json import write_transforms_json

    poses = read_colmap(raw, image_dir=images)
    img_out = out / "images"
    if img_out.resolve() != images.resolve():
        img_out.mkdir(parents=True, exist_ok=True)
        for cam in poses.cameras:
            shutil.copy2(images / cam.name, img_out / cam.name)
    write_colmap_text(out / "sparse" / "0", poses.cameras, poses.points_xyz, poses.points_rgb)
    write_transforms_json(out / "transforms.json", poses.cameras)
    registered = {c.name for c in poses.cameras}
    final = read_colmap(out / "sparse" / "0", image_dir=img_out)
    return SfmResult(final, len(registered), len(names), tuple(n for n in names if n not in registered),
                     0 if final.points_xyz is None else len(final.points_xyz), out)
