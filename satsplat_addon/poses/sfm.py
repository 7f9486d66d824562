"""Poses from images alone: tracks along the ordered orbit, then mapping (CPU).

``run_sfm(images, out, ...)`` writes a scene in the layout ``satsplat train`` reads:
``out/images`` (the input images, copied unless ``out/images`` is the input), ``out/sparse/0``
(COLMAP text: cameras, registered images, points3D with colours), ``out/transforms.json`` and
``out/sfm_report.json`` (see :mod:`.sfm_report`). pycolmap's database, the prepared images and
the raw models stay in ``out/.sfm``. Poses are in an arbitrary frame and scale (metric and in the
priors' frame when pose priors are given: pycolmap's mappers use them in bundle adjustment, the
orbit mapper only to move its model into their frame). The largest model is kept; when images
stay unregistered the model and report are written and :class:`SfmIncomplete` is raised
(unless ``allow_partial``), so a partial result is never silent.

Choices, each measured on the default scene (docs/sfm.md):

- one shared camera; known intrinsics (``intrinsics``) are held fixed, which alone halves the
  rotation error; unknown ones start at COLMAP's guess and are refined (``PINHOLE``: the
  renderer ignores distortion);
- the prepared images are brightened (``gamma`` 0.5: the shadowed side of a satellite is
  nearly black) and the empty background is masked (pixels darker than ``background`` on all
  channels, grown by 2 px), so that nothing is detected in the renderer's faint background
  noise, which otherwise matches as a static "watermark" and wrecks the geometry;
- ``features="flow"`` (default): every frame's corners flowed directly to its ``window`` neighbours
  on each side with a small LK window and a strict forward-backward check, joined into long tracks
  where they land on a detected corner, kept as the track's observation where they do not (dark
  frames) (:func:`.sfm_tracks.flow_tracks`);
  ``features="corners"``: corners joined by flow only where detected in both frames (the previous
  default); ``features="tracks"``: KLT tracks through the ordered orbit, cut every
  ``track_length`` frames; ``features="sift"``: SIFT matched over the orbit pairs or COLMAP's
  sequential / exhaustive matching;
- ``mapper="auto"`` (default): the orbit mapper (:mod:`.sfm_orbit`: PnP growth along the ordered
  orbit, explicit loop closure, numpy bundle adjustment with the camera fixed) when the intrinsics
  are known and the features are ``flow``, COLMAP's incremental mapper otherwise;
- ``upscale``: features found on enlarged copies (intrinsics scaled, and scaled back after);
- pixel thresholds suited to 320x240 (COLMAP's defaults are for megapixel images): RANSAC 1 px,
  triangulation / filtering ``pixel_error`` (1.5 px), absolute pose 2x that, all at the input
  resolution (pycolmap's mappers; the orbit mapper: 2 px while growing, 1 px at the end);
- ``mapper="incremental"`` or ``"global"`` (GLOMAP, measured worse here): pycolmap's;
- ``refine_photometric`` (opt-in, 0 by default): that many steps of photometric pose refinement
  through a 3DGS model of the images (:mod:`.sfm_photometric`) after the mapping; the refined poses
  replace the model's, the report says it ran and, with the truth, the errors before it;
  ``photometric_rate`` (1e-2), ``photometric_silhouette`` (1; None: the trainer's own) and
  ``photometric_rounds`` (1; 2 for an orbit bent by a weak stretch, see docs/sfm.md) tune it.
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import SatSplatError
from ..io.progress import Cancelled, ProgressCallback
from .sfm_inputs import Intrinsics, read_pose_priors
from .sfm_photometric import PhotometricOptions
from .sfm_report import SfmReport, compare_to_truth, track_stats
from .types import PoseSet

MATCHERS = ("orbit", "sequential", "exhaustive")
FEATURES = ("flow", "corners", "tracks", "sift")
MAPPERS = ("auto", "orbit", "incremental", "global")
STEPS = 4  # progress steps of the structure from motion itself
PHOTOMETRIC_STEPS = 100  # of the photometric refinement (its percent), between the mapping and the report


def progress_steps(options: "SfmOptions") -> int:
    """The ``total`` that ``run_sfm`` reports its progress against with these options."""
    return STEPS + (PHOTOMETRIC_STEPS if options.refine_photometric else 0)


class SfmIncomplete(SatSplatError):
    """Some images stayed unregistered; the largest model was written with them listed."""

    def __init__(self, message: str, result: "SfmResult"):
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class SfmResult:
    poses: PoseSet
    registered: int
    images: int
    unregistered: tuple[str, ...]
    points: int
    out: Path
    report: SfmReport | None = None


@dataclass(frozen=True)
class SfmOptions:
    features: str = "flow"
    matcher: str = "orbit"
    window: int = 8  # orbit pairs: each frame with the next `window` (wrapping around); flow: on each side
    track_length: int = 6  # tracks: a track continues under a new id after this many frames (0: never)
    closed: bool = True  # the orbit's last frame neighbours its first
    camera_model: str = "PINHOLE"
    intrinsics: Intrinsics | None = None
    refine_intrinsics: bool | None = None  # None: refine only when not given
    upscale: float = 1.0
    gamma: float = 0.5
    background: int = 8  # 0-255; -1: no mask
    max_features: int = 3000
    peak_threshold: float = 0.002  # SIFT
    overlap: int = 12  # sequential matcher
    pixel_error: float = 1.5
    ransac_px: float = 1.0
    mapper: str = "auto"
    min_inliers: int | None = None  # 2D-3D inliers to register an image (None: 10 orbit, 15 incremental)
    priors: str | None = None  # pose-prior file
    threads: int = -1
    seed: int = 0
    path_smoothing: float = 1.0  # orbit mapper: strength of the smooth-path prior in its adjustments (0: off)
    patch_rounds: int = 0  # orbit mapper: rounds of reference-patch re-location after the model (0: off)
    patch_reference: str = "central"  # which observation of a track the others are matched against
    refine_photometric: int = 0  # steps of photometric pose refinement through a 3DGS model (0: off)
    photometric_rate: float = PhotometricOptions.rotation_lr  # its pose rates (radians, fraction of the extent)
    photometric_silhouette: float | None = PhotometricOptions.silhouette_weight  # None: the trainer's own
    photometric_rounds: int = 1  # its rounds, each a new model from the last round's poses
    photometric_modes: int = 0  # its smooth corrections shared along the orbit (harmonics; 0: none)
    photometric_smooth: float | None = None  # its corrections smoothed along the orbit (frames; None: auto)
    extra: dict = field(default_factory=dict)

    def check(self) -> None:
        for name, value, allowed in (("features", self.features, FEATURES), ("matcher", self.matcher, MATCHERS),
                                     ("mapper", self.mapper, MAPPERS)):
            if value not in allowed:
                raise SatSplatError(f"unknown {name} {value!r} (one of {', '.join(allowed)})")
        if self.features != "sift" and self.matcher != "orbit":
            raise SatSplatError(f"{self.features} are matched along the orbit: use --matcher orbit, or --features sift")
        if not 1 <= self.upscale <= 4:
            raise SatSplatError(f"--upscale must be between 1 and 4, got {self.upscale}")
        if not 0.1 <= self.gamma <= 3:
            raise SatSplatError(f"--gamma must be between 0.1 and 3, got {self.gamma}")
        if self.window < 1:
            raise SatSplatError(f"--window must be at least 1, got {self.window}")
        if self.mapper == "orbit" and self.features != "flow":
            raise SatSplatError(f"--mapper orbit maps --features flow tracks, not {self.features}")
        if self.mapper == "orbit" and self.intrinsics is None:
            raise SatSplatError("--mapper orbit needs the camera's intrinsics (--intrinsics FILE, --camera-params "
                                "fx,fy,cx,cy or --focal F); without them use --mapper incremental")
        if not (math.isfinite(self.path_smoothing) and 0 <= self.path_smoothing <= 100):
            raise SatSplatError(f"--path-smoothing must be between 0 (off) and 100, got {self.path_smoothing}")
        if self.patch_rounds < 0:
            raise SatSplatError(f"--patch-rounds must be 0 or more, got {self.patch_rounds}")
        if self.patch_rounds and self.upscale != 1:
            raise SatSplatError("--patch-rounds works on the images at their own size: leave --upscale at 1")
        if self.patch_rounds and self.resolved_mapper() != "orbit":
            raise SatSplatError("--patch-rounds refines the orbit mapper's model: it needs the intrinsics and "
                                "--features flow")
        if self.patch_reference not in ("central", "contrast"):
            raise SatSplatError(f"unknown --patch-reference {self.patch_reference!r} (central or contrast)")
        if not 0 <= self.refine_photometric <= 1_000_000:
            raise SatSplatError(f"--refine-photometric must be 0 (off) or a number of steps, got "
                                f"{self.refine_photometric}")
        if not (math.isfinite(self.photometric_rate) and 0 < self.photometric_rate <= 0.1):
            raise SatSplatError(f"--photometric-rate must be above 0 and at most 0.1, got {self.photometric_rate}")
        if self.photometric_silhouette is not None and not (math.isfinite(self.photometric_silhouette)
                                                            and 0 <= self.photometric_silhouette <= 100):
            raise SatSplatError(f"--photometric-silhouette must be between 0 and 100, got "
                                f"{self.photometric_silhouette}")
        if not 1 <= self.photometric_rounds <= 20:
            raise SatSplatError(f"--photometric-rounds must be between 1 and 20, got {self.photometric_rounds}")
        if not 0 <= self.photometric_modes <= 20:
            raise SatSplatError(f"--photometric-modes must be between 0 and 20, got {self.photometric_modes}")
        if self.photometric_smooth is not None and not (math.isfinite(self.photometric_smooth)
                                                        and 0 <= self.photometric_smooth <= 50):
            raise SatSplatError(f"--photometric-smooth must be between 0 (off) and 50 frames, got "
                                f"{self.photometric_smooth}")
        if self.mapper == "orbit" and self.refine_intrinsics:
            raise SatSplatError("--mapper orbit holds the intrinsics fixed: --refine-intrinsics goes with --mapper "
                                "incremental or global")

    def resolved_photometric_smooth(self) -> float:
        """``photometric_smooth``, or when None: ``SMOOTH_AFTER_PATH_PRIOR`` frames after the orbit mapper's
        smooth-path prior (whose errors are smooth along the orbit), else 0 (off)."""
        from .sfm_photometric import SMOOTH_AFTER_PATH_PRIOR

        if self.photometric_smooth is not None:
            return float(self.photometric_smooth)
        return SMOOTH_AFTER_PATH_PRIOR if self.resolved_mapper() == "orbit" and self.path_smoothing > 0 else 0.0

    def resolved_mapper(self) -> str:
        if self.mapper != "auto":
            return self.mapper
        return "orbit" if self.features == "flow" and self.intrinsics is not None and not self.refine_intrinsics \
            else "incremental"


#: COLMAP's features and mapper; the tracks' graph and rotations; the orbit mapper's compiled loops
SFM_MODULES = ("pycolmap", "scipy", "numba")


def missing_modules() -> list[str]:
    """The modules structure from motion needs that this Python cannot import."""
    import importlib

    missing = []
    for name in SFM_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    return missing


def _pycolmap():
    missing = missing_modules()
    if missing:
        raise SatSplatError(f"{' and '.join(missing)} {'is' if len(missing) == 1 else 'are'} not installed "
                            f"(pip install {' '.join(missing)}); needed for `satsplat sfm`")
    import pycolmap

    return pycolmap


def list_images(folder: Path) -> list[str]:
    """The image names of ``folder`` (the project's image lister), at least three."""
    from ..io.images import list_images as _list

    return [p.name for p in _list(folder, minimum=3, what="structure from motion")]


def _read_all(folder: Path, names: list[str]) -> list[np.ndarray]:
    import cv2

    out, sizes = [], {}
    for n in names:
        im = cv2.imread(str(folder / n), cv2.IMREAD_COLOR)
        if im is None:
            raise SatSplatError("cannot read this image", folder / n)
        sizes.setdefault((im.shape[1], im.shape[0]), []).append(n)
        out.append(im)
    if len(sizes) > 1:
        (w, h), common = max(sizes.items(), key=lambda kv: len(kv[1]))
        odd = [(s, ns[0]) for s, ns in sizes.items() if s != (w, h)]
        raise SatSplatError(f"the images share one camera but differ in size: {len(common)} are {w}x{h}, "
                            f"{odd[0][1]} is {odd[0][0][0]}x{odd[0][0][1]}; resize them to one size or remove "
                            "the odd ones", folder)
    return out


def _prepare(ims: list[np.ndarray], names: list[str], opts: SfmOptions, img_dir: Path, mask_dir: Path | None):
    """Brightened (and enlarged) copies for feature detection, with background masks."""
    import cv2

    img_dir.mkdir(parents=True)
    if mask_dir is not None:
        mask_dir.mkdir(parents=True)
    lut = (255.0 * (np.arange(256) / 255.0) ** opts.gamma).round().astype(np.uint8)
    grays, masks = [], []
    for im, n in zip(ims, names):
        mask = None
        if opts.background >= 0:
            mask = cv2.dilate((im.max(2) > opts.background).astype(np.uint8) * 255, np.ones((5, 5), np.uint8))
        if opts.upscale != 1:
            im = cv2.resize(im, None, fx=opts.upscale, fy=opts.upscale, interpolation=cv2.INTER_CUBIC)
            if mask is not None:
                mask = cv2.resize(mask, (im.shape[1], im.shape[0]), interpolation=cv2.INTER_NEAREST)
        im = lut[im]
        cv2.imwrite(str(img_dir / n), im)
        if mask_dir is not None:
            cv2.imwrite(str(mask_dir / f"{n}.png"), mask)
        grays.append(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY))
        masks.append(mask)
    return grays, masks


