"""The SatSplat sidebar panel (3D View > Sidebar > SatSplat): the pipeline, one box per step.

Poses -> Model -> Attention centre -> Rig -> Render -> Detect -> Ensemble -> Results. Every
button is greyed by its operator's poll; under it a greyed line says what is missing (the same
checks, :mod:`.needs`). The Model step offers *Train* when the trainer's operator is
registered (``satsplat.train_gaussians``); a trained model is used once its file exists.
"""

from __future__ import annotations

import json

import bpy

from .needs import first_missing
from .scene_data import objects_with_role


def _op_class(idname: str):
    group, name = idname.split(".")
    return getattr(bpy.types, f"{group.upper()}_OT_{name}", None)


def hint(layout, text: str, icon: str = "INFO") -> None:
    row = layout.row()
    row.enabled = False
    row.label(text=text, icon=icon)


def step_button(layout, context, idname: str, icon: str = "NONE", text: str | None = None) -> None:
    """The operator's button, and under it why it is disabled (if it is)."""
    layout.operator(idname, icon=icon, **({} if text is None else {"text": text}))
    cls = _op_class(idname)
    reason = first_missing(context, getattr(cls, "needs", ())) if cls is not None else None
    if reason:
        hint(layout, reason)


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.3f}"


def draw_metrics(layout, summary: dict) -> None:
    """Per-class AP@0.5 and the overall numbers, one column per (rig, method)."""
    rows = summary["rows"]
    if not summary.get("ground_truth"):
        hint(layout, "No ground truth in this scene: boxes only")
        for r in rows:
            layout.label(text=f"{r['label']}: {r['boxes']} boxes")
        return
    head = layout.row()
    head.label(text="AP@0.5")
    for r in rows:
        head.label(text=r["label"] if r["method"] != "real" else "Real")
    classes = [name for name, c in rows[0]["classes"].items() if c["instances"]]
    for name in classes:
        row = layout.row()
        row.label(text=name)
        for r in rows:
            row.label(text=_fmt(r["classes"][name]["ap50"]))
    for key, label in (("map50", "mAP@0.5"), ("map50_95", "mAP@.5:.95"), ("precision", "P"), ("recall", "R")):
        row = layout.row()
        row.label(text=label)
        for r in rows:
            row.label(text=_fmt(r.get(key)))
    layout.label(text=f"{summary['frames']} frames" + (f", rig {summary['rigs'][0]}" if summary["rigs"] else ""))


def draw_training(layout, props) -> None:
    """The trainer's settings (``satsplat.train_gaussians``); its output becomes the model once it exists."""
    layout.label(text="... or train one from the posed images")
    layout.prop(props, "train_scene", text="Scene")
    layout.prop(props, "train_out", text="Model")
    row = layout.row(align=True)
    row.prop(props, "train_iterations")
    row.prop(props, "train_sh_degree")
    row = layout.row(align=True)
    row.prop(props, "train_max_gaussians")
    row.prop(props, "train_device", text="")
    row = layout.row(align=True)
    row.prop(props, "train_threads")
    row.prop(props, "train_resume")
    layout.prop(props, "train_settings", text="Settings")
    layout.operator("satsplat.train_gaussians", icon="PLAY")


