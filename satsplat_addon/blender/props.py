"""Scene properties of the SatSplat panel (``scene.satsplat``).

The rig settings carry an update callback: with *Live preview* on, changing one rebuilds the
rig's camera objects at once (``ops_rig.rig_settings_changed``), so a rig is designed by
dragging its sliders. The results of the last ensemble run are kept as a compact JSON digest
(``results_summary``); everything else lives on disk in the output folder.
"""

from __future__ import annotations

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty,
                       StringProperty)

from ..detect.detector import DEFAULT_CONF, DEFAULT_IOU, EVAL_CONF
from ..pipeline.report import REPORT_FRAMES
from ..pipeline.run import ALL_METHODS
from ..pipeline.stages import RigConfig
from ..rig.rigs import METHODS
from ..train.config import TrainConfig

# Defaults come from the core's dataclasses and constants, as the CLI's and the headless scripts' do.
_TRAIN, _RIG = TrainConfig(), RigConfig()

RIG_METHOD_ITEMS = [(m, m.replace("-", " ").title(), f"The paper's {m} rig") for m in METHODS]
DEVICE_ITEMS = [
    ("auto", "Auto", "CUDA when PyTorch sees a GPU, else the CPU"),
    ("cpu", "CPU", "Train on the CPU"),
    ("cuda", "CUDA", "Train on the GPU"),
]
RADIUS_UNIT_ITEMS = [
    ("distance", "× distance", "Fraction of the mean camera distance to the attention centre"),
    ("world", "World units", "Blender/world units"),
]
METHOD_ITEMS = [
    ("real", "Real", "The real frame's detections alone (the baseline)"),
    ("tta", "TTA", "Test-time augmentation of the real frame (no renders)"),
    ("satsplat", "SatSplatYOLO", "The paper's ensemble of the real frame with its renders"),
    ("wbf", "WBF", "Weighted boxes fusion of the real frame and its renders"),
]
assert tuple(m for m, _, _ in METHOD_ITEMS) == ALL_METHODS

REAL_COLLECTION = "SatSplat Cameras"
RIG_COLLECTION = "SatSplat Rig"
ATTENTION_EMPTY = "SatSplat Attention"
MODEL_OBJECT = "SatSplat Model"
ROLE = "satsplat_role"  # custom property on objects we create: "real", "rig", "attention", "model"
INDEX = "satsplat_index"
PARENT = "satsplat_parent"
ATTENTION64 = "satsplat_attention"  # scene custom property: the attention centre in float64
RIG_RECORD = "satsplat_rig"  # JSON on the rig collection: the settings the rig was built with


def _rig_changed(self, context):
    from .ops_rig import rig_settings_changed

    rig_settings_changed(context)


def _frame_changed(self, context):
    from .ops_results import frame_changed

    frame_changed(context)