def run_sfm(images: str | Path, out: str | Path, options: SfmOptions | None = None, *,
            truth: str | Path | None = None, allow_partial: bool = False,
            progress: ProgressCallback | None = None, **kwargs) -> SfmResult:
    """Estimate camera poses and a sparse point cloud from ``images`` (module docstring).

    ``options`` or keyword arguments naming :class:`SfmOptions` fields; ``truth``: a pose source
    with the true poses, compared in the report. A run that fails leaves nothing behind (neither
    its work folder nor an output folder it created); an incomplete one (``SfmIncomplete``)
    keeps the largest model it wrote, with the unregistered images listed.
    """
    out = Path(out)
    existed = out.exists()
    try:
        return _run_sfm(images, out, options, truth=truth, allow_partial=allow_partial, progress=progress,
                        **kwargs)
    except SfmIncomplete:
        raise
    except BaseException:
        shutil.rmtree(out / ".sfm", ignore_errors=True)
        if not existed and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise


def _run_sfm(images, out: Path, options: SfmOptions | None, *, truth, allow_partial: bool,
             progress: ProgressCallback | None, **kwargs) -> SfmResult:
    pycolmap = _pycolmap()
    if options is None:
        options = SfmOptions(**kwargs)
    elif kwargs:
        raise SatSplatError("give either options or keyword settings, not both")
    opts = options
    opts.check()
    t0 = time.time()
    images, out = Path(images), Path(out)
    names = list_images(images)
    truth_poses = None
    if truth is not None:
        from .loader import load_poses

        truth_poses = load_poses(truth)
        if out.resolve() == Path(truth_poses.source).resolve().parent.parent or \
                out.resolve() == Path(truth_poses.source).resolve().parent:
            raise SatSplatError("--out would overwrite the true poses compared against: choose another folder", out)
    ims = _read_all(images, names)
    height, width = ims[0].shape[:2]
    intr = None if opts.intrinsics is None else opts.intrinsics.check(width, height)
    priors = None if opts.priors is None else read_pose_priors(opts.priors, names)
    refine = (intr is None) if opts.refine_intrinsics is None else opts.refine_intrinsics
    s = float(opts.upscale)

    work = out / ".sfm"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    db_path = work / "database.db"

    total = progress_steps(opts)

    def step(done):
        if progress is not None and progress(done, total) is False:
            raise Cancelled(f"structure from motion cancelled after step {done} of {total}")

    use_mask_dir = opts.background >= 0 and opts.features == "sift"
    grays, masks = _prepare(ims, names, opts, work / "images", work / "masks" if use_mask_dir else None)
    step(1)
    mapper = opts.resolved_mapper()
    obs = None
    if opts.features == "flow":
        from .sfm_tracks import edge_whitening, flow_tracks

        track, frame, xy = flow_tracks(grays, masks, window=opts.window, closed=opts.closed,
                                       max_corners=opts.max_features, min_distance=2.0 * s, fb_px=0.3 * s,
                                       snap_px=1.0 * s)
        obs = (track, frame, (xy + 0.5) / s)  # COLMAP pixels of the input images
        whiten = edge_whitening(grays, frame, xy) if mapper == "orbit" else None
        step(2)
    if mapper == "orbit":
        model = _map_orbit(obs, names, intr, width, height, opts, images, whiten)
        if opts.patch_rounds:
            model, obs = _patch_rounds(model, obs, grays, intr, width, height, opts)
        step(3)
        cams, xyz, rgb = _orbit_outputs(model, obs, names, intr, width, height, ims)
        result = _write_outputs(cams, xyz, rgb, images, out, names)
        inl = model.inlier & model.registered[obs[1]] & model.triangulated[obs[0]]
        from .sfm_geometry import reprojection_errors

        err, _ = reprojection_errors(np.array(intr.K), model.R, model.t, model.X[obs[0][inl]], obs[1][inl],
                                     obs[2][inl])
        tl = track_stats(np.bincount(obs[0][inl])[np.unique(obs[0][inl])])
        models = [result.registered]
        reproj = float(err.mean()) if len(err) else 0.0
        mapping = {"mapper": "orbit", **model.log}
        if priors is not None:
            mapping["priors_alignment"] = _align_to_priors(result, priors, out, images)
            result = _reload(out, images, names, result)
    else:
        maps = _colmap_models(pycolmap, db_path, work, images, names, grays, masks, obs, opts, intr, refine, priors,
                              width, height, s, step)
        step(3)
        if not maps:
            raise SatSplatError("structure from motion registered no images: too few features or matches (give the "
                                "known intrinsics with --intrinsics/--camera-params, try --upscale 2 or --features "
                                "sift)", images)
        ranked = sorted(maps.values(), key=lambda r: r.num_reg_images(), reverse=True)
        rec = ranked[0]
        if rec.num_reg_images() < 3:
            raise SatSplatError(f"structure from motion registered only {rec.num_reg_images()} images together: too "
                                "few matches between neighbouring frames", images)
        raw = work / "model"
        raw.mkdir()
        rec.write_text(str(raw))
        result = _write_scene(raw, images, out, names, s, width, height, opts.gamma)
        tl = track_stats(p.track.length() for p in rec.points3D.values())
        models = [r.num_reg_images() for r in ranked]
        reproj = float(rec.compute_mean_reprojection_error()) / s
        mapping = {"mapper": mapper}
    photometric = None
    if opts.refine_photometric:
        result, photometric = _refine_photometric(result, out, images, names, opts, truth_poses,
                                                  _photometric_progress(progress, total))
    report = SfmReport(
        images=len(names), registered=result.registered, unregistered=list(result.unregistered),
        models=models, points=result.points, mean_reprojection_error_px=reproj,
        track_length_mean=tl[0], track_length_median=tl[1], track_length_max=tl[2],
        seconds=round(time.time() - t0, 1), settings=_settings(opts, intr, refine, mapper),
        priors=None if priors is None else priors.source, mapping=mapping, photometric=photometric)
    if truth_poses is not None:
        report.truth = str(truth_poses.source)
        try:
            report.errors = compare_to_truth(result.poses, truth_poses)
        except SatSplatError as e:  # the model stands; say why it was not compared
            report.truth = f"{truth_poses.source} (not compared: {e})"
    report.write(out)
    result = SfmResult(result.poses, result.registered, result.images, result.unregistered, result.points, out,
                       report)
    step(total)
    if result.unregistered and not allow_partial:
        split = (f"the orbit split into {len(models)} models ({', '.join(str(k) for k in models)} images) that share "
                 "no image and cannot be merged; " if len(models) > 1 else "")
        raise SfmIncomplete(
            f"registered {result.registered} of {result.images} images: {split}the largest model is in {out} and "
            f"{out / 'sfm_report.json'} lists the {len(result.unregistered)} unregistered images. To register more, "
            "give the camera's intrinsics (--intrinsics FILE or --camera-params fx,fy,cx,cy), add frames between "
            "the weak ones, or pose priors (--priors); or accept it with --allow-partial", result)
    return result


