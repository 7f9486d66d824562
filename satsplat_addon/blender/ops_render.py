"""Render cameras through the embedded 3DGS renderer into files and Blender images.

``satsplat.render_rig`` renders every rig camera into ``<output>/rigs/<rig key>/renders`` (and
writes the rig beside them, as ``satsplat run`` does); ``satsplat.render_view`` renders the
selected cameras (a rig camera into its rig's folder, any other into ``<output>/views/renders``).
In the UI both are modal, one camera per timer tick, with the progress bar and Esc; in
background mode they block. Images already up to date are kept (the renderer's cache). Blender
images are made for what the panel's frame shows: that frame's renders (rig) or every
selected camera (view).

Without torch (a plain extension install) the model is read as numpy arrays and rendered on the
compiled CPU rasterizer (numba, shipped as a wheel): the same files as with torch. torch is
needed only for a CUDA device (and for training).
"""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import StringProperty

from ..errors import SatSplatError
from ..io.images import read_image
from ..pipeline.stages import rig_record
from ..pipeline.stepwise import render_dir, render_steps, rig_dir
from ..rig import write_rig
from . import session
from .images import show_image, show_in_image_editor
from .jobs import Job, JobOperator
from .needs import Needs, cameras_to_render
from .scene_data import objects_with_role


def _load_model(context, device_name: str):
    """(model, its file digest, the device to render on): a torch model on the preferences'
    device when torch is available, else numpy arrays for the compiled CPU rasterizer."""
    from ..io.cache import file_digest
    from ..torch_env import torch_available

    path = session.model_file(context)
    if path is None or not path.is_file():
        raise SatSplatError("no 3DGS model: import one first", path)
    if torch_available():
        from ..gaussians.ply import read_ply

        return read_ply(path), file_digest(path), session.device(context, device_name)
    wanted = device_name or session.preferences(context).device
    if wanted not in ("", "auto", "cpu"):
        raise SatSplatError(f"rendering on {wanted!r} needs torch: set its site-packages in the add-on "
                            "preferences or install it (without torch the CPU renders)")
    from ..gaussians.ply import read_ply_arrays

    return read_ply_arrays(path), file_digest(path), None


class RenderJobOperator(JobOperator):
    """Subclasses define ``plan(context) -> (core cameras, their output folders, names of the
    cameras to show as Blender images)``."""

    device: StringProperty(name="Device", default="", options={"HIDDEN"},
                           description="auto, cpu or cuda (empty: the add-on preferences')")

    def start(self, context) -> Job:
        cams, folders, self._show = self.plan(context)
        model, model_id, device = _load_model(context, self.device)
        steps = render_steps(model, cams, folders, model_id, device)
        self._rendered = 0
        return Job(((i + 1, (cam, png, fresh)) for i, (cam, (png, fresh)) in enumerate(zip(cams, steps))),
                   len(cams), "render")

    def step_done(self, context, item) -> None:
        cam, png, fresh = item
        self._rendered += int(fresh)
        if cam.name in self._show:
            rgb, alpha = read_image(png, with_alpha=True)
            img = show_image(f"{Path(cam.name).stem} [render]", rgb, alpha, "render", png)
            show_in_image_editor(context, img)

    def finish(self, context, job: Job) -> set:
        kept = job.done - self._rendered
        folders = sorted({str(p.parent) for _, p, _ in job.items})
        self.report({"INFO"}, f"{job.done} renders ({self._rendered} rendered, {kept} up to date) in "
                              f"{', '.join(folders)}")
        return {"FINISHED"}


class SATSPLAT_OT_render_rig(Needs, RenderJobOperator, bpy.types.Operator):
    """Render every rig camera with the 3DGS model (Esc cancels; finished renders are kept)"""

    bl_idname = "satsplat.render_rig"
    bl_label = "Render Rig"
    bl_options = {"REGISTER"}
    needs = ("poses", "rig", "model", "renderer", "output")

    def plan(self, context):
        st = session.rig_state(context)
        out = session.output_dir(context)
        scene = session.scene_data(context)
        frames = session.frames_named(scene, st.frames)
        write_rig(rig_dir(out, st.cfg.key) / "rig", st.rig, [scene.cameras[i] for i in frames],
                  extra=rig_record(scene, frames, st.cfg))
        shown = session.view_frame_name(context)
        pos = st.frames.index(shown) if shown in st.frames else 0
        show = {c.name for c in st.rig.children(pos)}
        folder = render_dir(out, st.cfg.key)
        return list(st.rig.cameras), [folder] * len(st.rig.cameras), show


class SATSPLAT_OT_render_view(Needs, RenderJobOperator, bpy.types.Operator):
    """Render the selected cameras (or the scene camera) with the 3DGS model into Blender images"""

    bl_idname = "satsplat.render_view"
    bl_label = "Render Selected Cameras"
    bl_options = {"REGISTER"}
    needs = ("camera", "model", "renderer", "output")

    camera: StringProperty(name="Camera", default="", description="This camera object (empty: the selected ones)")

    def plan(self, context):
        from .camera_sync import camera_from_object

        if self.camera:
            obj = bpy.data.objects.get(self.camera)
            if obj is None or obj.type != "CAMERA":
                raise SatSplatError(f"no camera object named {self.camera!r}")
            objs = [obj]
        else:
            objs = cameras_to_render(context)
        out = session.output_dir(context)
        rig_key = session.rig_state(context).cfg.key if objects_with_role("rig") and session.rig_record() else None
        cams, folders = [], []
        for obj in objs:
            cams.append(camera_from_object(obj, context.scene, name=obj.get("satsplat_image", obj.name)))
            is_rig = obj.get("satsplat_role") == "rig" and rig_key is not None
            folders.append(render_dir(out, rig_key if is_rig else None))
        return cams, folders, {c.name for c in cams}


CLASSES = (SATSPLAT_OT_render_rig, SATSPLAT_OT_render_view)
