"""Import poses (COLMAP folder, transforms.json, cameras.json) as Blender cameras, or estimate
them from the images alone (structure from motion: the core ``poses.sfm.run_sfm``)."""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import BoolProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from .. import torch_env
from ..errors import SatSplatError
from ..pipeline.scene import scene_root
from ..poses import load_poses
from .camera_sync import use_camera
from .operators import reports_errors
from .props import REAL_COLLECTION, RIG_COLLECTION, RIG_RECORD
from .scene_data import add_cameras, clear_collection, ensure_collection


def import_poses(context, path: str, replace: bool = True):
    """Load ``path`` with the core loader and create one camera object per pose.

    Also records the scene folder the poses belong to (its images, ground truth and, when no
    model is set yet, its ``gaussians.ply``); a replaced pose set drops the old rig.
    """
    poses = load_poses(bpy.path.abspath(path))
    col = ensure_collection(REAL_COLLECTION)
    if replace:
        clear_collection(col)
        rig = bpy.data.collections.get(RIG_COLLECTION)
        if rig is not None:
            clear_collection(rig)
            rig.pop(RIG_RECORD, None)
    objs = add_cameras(poses.cameras, col, "real", context.scene)
    use_camera(context.scene, objs[0])
    props = context.scene.satsplat
    root = scene_root(poses.source)
    props.poses_path = str(poses.source)
    props.scene_dir = str(root)
    props.image_dir = str(poses.image_dir or root / "images")
    props.has_ground_truth = (root / "annotations.json").is_file() or (root / "labels").is_dir()
    props.has_attention = False
    props.results_summary = ""
    if not props.model_path and (root / "gaussians.ply").is_file():
        from ..splat_points import model_summary

        props.model_path = str(root / "gaussians.ply")
        props.model_info = model_summary(props.model_path).describe()
    return poses, objs


class SATSPLAT_OT_import_poses(bpy.types.Operator, ImportHelper):
    """Import camera poses (COLMAP model folder, transforms.json or INRIA cameras.json) as cameras"""

    bl_idname = "satsplat.import_poses"
    bl_label = "Import Camera Poses"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.json;*.txt;*.bin", options={"HIDDEN"})
    replace: BoolProperty(name="Replace existing", default=True,
                          description="Remove previously imported SatSplat cameras first")

    @reports_errors
    def execute(self, context):
        path = self.filepath
        # a COLMAP file picked in the browser means its folder
        if Path(path).name in ("cameras.txt", "images.txt", "cameras.bin", "images.bin", "points3D.txt", "points3D.bin"):
            path = str(Path(path).parent)
        poses, objs = import_poses(context, path, self.replace)
        self.report({"INFO"}, f"Imported {len(objs)} cameras from {poses.source}")
        return {"FINISHED"}


# Photometric Steps' "Bent Orbit": satsplat sfm --photometric-rounds 2 (docs/sfm.md)
BENT_ORBIT = dict(photometric_rounds=2)


def sfm_options(op):
    """The operator's settings -> ``SfmOptions`` (what ``satsplat sfm`` builds from its flags)."""
    from ..poses.sfm import SfmOptions
    from ..poses.sfm_inputs import read_intrinsics

    intr = read_intrinsics(bpy.path.abspath(op.intrinsics_path)) if op.intrinsics_path else None
    priors = bpy.path.abspath(op.priors_path) if op.priors_path else None
    return SfmOptions(intrinsics=intr, upscale=op.upscale, priors=priors, refine_photometric=op.refine_photometric,
                      path_smoothing=SfmOptions.path_smoothing if op.smooth_path else 0.0,
                      **(BENT_ORBIT if op.photometric_bent else {}))


def run_sfm_poses(images: str, out: str, opts, focal: float = 0.0, allow_partial: bool = False, progress=None):
    """Structure from motion with the core function (``focal`` > 0: known focal, centred principal point)."""
    from dataclasses import replace

    from ..poses.sfm import missing_modules, run_sfm

    missing = missing_modules()
    if missing:  # Blender ships neither and the extension does not bundle them
        raise SatSplatError(f"Poses from Images needs {' and '.join(missing)}, which Blender's Python does not "
                            "have: in the add-on preferences set Torch site-packages to the site-packages of a "
                            f"Python 3.11 environment that has them (pip install {' '.join(missing)}), then try again")
    if opts.refine_photometric and not torch_env.torch_available():
        raise SatSplatError(f"Photometric Steps ({opts.refine_photometric}) trains a 3DGS model, which needs torch: "
                            f"{torch_env.torch_missing_message()}, or set Photometric Steps to 0")
    from ..poses.sfm_inputs import focal_intrinsics
    from ..poses.sfm_report import find_truth

    if focal > 0 and opts.intrinsics is None:
        opts = replace(opts, intrinsics=focal_intrinsics(focal, images))
    return run_sfm(images, out, opts, truth=find_truth(Path(images)), allow_partial=allow_partial,
                   progress=progress)