def _colmap_models(pycolmap, db_path: Path, work: Path, images: Path, names, grays, masks, obs, opts: SfmOptions,
                   intr, refine: bool, priors, width: int, height: int, s: float, step) -> dict:
    """Features into pycolmap's database, matched and verified, then its incremental or global mapper."""
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = opts.camera_model
    if intr is not None:
        if opts.camera_model != "PINHOLE":
            raise SatSplatError("known intrinsics (fx, fy, cx, cy) go with --camera-model PINHOLE")
        reader.camera_params = ",".join(repr(v) for v in intr.scaled(s))
    if opts.background >= 0 and opts.features == "sift":
        reader.mask_path = work / "masks"
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.max_image_size = max(width, height) * int(np.ceil(s)) + 1
    extraction.num_threads = opts.threads
    extraction.sift.max_num_features = opts.max_features if opts.features == "sift" else 1
    extraction.sift.peak_threshold = opts.peak_threshold
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.max_error = opts.ransac_px * s
    pair_list = None
    try:
        pycolmap.extract_features(db_path, work / "images", image_names=names, camera_mode=pycolmap.CameraMode.SINGLE,
                                  reader_options=reader, extraction_options=extraction, device=pycolmap.Device.cpu)
        if opts.matcher == "orbit":
            from .sfm_tracks import orbit_pairs

            pair_list = orbit_pairs(len(names), opts.window, opts.closed)
        if opts.features == "flow":
            _write_flow_tracks(pycolmap, db_path, names, obs, s, pair_list, work / "pairs.txt")
            pycolmap.verify_matches(db_path, work / "pairs.txt", verification)
        elif opts.features != "sift":
            _write_tracks(pycolmap, db_path, names, grays, masks, pair_list, opts, work / "pairs.txt")
            step(2)
            pycolmap.verify_matches(db_path, work / "pairs.txt", verification)
        else:
            matching = pycolmap.FeatureMatchingOptions()
            matching.num_threads = opts.threads
            if opts.matcher == "orbit":
                (work / "pairs.txt").write_text("".join(f"{names[i]} {names[j]}\n" for i, j in pair_list))
                pairing = pycolmap.ImportedPairingOptions()
                pairing.match_list_path = work / "pairs.txt"
                pycolmap.match_image_pairs(db_path, matching_options=matching, pairing_options=pairing,
                                           verification_options=verification, device=pycolmap.Device.cpu)
            elif opts.matcher == "sequential":
                pairing = pycolmap.SequentialPairingOptions()
                pairing.overlap = opts.overlap
                pairing.loop_detection = False
                pycolmap.match_sequential(db_path, matching_options=matching, pairing_options=pairing,
                                          verification_options=verification, device=pycolmap.Device.cpu)
            else:
                pycolmap.match_exhaustive(db_path, matching_options=matching, verification_options=verification,
                                          device=pycolmap.Device.cpu)
            step(2)
        if priors is not None:
            _write_priors(pycolmap, db_path, priors)
        return _map(pycolmap, db_path, work, opts, refine, priors is not None)
    except (RuntimeError, ValueError) as e:
        raise SatSplatError(f"pycolmap failed: {e}", images) from None