class SatSplatSceneProps(bpy.types.PropertyGroup):
    # 1. poses
    poses_path: StringProperty(name="Poses", subtype="FILE_PATH",
                               description="Scene folder, COLMAP model folder, transforms.json or cameras.json")
    scene_dir: StringProperty(name="Scene folder", subtype="DIR_PATH",
                              description="The scene the poses belong to (images/, annotations.json, ...)")
    image_dir: StringProperty(name="Images", subtype="DIR_PATH", description="Where the real frames' images are")
    has_ground_truth: BoolProperty(name="Ground truth", default=False,
                                   description="The scene has annotations.json or labels/")
    # 2. model
    model_path: StringProperty(name="3DGS model", subtype="FILE_PATH", description="INRIA-layout 3DGS .ply")
    model_info: StringProperty(name="Model", description="What the imported model holds")
    # 2b. or train one (satsplat.train_gaussians); the other knobs come from an optional JSON settings file
    train_scene: StringProperty(name="Scene", subtype="FILE_PATH",
                                description="Scene folder (images/ + sparse/0 or transforms.json), COLMAP model "
                                            "folder or transforms.json (empty: the imported poses)")
    train_out: StringProperty(name="Model", subtype="FILE_PATH", default="//gaussians.ply",
                              description="Output 3DGS model (INRIA .ply)")
    train_iterations: IntProperty(name="Iterations", default=_TRAIN.iterations, min=1, soft_max=30000)
    train_sh_degree: IntProperty(name="SH degree", default=_TRAIN.sh_degree, min=0, max=3)
    train_max_gaussians: IntProperty(name="Max Gaussians", default=_TRAIN.max_gaussians, min=1000, soft_max=1000000)
    train_device: EnumProperty(name="Device", items=DEVICE_ITEMS, default=_TRAIN.device)
    train_threads: IntProperty(name="Threads", default=_TRAIN.threads, min=0, soft_max=64,
                               description="CPU threads for PyTorch (0: its default)")
    train_resume: BoolProperty(name="Resume", default=False,
                               description="Continue from the checkpoint beside the model")
    train_settings: StringProperty(name="Settings", subtype="FILE_PATH",
                                   description="Optional JSON file with any other training settings (TrainConfig)")
    # 3. attention centre
    attention_point: FloatVectorProperty(name="Attention centre", size=3, subtype="XYZ")
    has_attention: BoolProperty(name="Attention centre computed", default=False)
    # 4. rig
    rig_method: EnumProperty(name="Method", items=RIG_METHOD_ITEMS, default=_RIG.method, update=_rig_changed)
    rig_radius: FloatProperty(name="Radius", default=_RIG.radius, min=1e-6, soft_max=2.0, precision=4,
                              update=_rig_changed)
    rig_radius_unit: EnumProperty(name="Unit", items=RADIUS_UNIT_ITEMS, default=_RIG.radius_unit, update=_rig_changed)
    rig_m: IntProperty(name="m", description="Novel cameras per real camera", default=_RIG.m, min=1, soft_max=128,
                       update=_rig_changed)
    rig_seed: IntProperty(name="Seed", default=_RIG.seed, min=0, update=_rig_changed)
    rig_frames: IntProperty(name="Frames", default=0, min=0, update=_rig_changed,
                            description="Build the rig around this many evenly spaced real cameras (0: all)")
    rig_live: BoolProperty(name="Live preview", default=True,
                           description="Rebuild the rig's cameras whenever a rig setting changes")
    rig_out_dir: StringProperty(name="Rig folder", subtype="DIR_PATH", default="//satsplat_rig/")
    rig_status: StringProperty(name="Rig status", description="Why the last live rebuild failed (empty: it did not)")
    # 5.-8. render, detect, ensemble, metrics
    out_dir: StringProperty(name="Output folder", subtype="DIR_PATH", default="//satsplat_out/",
                            description="Renders, detections and results, in the layout of `satsplat run`")
    detector_path: StringProperty(name="Detector", subtype="FILE_PATH",
                                  description="ONNX detector for this scene (empty: the add-on preferences')")
    detect_conf: FloatProperty(name="Real conf.", default=EVAL_CONF, min=0.0, max=1.0, precision=3,
                               description=f"Confidence threshold on the real frames ({EVAL_CONF}, as for evaluation)")
    detect_render_conf: FloatProperty(name="Render conf.", default=DEFAULT_CONF, min=0.0, max=1.0,
                                      description="Confidence threshold on the renders, the ensemble's evidence")
    show_score: FloatProperty(name="Draw above", default=0.25, min=0.0, max=1.0,
                              description="Images and the report draw the boxes scoring at least this")
    detect_iou: FloatProperty(name="IoU", default=DEFAULT_IOU, min=0.0, max=1.0, description="Detector NMS IoU threshold")
    methods: EnumProperty(name="Methods", items=METHOD_ITEMS, options={"ENUM_FLAG"}, default=set(ALL_METHODS),
                          description="Ensemble methods to run and compare")
    params_path: StringProperty(name="Parameters", subtype="FILE_PATH",
                                description="Optional JSON of ensemble parameters (e.g. tuned by `satsplat experiment`)")
    write_report: BoolProperty(name="Report", default=True,
                               description="Also write the run report (markdown + pictures) to <output>/report")
    report_frames: IntProperty(name="Report frames", default=REPORT_FRAMES, min=0, description="Frames drawn in the report")
    view_frame: IntProperty(name="Frame", default=0, min=0, update=_frame_changed,
                            description="The real frame whose renders and boxes are shown as images")
    results_summary: StringProperty(name="Results", description="JSON digest of the last ensemble run")


CLASSES = (SatSplatSceneProps,)


def register_extra() -> None:
    bpy.types.Scene.satsplat = PointerProperty(type=SatSplatSceneProps)


def unregister_extra() -> None:
    if hasattr(bpy.types.Scene, "satsplat"):
        del bpy.types.Scene.satsplat
