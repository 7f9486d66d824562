"""``satsplat synth scene|dataset``: synthetic satellite scenes and detector datasets (Blender/Cycles).

``satsplat synth scene --out DIR`` with no target options builds the project's DEFAULT scene
(``synth.scene_spec``: an ``unknown``-family spacecraft, 84 circumnavigation views, 320x240).
Both commands resume: finished frames that match their inputs are kept.
"""

from __future__ import annotations

import argparse

from ..io.progress import log_lines
from ..synth.capture import TRAJECTORIES
from ..synth.augment import PRESETS
from ..synth.dataset import VIEW_MODES
from ..synth.families import FAMILIES, TRAIN_FAMILIES, VAL_FAMILIES
from ..synth.labels import LabelRules
from ..synth.options import SUN_CHOICES, dataset_spec_from_options, scene_spec_from_options
from .options import count, fraction, integer, number, seed

_PIXELS = integer(8, 16384, "pixels")
_ANGLE = number(-360.0, 360.0, "degrees")


def _render_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("rendering (Cycles, CPU)")
    g.add_argument("--width", type=_PIXELS, default=320, help="image width in pixels (default 320)")
    g.add_argument("--height", type=_PIXELS, default=240, help="image height in pixels (default 240)")
    g.add_argument("--samples", type=integer(1, 65536, "samples"), default=None, help="Cycles samples per pixel (default 16, denoised)")
    g.add_argument("--no-denoise", dest="denoise", action="store_false", help="turn OpenImageDenoise off")
    g.add_argument("--threads", type=integer(0, 1024, "threads"), default=0, help="render threads (default 0: one per CPU core)")
    g.add_argument("--noise", type=number(0.0, 255.0, "8-bit levels"), default=0.0, help="camera noise: read-noise sigma in 8-bit levels")
    g.add_argument("--fov", type=number(0.0, 180.0, "degrees", open_lo=True, open_hi=True), default=45.0, help="horizontal field of view in degrees (default 45)")
    g = p.add_argument_group("labels")
    rules = LabelRules()
    g.add_argument("--min-visible", type=fraction, default=None,
                   help=f"drop parts with less of their silhouette visible (default {rules.min_visible_fraction})")
    g.add_argument("--min-size", type=number(0.0, None, "pixels"), default=None,
                   help=f"drop boxes with a side under this many px (default {rules.min_size_px:g})")


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``satsplat synth scene`` (the headless script parses the same)."""
    p.add_argument("--out", required=True, help="output scene folder")
    p.add_argument("--from-scene", default=None, metavar="SCENE_JSON",
                   help="rebuild the scene a scene.json describes (its spec; the other options are ignored)")
    g = p.add_argument_group("target (default: the project's default scene)")
    g.add_argument("--family", choices=sorted(FAMILIES), default=None, help="design family (default unknown)")
    g.add_argument("--seed", type=seed, default=None, help="design seed (default 6)")
    g.add_argument("--cad", default=None, help="a CAD model (.glb/.gltf/.blend) instead of a procedural design")
    g.add_argument("--labels", default=None, help="the CAD model's label map (JSON: object name -> class or null)")
    g.add_argument("--design", default=None,
                   help="a design JSON (or a scene.json / dataset design record) instead of --family/--seed")
    g.add_argument("--design-index", type=integer(0, 999_999, "designs"), default=None,
                   help="design K of a detector dataset (`synth dataset --family F --seed S`: design seed "
                        "S x 1e6 + K) instead of --seed; the defaults are the shipped detector's dataset "
                        "(known, seed 0, 100 designs, val fraction 0.2), whose 80 train designs it saw")
    g.add_argument("--dataset-seed", type=seed, default=None, help="that dataset's --seed (default 0)")
    g.add_argument("--dataset-designs", type=count, default=100,
                   help="that dataset's --designs (default 100; with the val fraction it fixes the split)")
    g.add_argument("--dataset-val-fraction", type=number(0.0, 1.0, open_hi=True), default=0.2,
                   help="that dataset's --val-fraction (default 0.2)")
    g = p.add_argument_group("capture")
    g.add_argument("--trajectory", choices=TRAJECTORIES, default="circumnavigation")
    g.add_argument("--frames", type=integer(1, 100_000, "views"), default=84, help="number of views (default 84)")
    g.add_argument("--range", dest="range_m", type=number(0.0, None, "metres", open_lo=True), default=None,
                   help="camera range in metres (default: from the target's size)")
    g.add_argument("--elevation-amplitude", type=number(0.0, 90.0, "degrees"), default=30.0,
                   help="circumnavigation: elevation swing in degrees (default 30)")
    g.add_argument("--yaw-step", type=_ANGLE, default=5.0, help="orion: target yaw step in degrees (default 5)")
    g.add_argument("--altitude-km", type=number(0.0, None, "km", open_lo=True), default=500.0, help="cw-*: target orbit altitude (default 500 km)")
    g.add_argument("--motion-blur", type=number(0.0, 1.0, "a fraction of the frame-to-frame motion"), default=0.0,
                   help="shutter as a fraction of the frame-to-frame camera motion (default 0: off)")
    g = p.add_argument_group("lighting")
    g.add_argument("--sun", choices=SUN_CHOICES, default="fixed",
                   help="fixed in the target frame, relative to each camera, or full (behind the camera)")
    g.add_argument("--sun-azimuth", type=_ANGLE, default=None, help="degrees (default 35)")
    g.add_argument("--sun-elevation", type=number(-90.0, 90.0, "degrees"), default=None, help="degrees (default 25)")
    g.add_argument("--sun-strength", type=number(0.0, 1e6, "Blender units"), default=None, help="sun irradiance, Blender units (default 4; full 6)")
    g.add_argument("--earth-albedo", type=number(0.0, 1e6, "Blender units"), default=None, help="Earth-albedo fill strength (default 0.4; 0 off)")
    g.add_argument("--stars", action="store_true", help="a star field in the background")
    p.add_argument("--points-per-frame", type=integer(1, 10_000_000, "points"), default=1500, help="points3D sampled per frame (default 1500)")
    p.add_argument("--scene-seed", type=seed, default=0, help="seed of the noise, points and stars (default 0)")
    _render_arguments(p)


SCENE_KEYS = ("family", "seed", "cad", "labels", "design", "trajectory", "frames", "range_m", "fov", "width", "height",
              "samples", "denoise", "threads", "sun", "sun_azimuth", "sun_elevation", "sun_strength",
              "earth_albedo", "stars", "noise", "motion_blur", "min_visible", "min_size", "points_per_frame",
              "scene_seed", "elevation_amplitude", "yaw_step", "altitude_km", "design_index", "dataset_seed",
              "dataset_designs", "dataset_val_fraction")


def scene_options(args: argparse.Namespace) -> dict:
    return {k: getattr(args, k) for k in SCENE_KEYS}


def add_dataset_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output dataset folder")
    p.add_argument("--family", choices=sorted(FAMILIES), default="known", help="design family (default known)")
    p.add_argument("--designs", type=count, default=100, help="number of spacecraft designs (default 100)")
    p.add_argument("--views-per-design", type=count, default=10, help="random views per design (default 10)")
    p.add_argument("--seed", type=seed, default=0, help="dataset seed (design i has seed seed*1e6 + i)")
    p.add_argument("--val-fraction", type=number(0.0, 1.0, open_hi=True), default=0.2,
                   help="fraction of DESIGNS in val (default 0.2)")
    p.add_argument("--families", default=None, metavar="A,B,...",
                   help="several training families, designs dealt in turn (overrides --family; "
                        f"training families: {', '.join(TRAIN_FAMILIES)})")
    p.add_argument("--val-families", default=None, metavar="A,...",
                   help=f"families held out whole into the valfam split (e.g. {', '.join(VAL_FAMILIES)})")
    p.add_argument("--val-family-designs", type=integer(0, 1_000_000, "designs"), default=0,
                   help="designs of each held-out family")
    p.add_argument("--views", choices=VIEW_MODES, default="classic",
                   help="classic: sun behind the camera, range 0.7-1.3x; varied: any sun, eclipse, Earth behind, "
                        "range 0.45-3.5x (log-uniform)")
    p.add_argument("--augment", choices=sorted(PRESETS), default="none",
                   help="image degradations after rendering (exposure, blur, noise, JPEG, cutout...; default none)")
    p.add_argument("--range-factor", type=number(0.01, 100.0, "x the auto range"), nargs=2, default=None,
                   metavar=("LOW", "HIGH"), help="camera range as a multiple of the auto range (default by --views)")
    _render_arguments(p)


def _run_scene(args) -> int:
    from ..blender.synth.renderer import make_renderer
    from ..synth.scene_builder import build_scene

    from ..synth.scene_spec import read_scene_spec
    from ..io.outputs import check_output_dir

    check_output_dir(args.out, "scene folder")
    spec = read_scene_spec(args.from_scene) if args.from_scene else scene_spec_from_options(**scene_options(args))
    ds = spec.target.dataset
    if ds is not None:
        print(f"target: design {ds.index} of the {spec.target.family} dataset of seed {ds.seed} (design seed "
              f"{spec.target.seed}; its {ds.split} split)")
    res = build_scene(spec, args.out, make_renderer, progress=log_lines("synth scene"))
    per = f"{sum(res.render_seconds) / len(res.render_seconds):.2f} s/frame" if res.render_seconds else "nothing to render"
    print(f"scene: {res.out} -- {res.frames} frames ({res.rendered} rendered, {res.reused} kept; {per}), "
          f"{res.points} points3D, boxes {res.boxes_per_class}, {res.seconds:.1f} s")
    return 0


def _run_dataset(args) -> int:
    from ..blender.synth.renderer import make_renderer
    from ..synth.dataset import build_dataset
    from ..io.outputs import check_output_dir

    check_output_dir(args.out, "dataset folder")
    spec = dataset_spec_from_options(args.family, args.designs, args.views_per_design, args.seed, args.val_fraction,
                                     args.width, args.height, args.samples, args.denoise, args.threads, args.noise,
                                     args.min_visible, args.min_size, args.fov, families=args.families,
                                     val_families=args.val_families, val_family_designs=args.val_family_designs,
                                     views=args.views, augment=args.augment, range_factor=args.range_factor)
    res = build_dataset(spec, args.out, make_renderer, progress=log_lines("synth dataset"))
    print(f"dataset: {res.out} -- {res.images} images ({res.rendered} rendered, {res.reused} kept), "
          f"boxes {res.boxes_per_class}, {res.seconds:.1f} s")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("synth", help="synthetic satellite scenes and detector datasets (Blender Cycles)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="synth_command", metavar="WHAT")
    sub.required = True
    ps = sub.add_parser("scene", help="one scene: images, COLMAP, transforms.json, YOLO + COCO labels, scene.json")
    add_scene_arguments(ps)
    ps.set_defaults(func=_run_scene)
    pd = sub.add_parser("dataset", help="a YOLO dataset of many designs of one family (split by design)")
    add_dataset_arguments(pd)
    pd.set_defaults(func=_run_dataset)