def _map_orbit(obs, names, intr, width: int, height: int, opts: SfmOptions, images: Path, whiten=None):
    from .sfm_orbit import map_orbit

    track, frame, xy = obs
    if len(track) == 0:
        raise SatSplatError("structure from motion found no features to track (images of empty space?)", images)
    K = np.array(intr.K)
    model = map_orbit(track, frame, xy, K, len(names), width, height, closed=opts.closed,
                      min_inliers=opts.min_inliers or 10, window=opts.window, whiten=whiten,
                      smooth=opts.path_smoothing)
    if model.registered.sum() < 3:
        raise SatSplatError(f"structure from motion registered only {int(model.registered.sum())} images together: "
                            "too few matches between neighbouring frames", images)
    return model


def _patch_rounds(model, obs, grays, intr, width: int, height: int, opts: SfmOptions):
    """Observations re-located against one reference per track, then the final schedule again (rounds)."""
    from .sfm_orbit import refine_orbit
    from .sfm_tracks import edge_whitening, reference_patch_positions

    track, frame, xy = obs
    K = np.array(intr.K)
    moved = 0
    for _ in range(opts.patch_rounds):
        use = model.registered[frame] & model.triangulated[track]
        xy, done = reference_patch_positions(grays, K, model.R, model.t, model.X, track, frame, obs[2], use,
                                             reference=opts.patch_reference)
        whiten = edge_whitening(grays, frame, xy - 0.5)
        model = refine_orbit(model, track, frame, xy, K, len(grays), width, height,
                             min_inliers=opts.min_inliers or 10, whiten=whiten, smooth=opts.path_smoothing,
                             closed=opts.closed)
        moved = int(done.sum())
    model.log["patch_rounds"] = {"rounds": opts.patch_rounds, "reference": opts.patch_reference,
                                 "relocated": moved}
    return model, (track, frame, xy)


