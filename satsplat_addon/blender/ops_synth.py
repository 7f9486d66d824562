"""``bpy.ops.satsplat.synth_scene``: build a synthetic scene on disk from Blender.

The operator only converts its properties to the plain options of ``synth.options`` (the
same names as ``satsplat synth scene``'s flags) and calls ``synth.scene_builder.build_scene``
with the Blender renderer; the target is built in a scene of its own that is removed again,
so the open file is left as it was. Progress goes to the window-manager progress bar.
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..errors import SatSplatError
from ..synth.capture import TRAJECTORIES
from ..synth.families import FAMILIES
from ..synth.labels import LabelRules
from ..synth.lighting import Lighting
from ..synth.options import SUN_CHOICES, scene_spec_from_options
from ..synth.scene_spec import read_scene_spec

_FAMILY_ITEMS = [("DEFAULT", "Default scene", "the project's default scene (unknown family, default seed)")] + [
    (name, name, fam.description) for name, fam in FAMILIES.items()]


def options_from_operator(op) -> dict:
    """Operator properties -> ``scene_spec_from_options`` keywords (0 / "" mean "default")."""
    other = bool(op.cad_path or op.labels_path or op.design_path)
    return dict(
        family=None if other or op.family == "DEFAULT" else op.family,
        seed=None if other or op.seed < 0 else op.seed,
        design_index=None if other or op.design_index < 0 else op.design_index,
        dataset_seed=None if other or op.design_index < 0 else op.dataset_seed,
        # a float property is float32: 0.2 comes back as 0.2000000003 (the CLI's record says 0.2)
        dataset_designs=op.dataset_designs, dataset_val_fraction=round(op.dataset_val_fraction, 6),
        cad=bpy.path.abspath(op.cad_path) if op.cad_path else None,
        labels=bpy.path.abspath(op.labels_path) if op.labels_path else None,
        design=bpy.path.abspath(op.design_path) if op.design_path else None,
        trajectory=op.trajectory, frames=op.frames, range_m=op.range_m if op.range_m > 0 else None,
        fov=op.fov, width=op.width, height=op.height, samples=op.samples if op.samples > 0 else None,
        denoise=op.denoise, threads=op.threads, sun=op.sun,
        sun_azimuth=op.sun_azimuth, sun_elevation=op.sun_elevation,
        sun_strength=op.sun_strength if op.sun_strength >= 0 else None,
        earth_albedo=op.earth_albedo if op.earth_albedo >= 0 else None, stars=op.stars, noise=op.noise,
        motion_blur=op.motion_blur, min_visible=op.min_visible, min_size=op.min_size,
        points_per_frame=op.points_per_frame, scene_seed=op.scene_seed,
        elevation_amplitude=op.elevation_amplitude, yaw_step=op.yaw_step, altitude_km=op.altitude_km)


class SATSPLAT_OT_synth_scene(bpy.types.Operator):
    """Render a synthetic satellite scene (images, COLMAP, transforms.json, YOLO + COCO labels)"""

    bl_idname = "satsplat.synth_scene"
    bl_label = "Synthetic Scene"
    bl_options = {"REGISTER"}

    out_dir: StringProperty(name="Output Folder", subtype="DIR_PATH", default="//synth_scene")
    from_scene: StringProperty(name="From scene.json", subtype="FILE_PATH", default="",
                               description="rebuild the scene a scene.json describes (the other settings are ignored)")
    family: EnumProperty(name="Family", items=_FAMILY_ITEMS, default="DEFAULT")
    seed: IntProperty(name="Seed", default=-1, min=-1, description="design seed (-1: the default seed)")
    design_index: IntProperty(name="Dataset Design", default=-1, min=-1,
                              description="design K of a detector dataset instead of the seed (-1: not one)")
    dataset_seed: IntProperty(name="Dataset Seed", default=0, min=0, description="that dataset's seed")
    dataset_designs: IntProperty(name="Dataset Designs", default=100, min=1, description="that dataset's designs")
    dataset_val_fraction: FloatProperty(name="Dataset Val Fraction", default=0.2, min=0.0, max=0.99,
                                        description="that dataset's fraction of designs in val")
    cad_path: StringProperty(name="CAD Model", subtype="FILE_PATH", default="",
                             description="a .glb/.gltf/.blend model instead of a procedural design")
    labels_path: StringProperty(name="Label Map", subtype="FILE_PATH", default="",
                                description="JSON: object name -> class or null")
    design_path: StringProperty(name="Design File", subtype="FILE_PATH", default="",
                                description="a design JSON (or a scene.json) instead of family + seed")
    trajectory: EnumProperty(name="Trajectory", items=[(t, t, t) for t in TRAJECTORIES], default="circumnavigation")
    frames: IntProperty(name="Frames", default=84, min=1)
    range_m: FloatProperty(name="Range", default=0.0, min=0.0, unit="LENGTH", description="0: from the target size")
    fov: FloatProperty(name="Field of View", default=45.0, min=1.0, max=170.0, description="horizontal, degrees")
    width: IntProperty(name="Width", default=320, min=8)
    height: IntProperty(name="Height", default=240, min=8)
    samples: IntProperty(name="Samples", default=0, min=0, description="0: the default (16, denoised)")
    denoise: BoolProperty(name="Denoise", default=True)
    threads: IntProperty(name="Threads", default=0, min=0, description="0: one per CPU core")
    sun: EnumProperty(name="Sun", items=[(s, s, s) for s in SUN_CHOICES], default="fixed")
    sun_azimuth: FloatProperty(name="Sun Azimuth", default=Lighting().sun_azimuth_deg)
    sun_elevation: FloatProperty(name="Sun Elevation", default=Lighting().sun_elevation_deg)
    sun_strength: FloatProperty(name="Sun Strength", default=-1.0, min=-1.0, description="-1: the default")
    earth_albedo: FloatProperty(name="Earth Albedo", default=-1.0, min=-1.0, description="-1: the default, 0: off")
    stars: BoolProperty(name="Stars", default=False)
    noise: FloatProperty(name="Camera Noise", default=0.0, min=0.0)
    motion_blur: FloatProperty(name="Motion Blur", default=0.0, min=0.0, max=1.0)
    min_visible: FloatProperty(name="Min Visible Fraction", default=LabelRules().min_visible_fraction, min=0.0, max=1.0)
    min_size: FloatProperty(name="Min Box Size", default=LabelRules().min_size_px, min=0.0, description="pixels")
    points_per_frame: IntProperty(name="Points per Frame", default=1500, min=0)
    scene_seed: IntProperty(name="Scene Seed", default=0, min=0)
    elevation_amplitude: FloatProperty(name="Elevation Swing", default=30.0)
    yaw_step: FloatProperty(name="Yaw Step", default=5.0)
    altitude_km: FloatProperty(name="Orbit Altitude (km)", default=500.0)

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self, width=420)

    def execute(self, context):
        from ..synth.scene_builder import build_scene
        from .synth.renderer import make_renderer

        wm = context.window_manager
        try:
            if self.from_scene:
                spec = read_scene_spec(bpy.path.abspath(self.from_scene))
            else:
                spec = scene_spec_from_options(**options_from_operator(self))
            out = bpy.path.abspath(self.out_dir)
            wm.progress_begin(0, spec.capture.frames)
            try:
                res = build_scene(spec, out, make_renderer, progress=lambda done, total: wm.progress_update(done))
            finally:
                wm.progress_end()
        except SatSplatError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"synthetic scene: {res.frames} frames in {res.out} "
                              f"({res.rendered} rendered, {res.reused} kept)")
        return {"FINISHED"}


CLASSES = (SATSPLAT_OT_synth_scene,)
