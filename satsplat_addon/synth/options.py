"""Flat options (CLI flags, operator properties) -> the plain specs the builders take.

The CLI (``satsplat synth scene|dataset``), the Blender operator (``satsplat.synth_scene``)
and the headless script share these option names and defaults, so the three produce the
same scene for the same options. ``None`` means "the default" (e.g. ``range_m=None``: pick
the range from the target's size; ``family=None`` and ``seed=None``: the DEFAULT scene).
"""

from __future__ import annotations

from ..errors import SatSplatError
from .capture import CaptureSpec
from .dataset import DatasetSpec
from .design import read_design_file
from .labels import LabelRules
from .lighting import Lighting
from .render_settings import RenderSettings
from .scene_spec import SceneSpec, TargetSpec

SUN_CHOICES = ("fixed", "camera", "full")


def lighting_from_options(sun: str = "fixed", sun_azimuth: float | None = None, sun_elevation: float | None = None,
                          sun_strength: float | None = None, sun_angle: float | None = None,
                          earth_albedo: float | None = None, stars: bool = False, star_seed: int = 0) -> Lighting:
    """``sun``: "fixed" (azimuth/elevation in the target frame), "camera" (relative to each camera's
    back direction) or "full" (the paper's worst case: straight behind the camera)."""
    if sun not in SUN_CHOICES:
        raise SatSplatError(f"--sun must be one of {SUN_CHOICES}, got {sun!r}")
    base = Lighting()
    kw = dict(sun_mode="camera" if sun in ("camera", "full") else "fixed",
              sun_azimuth_deg=base.sun_azimuth_deg if sun_azimuth is None else float(sun_azimuth),
              sun_elevation_deg=base.sun_elevation_deg if sun_elevation is None else float(sun_elevation),
              sun_strength=(6.0 if sun == "full" else base.sun_strength) if sun_strength is None else float(sun_strength),
              sun_angle_deg=base.sun_angle_deg if sun_angle is None else float(sun_angle),
              earth_albedo=base.earth_albedo if earth_albedo is None else float(earth_albedo),
              stars=bool(stars), star_seed=int(star_seed))
    if sun == "full":
        kw["sun_azimuth_deg"], kw["sun_elevation_deg"] = 0.0, 0.0
    return Lighting(**kw)


def render_from_options(width: int = 320, height: int = 240, samples: int | None = None, denoise: bool = True,
                        threads: int = 0, noise: float = 0.0, motion_blur: float = 0.0, seed: int = 0) -> RenderSettings:
    base = RenderSettings()
    return RenderSettings(width=int(width), height=int(height), samples=base.samples if samples is None else int(samples),
                          denoise=bool(denoise), threads=int(threads), noise=float(noise),
                          motion_blur=float(motion_blur), seed=int(seed))