def _orbit_outputs(model, obs, names, intr, width: int, height: int, ims):
    """Cameras of the registered frames, and the points with the mean colour of their observations."""
    from ..cameras import Camera

    track, frame, xy = obs
    like = Camera(intr.fx, intr.fy, intr.cx, intr.cy, width, height)
    cams = [like.with_pose(model.R[f], model.t[f], name=names[f]) for f in np.nonzero(model.registered)[0]]
    use = model.inlier & model.registered[frame] & model.triangulated[track]
    keep = np.unique(track[use])
    xi = np.clip(np.floor(xy[use, 0]).astype(int), 0, width - 1)
    yi = np.clip(np.floor(xy[use, 1]).astype(int), 0, height - 1)
    bgr = np.stack([ims[f][y, x] for f, x, y in zip(frame[use], xi, yi)]).astype(np.float64) if use.any() \
        else np.zeros((0, 3))
    rank = np.searchsorted(keep, track[use])
    total = np.zeros((len(keep), 3))
    np.add.at(total, rank, bgr)
    rgb = (total / np.maximum(np.bincount(rank, minlength=len(keep)), 1)[:, None])[:, ::-1]
    return cams, model.X[keep], np.clip(rgb.round(), 0, 255).astype(np.uint8)


def _photometric_progress(progress: ProgressCallback | None, total: int) -> ProgressCallback | None:
    """The refinement's ``(step, steps)`` as run_sfm's progress: after the mapping's 3 steps, its
    percent (reported when it changes); False from ``progress`` stops the refinement."""
    if progress is None:
        return None
    last = {"pct": -1}

    def report(done: int, steps: int):
        pct = done * PHOTOMETRIC_STEPS // max(1, steps)
        if pct == last["pct"]:
            return None
        last["pct"] = pct
        return progress(min(STEPS - 1 + pct, total - 1), total)

    return report


