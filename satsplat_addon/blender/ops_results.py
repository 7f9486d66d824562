"""Detect, ensemble, evaluate; show one frame's results as Blender images.

``satsplat.detect`` runs the detector (ONNX Runtime, no torch) on the run's real frames and on
every rig render that exists (each with its own confidence threshold, as ``satsplat run``), into the output folder (``real/``, ``rigs/<key>/detections``);
modal in the UI (one batch per tick, Esc), blocking in background mode.
``satsplat.ensemble`` applies the chosen methods to those detections, evaluates them against
the scene's ground truth when it has any, writes ``results.json`` (and the report) as
``satsplat run`` does, and keeps a digest for the panel's metrics.
``satsplat.show_frame`` (also run when the panel's *Frame* changes) makes the images of one
frame: '<frame> [detections]', '<frame> [SatSplatYOLO]', '<render> [render]', ...
"""

from __future__ import annotations

import json

import bpy

from ..errors import SatSplatError
from ..pipeline.stepwise import detect_steps, ensemble_step, frame_images, rig_dir, rig_render_files, summary
from . import session
from .camera_sync import use_camera
from .images import remove_images, satsplat_images, show_image, show_in_image_editor
from .jobs import Job, JobOperator
from .needs import Needs
from .operators import reports_errors
from .scene_data import objects_with_role

BATCH = 8


def show_frame_images(context) -> int:
    """Blender images of the panel's frame (what exists on disk); returns how many."""
    name = session.view_frame_name(context)
    if name is None:
        return 0
    scene = session.scene_data(context)
    out = session.output_dir(context)
    frame = session.frames_named(scene, [name])[0]
    rig = key = pos = None
    if objects_with_role("rig") and session.rig_record() is not None:
        st = session.rig_state(context)
        if name in st.frames:
            rig, key, pos = st.rig, st.cfg.key, st.frames.index(name)
    shown = [show_image(fi.name, fi.rgb, fi.alpha, fi.kind, fi.source)
             for fi in frame_images(scene, out, frame, rig, key, pos,
                                    min_score=session.typed_decimal(context.scene.satsplat.show_score))]
    ensembled = [img for img in shown if img.get("satsplat_kind") == "ensemble"]
    if shown:
        show_in_image_editor(context, (ensembled or shown)[0])
    return len(shown)


def frame_changed(context) -> None:
    """Update callback of the panel's *Frame*: look through that real camera, show its images."""
    name = session.view_frame_name(context)
    for obj in objects_with_role("real"):
        if obj.get("satsplat_image", obj.name) == name:
            use_camera(context.scene, obj)
            break
    if session.output_problem(context) is None:
        try:
            show_frame_images(context)
        except SatSplatError as e:  # an update callback cannot report
            print(f"SatSplat: {e}")


class SATSPLAT_OT_detect(Needs, JobOperator, bpy.types.Operator):
    """Detect satellite parts on the real frames and on every rig render (Esc cancels; done work is kept)"""

    bl_idname = "satsplat.detect"
    bl_label = "Detect"
    bl_options = {"REGISTER"}
    needs = ("poses", "images", "detector", "output")

    def start(self, context) -> Job:
        scene = session.scene_data(context)
        out = session.output_dir(context)
        detector = session.make_detector(context)
        render_detector = session.make_detector(context, on_renders=True)
        frames = session.frames_named(scene, session.run_frame_names(context))
        real = [scene.image_path(scene.cameras[i]) for i in frames]
        renders, self._missing = [], 0
        if objects_with_role("rig") and session.rig_record() is not None:
            st = session.rig_state(context)
            files = rig_render_files(out, st.cfg.key, st.rig)
            renders = [p for p in files if p.exists()]
            self._missing = len(files) - len(renders)
            rig_out = rig_dir(out, st.cfg.key) / "detections"
        self._counts = (len(real), len(renders))

        def steps():
            for n in detect_steps(detector, real, out / "real", draw=True, batch=BATCH):
                yield n, None
            if renders:
                for n in detect_steps(render_detector, renders, rig_out, draw=False, batch=BATCH):
                    yield len(real) + n, None

        return Job(steps(), len(real) + len(renders), "detect")

    def finish(self, context, job: Job) -> set:
        n_real, n_renders = self._counts
        shown = show_frame_images(context)
        msg = f"detections of {n_real} real frames and {n_renders} renders; {shown} images"
        if self._missing:
            msg += f"; {self._missing} rig renders do not exist yet (render the rig, then detect again)"
        self.report({"WARNING"} if self._missing else {"INFO"}, msg)
        return {"FINISHED"}


class SATSPLAT_OT_ensemble(Needs, bpy.types.Operator):
    """Ensemble the real frames' detections with their renders', evaluate against the ground truth"""

    bl_idname = "satsplat.ensemble"
    bl_label = "Ensemble + Evaluate"
    bl_options = {"REGISTER"}
    needs = ("poses", "images", "output", "methods", "detections", "tta")

    @reports_errors
    def execute(self, context):
        props = context.scene.satsplat
        scene = session.scene_data(context)
        out = session.output_dir(context)
        frames = session.frames_named(scene, session.run_frame_names(context))
        st = session.rig_state(context) if objects_with_role("rig") and session.rig_record() else None
        settings = session.run_settings(context, st.cfg if st else None)
        detector = session.make_detector(context) if "tta" in settings.methods else None
        wm = context.window_manager
        wm.progress_begin(0, len(frames))
        try:
            run = ensemble_step(scene, frames, out, settings, detector, st.rig if st else None, st.cfg if st else None,
                                progress=lambda done, total: wm.progress_update(done))
        finally:
            wm.progress_end()
        if props.write_report:
            from ..pipeline.report import write_report

            write_report(run, out / "report", props.report_frames, min_score=session.typed_decimal(props.show_score))
        props.results_summary = json.dumps(summary(run))
        shown = show_frame_images(context)
        best = next((r for r in summary(run)["rows"] if r["method"] == "satsplat" and "map50" in r), None)
        tail = f"; SatSplatYOLO mAP@0.5 {best['map50']:.3f}" if best and best["map50"] is not None else ""
        self.report({"INFO"}, f"{len(run.results)} results for {len(frames)} frames -> {out / 'results.json'}; "
                              f"{shown} images{tail}")
        return {"FINISHED"}


class SATSPLAT_OT_show_frame(Needs, bpy.types.Operator):
    """Show the panel's frame: its render(s) and every result with its boxes, as Blender images"""

    bl_idname = "satsplat.show_frame"
    bl_label = "Show Frame"
    bl_options = {"REGISTER"}
    needs = ("poses", "output")

    @reports_errors
    def execute(self, context):
        n = show_frame_images(context)
        self.report({"INFO"}, f"{n} images of {session.view_frame_name(context)}")
        return {"FINISHED"}


class SATSPLAT_OT_clear_images(bpy.types.Operator):
    """Remove every image SatSplat made (the files on disk stay)"""

    bl_idname = "satsplat.clear_images"
    bl_label = "Remove SatSplat Images"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not satsplat_images():
            cls.poll_message_set("No SatSplat images to remove")
            return False
        return True

    def execute(self, context):
        self.report({"INFO"}, f"removed {remove_images()} images")
        return {"FINISHED"}


CLASSES = (SATSPLAT_OT_detect, SATSPLAT_OT_ensemble, SATSPLAT_OT_show_frame, SATSPLAT_OT_clear_images)