def scene_spec_from_options(family: str | None = None, seed: int | None = None, cad: str | None = None,
                            labels: str | None = None, design: str | None = None, trajectory: str = "circumnavigation", frames: int = 84,
                            range_m: float | None = None, fov: float = 45.0, width: int = 320, height: int = 240,
                            samples: int | None = None, denoise: bool = True, threads: int = 0,
                            sun: str = "fixed", sun_azimuth: float | None = None, sun_elevation: float | None = None,
                            sun_strength: float | None = None, earth_albedo: float | None = None,
                            stars: bool = False, noise: float = 0.0, motion_blur: float = 0.0,
                            min_visible: float | None = None, min_size: float | None = None,
                            points_per_frame: int = 1500, scene_seed: int = 0,
                            elevation_amplitude: float = 30.0, yaw_step: float = 5.0,
                            altitude_km: float = 500.0, design_index: int | None = None,
                            dataset_seed: int | None = None, dataset_designs: int = 100,
                            dataset_val_fraction: float = 0.2) -> SceneSpec:
    """The scene the options describe (no target options: the DEFAULT scene). ``design``: a JSON
    file holding a design (a design record, a scene.json, a dataset design record).
    ``design_index``: design K of the one-family detector dataset ``satsplat synth dataset --family
    FAMILY --designs dataset_designs --seed dataset_seed --val-fraction dataset_val_fraction``
    (defaults: the shipped detector's, family known), the very design that dataset rendered."""
    if dataset_seed is not None and design_index is None:
        raise SatSplatError("--dataset-seed picks a detector dataset: give the design with --design-index")
    if design_index is not None and seed is not None:
        raise SatSplatError("give either --seed (a design seed) or --design-index (a dataset's design), not both")
    if sum([bool(cad or labels), bool(design), family is not None or seed is not None or design_index is not None]) > 1:
        raise SatSplatError("give one target: --family/--seed (a procedural design), --family/--design-index "
                            "(a detector dataset's design), --design FILE, or --cad/--labels (a CAD model)")
    if design_index is not None:
        from .dataset import dataset_target

        target = dataset_target("known" if family is None else family, 0 if dataset_seed is None else dataset_seed,
                                design_index, dataset_designs, dataset_val_fraction)
    elif cad or labels:
        target = TargetSpec(cad_path=cad or None, labels_path=labels or None)
    elif design:
        target = TargetSpec(design=read_design_file(design))
    else:
        target = TargetSpec(family=family, seed=seed)
    rules = LabelRules()
    capture = CaptureSpec(trajectory=trajectory, frames=int(frames), range_m=range_m, fov_deg=float(fov),
                          yaw_step_deg=float(yaw_step), elevation_amplitude_deg=float(elevation_amplitude),
                          altitude_km=float(altitude_km))
    return SceneSpec(
        target=target, capture=capture,
        lighting=lighting_from_options(sun, sun_azimuth, sun_elevation, sun_strength, None, earth_albedo, stars,
                                       scene_seed),
        render=render_from_options(width, height, samples, denoise, threads, noise, motion_blur, scene_seed),
        labels=LabelRules(rules.min_visible_fraction if min_visible is None else float(min_visible),
                          rules.min_size_px if min_size is None else float(min_size)),
        points_per_frame=int(points_per_frame), seed=int(scene_seed))


def _names(value) -> tuple[str, ...]:
    """A comma-separated list of family names (or a sequence of them) as a tuple."""
    if value is None:
        return ()
    if isinstance(value, str):
        return tuple(v.strip() for v in value.split(",") if v.strip())
    return tuple(value)


def dataset_spec_from_options(family: str = "known", designs: int = 100, views_per_design: int = 10, seed: int = 0,
                              val_fraction: float = 0.2, width: int = 320, height: int = 240,
                              samples: int | None = None, denoise: bool = True, threads: int = 0,
                              noise: float = 0.0, min_visible: float | None = None,
                              min_size: float | None = None, fov: float = 45.0, families=None,
                              val_families=None, val_family_designs: int = 0, views: str = "classic",
                              augment: str = "none", range_factor=None) -> DatasetSpec:
    """``families`` / ``val_families``: comma-separated names; ``augment``: a preset of
    ``synth.augment.PRESETS``; ``range_factor``: (low, high) or None for the mode's default
    (classic 0.7-1.3; varied 0.45-3.5)."""
    from .augment import PRESETS

    if augment not in PRESETS:
        raise SatSplatError(f"--augment must be one of {', '.join(PRESETS)}, got {augment!r}")
    rules = LabelRules()
    if range_factor is None:
        range_factor = (0.45, 3.5) if views == "varied" else (0.7, 1.3)
    return DatasetSpec(family=family, designs=int(designs), views_per_design=int(views_per_design), seed=int(seed),
                       val_fraction=float(val_fraction),
                       render=render_from_options(width, height, samples, denoise, threads, noise, 0.0, seed),
                       labels=LabelRules(rules.min_visible_fraction if min_visible is None else float(min_visible),
                                         rules.min_size_px if min_size is None else float(min_size)),
                       fov_deg=float(fov), families=_names(families), val_families=_names(val_families),
                       val_family_designs=int(val_family_designs), views=views, augment=PRESETS[augment],
                       range_factor=tuple(float(v) for v in range_factor))