def _refine_photometric(result: "SfmResult", out: Path, images: Path, names, opts: SfmOptions, truth_poses,
                        progress: ProgressCallback | None = None):
    """The registered poses refined through a 3DGS model of the images (:mod:`.sfm_photometric`),
    written over the model's; the report's account (with the errors before, when the truth is known).
    ``progress(step, steps)`` follows the refinement's steps; False cancels it."""
    from .colmap_model import write_colmap_text
    from .sfm_photometric import photometric_options, refine_poses
    from .transforms_json import write_transforms_json

    before = None
    if truth_poses is not None:
        try:
            e = compare_to_truth(result.poses, truth_poses)
            before = {k: getattr(e, k) for k in ("centre_median_pct", "centre_max_pct", "rotation_median_deg",
                                                 "rotation_max_deg")}
        except SatSplatError:
            before = None
    popts = photometric_options(opts.refine_photometric, seed=opts.seed, threads=opts.threads,
                                rate=opts.photometric_rate, silhouette=opts.photometric_silhouette,
                                rounds=opts.photometric_rounds, modes=opts.photometric_modes, closed=opts.closed,
                                smooth=opts.resolved_photometric_smooth())
    res = refine_poses(result.poses, options=popts, progress=progress)
    poses = result.poses
    write_colmap_text(out / "sparse" / "0", res.cameras, poses.points_xyz, poses.points_rgb)
    write_transforms_json(out / "transforms.json", res.cameras)
    info = {"iterations": popts.iterations, "warmup": popts.warmup, "rounds": popts.rounds, "rate": popts.rotation_lr,
            "modes": popts.orbit_modes, "smooth_frames": popts.smooth_frames,
            "pass_smooth_frames": popts.pass_smooth_frames,
            "rate_ramp": popts.rate_ramp, "silhouette_weight": popts.silhouette_weight, "seconds": round(res.seconds, 1),
            "gaussians": res.log["gaussians"],
            "correction_deg_median": res.log["correction_deg_median"],
            "correction_deg_max": res.log["correction_deg_max"],
            "shift_median": res.log["shift_median"], "shift_max": res.log["shift_max"],
            "final_loss": res.log["losses"][-1][1] if res.log["losses"] else None, "errors_before": before}
    return _reload(out, images, names, result), info