class SATSPLAT_PT_main(bpy.types.Panel):
    bl_label = "SatSplat"
    bl_idname = "SATSPLAT_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "SatSplat"

    def draw(self, context):
        from . import session

        layout = self.layout
        props = context.scene.satsplat
        n_real, n_rig = len(objects_with_role("real")), len(objects_with_role("rig"))

        box = layout.box()
        box.label(text="1. Poses", icon="CAMERA_DATA")
        box.prop(props, "poses_path", text="")
        row = box.row(align=True)
        row.operator("satsplat.import_poses", icon="IMPORT")
        row.operator("satsplat.sfm_poses", icon="IMAGE_DATA", text="From Images...")
        row.operator("satsplat.synth_scene", icon="SCENE_DATA", text="Synthetic...")
        if n_real:
            box.label(text=f"{n_real} real cameras" + (", ground truth" if props.has_ground_truth else ""))
        else:
            hint(box, "No cameras imported yet")

        box = layout.box()
        box.label(text="2. Model", icon="SHADING_RENDERED")
        box.prop(props, "model_path", text="")
        row = box.row(align=True)
        row.operator("satsplat.import_model", icon="IMPORT")
        row.operator("satsplat.clear_model_preview", icon="HIDE_ON", text="")
        model = session.model_file(context)
        if props.model_info and props.model_path:
            box.label(text=props.model_info)
        elif model is not None and model.is_file():
            box.label(text=f"Model: {model.name} (trained)")
        else:
            hint(box, first_missing(context, ("model",)) or "Model set")
        if _op_class("satsplat.train_gaussians") is not None:
            draw_training(box.box(), props)

        box = layout.box()
        box.label(text="3. Attention centre", icon="PIVOT_CURSOR")
        step_button(box, context, "satsplat.attention_centre")
        if props.has_attention:
            box.label(text="p = (" + ", ".join(f"{round(v, 3) + 0.0:.3f}" for v in props.attention_point) + ")")

        box = layout.box()
        box.label(text="4. Rig", icon="OUTLINER_OB_CAMERA")
        box.prop(props, "rig_method")
        row = box.row(align=True)
        row.prop(props, "rig_radius")
        row.prop(props, "rig_radius_unit", text="")
        row = box.row(align=True)
        row.prop(props, "rig_m")
        row.prop(props, "rig_seed")
        row = box.row(align=True)
        row.prop(props, "rig_frames")
        row.prop(props, "rig_live", toggle=True, icon="VIEW_CAMERA")
        row = box.row(align=True)
        row.operator("satsplat.build_rig", icon="ADD")
        row.operator("satsplat.clear_rig", icon="X", text="")
        if props.rig_status:
            box.label(text=props.rig_status, icon="ERROR")
        rec = session.rig_record()
        if n_rig and rec is not None:
            box.label(text=f"{n_rig} rig cameras around {len(rec['frames'])} frames")
        else:
            hint(box, first_missing(context, ("poses",)) or "No rig built yet")
        box.prop(props, "rig_out_dir", text="")
        box.operator("satsplat.export_rig", icon="EXPORT")

        box = layout.box()
        box.label(text="5. Render (3DGS)", icon="RENDER_STILL")
        box.prop(props, "out_dir", text="")
        step_button(box, context, "satsplat.render_rig", icon="RENDER_ANIMATION")
        step_button(box, context, "satsplat.render_view", icon="RENDER_STILL")

        box = layout.box()
        box.label(text="6. Detect (YOLO)", icon="VIEWZOOM")
        box.prop(props, "detector_path", text="")
        row = box.row(align=True)
        row.prop(props, "detect_conf")
        row.prop(props, "detect_render_conf")
        row = box.row(align=True)
        row.prop(props, "detect_iou")
        row.prop(props, "show_score")
        step_button(box, context, "satsplat.detect")

        box = layout.box()
        box.label(text="7. Ensemble", icon="MOD_BOOLEAN")
        box.row(align=True).prop(props, "methods")
        box.prop(props, "params_path", text="Parameters")
        row = box.row(align=True)
        row.prop(props, "write_report")
        row.prop(props, "report_frames", text="Frames")
        step_button(box, context, "satsplat.ensemble", icon="PLAY")

        box = layout.box()
        box.label(text="8. Results", icon="IMAGE_DATA")
        row = box.row(align=True)
        row.prop(props, "view_frame")
        row.label(text=session.view_frame_name(context) or "-")
        row = box.row(align=True)
        row.operator("satsplat.show_frame", icon="IMAGE")
        row.operator("satsplat.clear_images", icon="TRASH", text="")
        if props.results_summary:
            draw_metrics(box, json.loads(props.results_summary))
        else:
            hint(box, "Run the ensemble to see metrics")


CLASSES = (SATSPLAT_PT_main,)