class SATSPLAT_OT_sfm_poses(bpy.types.Operator):
    """Estimate camera poses from the images of an orbit alone (structure from motion), then import them"""

    bl_idname = "satsplat.sfm_poses"
    bl_label = "Poses from Images"
    bl_options = {"REGISTER", "UNDO"}

    image_dir: StringProperty(name="Images", subtype="DIR_PATH", description="folder of the orbit's images, in order")
    out_dir: StringProperty(name="Output Folder", subtype="DIR_PATH", default="//sfm_scene",
                            description="scene folder written: images, sparse/0, transforms.json, sfm_report.json")
    intrinsics_path: StringProperty(name="Intrinsics", subtype="FILE_PATH", default="",
                                    description="known camera (scene.json, transforms.json, COLMAP model or JSON "
                                                "fx/fy/cx/cy), held fixed")
    focal: FloatProperty(name="Focal (px)", default=0.0, min=0.0,
                         description="known focal length in pixels (0: unknown); principal point at the centre")
    upscale: FloatProperty(name="Upscale", default=1.0, min=1.0, max=4.0,
                           description="find features on copies enlarged this much")
    priors_path: StringProperty(name="Pose Priors", subtype="FILE_PATH", default="",
                                description="CSV name,x,y,z,sigma or JSON: nominal camera positions in metres")
    smooth_path: BoolProperty(name="Smooth Path", default=True,
                              description="with known intrinsics: hold the camera path smooth where few features "
                                          "link two frames (satsplat sfm --path-smoothing); off for images taken "
                                          "at irregular intervals")
    refine_photometric: IntProperty(name="Photometric Steps", default=0, min=0, soft_max=6000, max=1_000_000,
                                    description="then refine the poses through a 3DGS model of the images, this many "
                                                "training steps (0: off; 1000 take 1-2 minutes on 2 CPU cores "
                                                "and met every accuracy bar of the default scene, 2000 twice as "
                                                "long; needs torch)")
    photometric_bent: BoolProperty(name="Bent Orbit", default=False,
                                   description="with Photometric Steps: two rounds, each with a new model "
                                               "(twice the time), for an orbit whose loop closed weakly (the "
                                               "summary says so; with 3000 steps it met every accuracy bar on "
                                               "such an orbit)")
    allow_partial: BoolProperty(name="Accept partial", default=False,
                                description="import the largest model even when some images stay unregistered")

    def invoke(self, context, event):
        if not self.image_dir:
            self.image_dir = context.scene.satsplat.image_dir
        return context.window_manager.invoke_props_dialog(self, width=420)

    @reports_errors
    def execute(self, context):
        from ..poses.sfm import progress_steps

        if not self.image_dir:
            raise SatSplatError("choose the folder of images first")
        opts = sfm_options(self)
        wm = context.window_manager
        wm.progress_begin(0, progress_steps(opts))  # the refinement's percent moves it too
        try:
            res = run_sfm_poses(bpy.path.abspath(self.image_dir), bpy.path.abspath(self.out_dir), opts,
                                self.focal, self.allow_partial, progress=lambda done, total: wm.progress_update(done))
        finally:
            wm.progress_end()
        import_poses(context, str(res.out), replace=True)
        text = res.report.summary().replace("\n", "; ")
        if res.unregistered:
            self.report({"WARNING"}, f"{text}; {len(res.unregistered)} images not registered "
                                     "(listed in sfm_report.json)")
        else:
            self.report({"INFO"}, text)
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(SATSPLAT_OT_import_poses.bl_idname, text="SatSplat Camera Poses (COLMAP/NeRF/3DGS)")


CLASSES = (SATSPLAT_OT_import_poses, SATSPLAT_OT_sfm_poses)


def register_extra() -> None:
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister_extra() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