def _align_to_priors(result: "SfmResult", priors, out: Path, images: Path) -> dict:
    """Move the orbit model into the priors' frame (a least-squares similarity of the centres)."""
    from dataclasses import replace

    from .colmap_model import write_colmap_text
    from .sfm_report import umeyama
    from .transforms_json import write_transforms_json

    ref = dict(zip(priors.names, priors.positions))
    cams = [c for c in result.poses.cameras if c.name in ref]
    if len(cams) < 3:
        return {"aligned": False, "reason": f"only {len(cams)} registered images have a prior"}
    s, Q, u = umeyama(np.array([c.center for c in cams]), np.array([ref[c.name] for c in cams]))
    moved = [replace(c, R=c.R @ Q.T, t=s * c.t - c.R @ Q.T @ u) for c in result.poses.cameras]
    xyz = result.poses.points_xyz
    write_colmap_text(out / "sparse" / "0", moved, None if xyz is None else s * xyz @ Q.T + u,
                      result.poses.points_rgb)
    write_transforms_json(out / "transforms.json", moved)
    return {"aligned": True, "scale": float(s), "images": len(cams)}


def _reload(out: Path, images: Path, names, result: "SfmResult") -> "SfmResult":
    from .loader import read_colmap

    final = read_colmap(out / "sparse" / "0", image_dir=out / "images")
    return SfmResult(final, result.registered, result.images, result.unregistered, result.points, out)


def _write_flow_tracks(pycolmap, db_path: Path, names, obs, s: float, pairs, pairs_file: Path) -> None:
    """Flow tracks as keypoints (one per observation) and matches (the tracks two orbit neighbours share)."""
    track, frame, xy = obs
    per_frame = [np.nonzero(frame == f)[0] for f in range(len(names))]

    def matches(i, j):
        _, a, b = np.intersect1d(track[per_frame[i]], track[per_frame[j]], assume_unique=True, return_indices=True)
        return np.stack([a, b], 1)

    _write_database(pycolmap, db_path, names, [(xy[idx] * s).astype(np.float32) for idx in per_frame], pairs,
                    matches, pairs_file)


def _write_database(pycolmap, db_path: Path, names, keypoints, pairs, matches, pairs_file: Path) -> None:
    """Replace the database's keypoints (COLMAP pixel frame, per image of ``names``) and matches:
    ``matches(i, j)`` -> (M, 2) keypoint indices of images i and j, for every pair of ``pairs``
    (pairs with fewer than 8 are left out); the pairs written go to ``pairs_file``."""
    db = pycolmap.Database.open(db_path)
    try:
        img_ids = {im.name: im.image_id for im in db.read_all_images()}
        db.clear_keypoints()
        db.clear_descriptors()
        db.clear_matches()
        db.clear_two_view_geometries()
        for n, k in zip(names, keypoints):
            db.write_keypoints(img_ids[n], k)
        written = []
        for i, j in pairs:
            m = matches(i, j)
            if len(m) < 8:
                continue
            a, b = img_ids[names[i]], img_ids[names[j]]
            if a > b:
                a, b, m = b, a, m[:, ::-1]
            db.write_matches(a, b, np.ascontiguousarray(m, dtype=np.uint32))
            written.append((names[i], names[j]))
    finally:
        db.close()
    pairs_file.write_text("".join(f"{x} {y}\n" for x, y in written))


def _settings(opts: SfmOptions, intr: Intrinsics | None, refine: bool, mapper: str) -> dict:
    d = {k: getattr(opts, k) for k in ("features", "matcher", "window", "track_length", "closed", "camera_model",
                                       "upscale", "gamma",
                                       "background", "max_features", "peak_threshold", "pixel_error", "ransac_px",
                                       "mapper", "min_inliers", "seed", "patch_rounds", "patch_reference")}
    d["intrinsics"] = None if intr is None else [intr.fx, intr.fy, intr.cx, intr.cy]
    d["intrinsics_source"] = None if intr is None else intr.source
    d["refine_intrinsics"] = refine
    d["mapper_used"] = mapper
    if mapper == "orbit":
        d["path_smoothing"] = opts.path_smoothing
    d["refine_photometric"] = opts.refine_photometric
    if opts.refine_photometric:
        d["photometric_rate"] = opts.photometric_rate
        d["photometric_silhouette"] = opts.photometric_silhouette
        d["photometric_rounds"] = opts.photometric_rounds
        d["photometric_modes"] = opts.photometric_modes
        d["photometric_smooth"] = opts.resolved_photometric_smooth()
    return d


def _write_tracks(pycolmap, db_path: Path, names, grays, masks, pairs, opts: SfmOptions, pairs_file: Path) -> None:
    from .sfm_tracks import common_tracks, detect_corners, flow_matches, track_sequence

    s = opts.upscale
    if opts.features == "tracks":
        kps, ids = track_sequence(grays, masks, opts.max_features, 3.0 * s, fb_px=0.5 * s,
                                  max_length=opts.track_length)
    else:
        kps, ids = [detect_corners(g, m, opts.max_features, 3.0 * s) for g, m in zip(grays, masks)], None

    def matches(i, j):
        if ids is not None and j - i <= opts.window:  # along the sequence: the tracks both frames see
            return common_tracks(ids[i], ids[j])
        # corners, or across the wrap-around: flow one frame's points onto the other's
        return flow_matches(grays[j], grays[i], kps[j], kps[i], fb_px=0.5 * s, snap_px=1.0 * s)[:, ::-1]

    _write_database(pycolmap, db_path, names, [(k + 0.5).astype(np.float32) for k in kps],  # OpenCV -> COLMAP pixels
                    pairs, matches, pairs_file)


def _write_priors(pycolmap, db_path: Path, priors) -> None:
    db = pycolmap.Database.open(db_path)
    try:
        by_name = {im.name: im for im in db.read_all_images()}
        for n, p, sig in zip(priors.names, priors.positions, priors.sigmas):
            prior = pycolmap.PosePrior()
            prior.corr_data_id = by_name[n].data_id
            prior.position = np.asarray(p, np.float64)
            prior.position_covariance = np.eye(3) * float(sig) ** 2
            prior.coordinate_system = pycolmap.PosePriorCoordinateSystem.CARTESIAN
            db.write_pose_prior(prior)
    finally:
        db.close()


def _map(pycolmap, db_path: Path, work: Path, opts: SfmOptions, refine: bool, use_priors: bool) -> dict:
    sparse = work / "sparse"
    sparse.mkdir()
    px = opts.pixel_error * opts.upscale
    if opts.mapper == "global":
        o = pycolmap.GlobalPipelineOptions()
        o.num_threads = opts.threads
        o.random_seed = opts.seed
        o.min_num_matches = 10
        o.mapper.bundle_adjustment.refine_focal_length = refine
        o.mapper.bundle_adjustment.refine_extra_params = refine
        return pycolmap.global_mapping(db_path, work / "images", sparse, options=o)
    o = pycolmap.IncrementalPipelineOptions()
    o.num_threads = opts.threads
    o.random_seed = opts.seed
    o.min_num_matches = 10
    o.mapper.init_min_num_inliers = 40
    o.mapper.init_min_tri_angle = 8.0
    o.mapper.abs_pose_min_num_inliers = opts.min_inliers or 15
    o.mapper.init_max_error = px
    o.mapper.filter_max_reproj_error = px
    o.mapper.abs_pose_max_error = 2 * px
    o.triangulation.complete_max_reproj_error = px
    o.triangulation.merge_max_reproj_error = px
    o.ba_refine_focal_length = refine
    o.ba_refine_principal_point = False
    o.ba_refine_extra_params = refine
    if use_priors:
        o.use_prior_position = True
        o.use_robust_loss_on_prior_position = True
    for k, v in opts.extra.items():  # expert pycolmap settings by name (tracking settings are skipped)
        for target in (o, o.mapper):
            if hasattr(target, k):
                setattr(target, k, v)
                break
    return pycolmap.incremental_mapping(db_path, work / "images", sparse, options=o)


def _write_scene(raw: Path, images: Path, out: Path, names: list[str], scale: float, width: int,
                 height: int, gamma: float) -> SfmResult:
    from dataclasses import replace

    from .loader import read_colmap

    poses = read_colmap(raw, image_dir=images)
    cams = tuple(replace(c, fx=c.fx / scale, fy=c.fy / scale, cx=c.cx / scale, cy=c.cy / scale, width=width,
                         height=height) for c in poses.cameras)
    rgb = poses.points_rgb
    if rgb is not None and gamma != 1:  # the points took their colours from the brightened copies
        rgb = (255.0 * (rgb / 255.0) ** (1.0 / gamma)).round().astype(np.uint8)
    return _write_outputs(cams, poses.points_xyz, rgb, images, out, names)


def _write_outputs(cams, xyz, rgb, images: Path, out: Path, names: list[str]) -> SfmResult:
    """``out/images`` (copied), ``out/sparse/0`` and ``out/transforms.json`` for the registered cameras."""
    from .colmap_model import write_colmap_text
    from .loader import read_colmap
    from .transforms_json import write_transforms_json

    img_out = out / "images"
    if img_out.resolve() != images.resolve():
        img_out.mkdir(parents=True, exist_ok=True)
        for cam in cams:
            shutil.copy2(images / cam.name, img_out / cam.name)
    write_colmap_text(out / "sparse" / "0", cams, xyz, rgb)
    write_transforms_json(out / "transforms.json", cams)
    registered = {c.name for c in cams}
    final = read_colmap(out / "sparse" / "0", image_dir=img_out)
    return SfmResult(final, len(registered), len(names), tuple(n for n in names if n not in registered),
                     0 if final.points_xyz is None else len(final.points_xyz), out)
