"""Import a 3DGS model (.ply): remember its path, optionally show it as coloured points.

The preview is a mesh of the most opaque Gaussians' centres with a ``Col`` colour attribute
(sRGB, from the SH base colour) and a Geometry Nodes *Mesh to Points* modifier, so it shows in
object mode and in renders; the renderer, not this preview, is what the rig's renders use.
Neither step needs torch (:mod:`satsplat_addon.splat_points`).
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..splat_points import model_summary, preview_points
from .operators import reports_errors
from .props import MODEL_OBJECT, ROLE
from .scene_data import remove_object

NODE_GROUP = "SatSplat Points"
MATERIAL = "SatSplat Points"
COLOUR_ATTRIBUTE = "Col"


def _points_node_group():
    ng = bpy.data.node_groups.get(NODE_GROUP)
    if ng is not None:
        return ng
    ng = bpy.data.node_groups.new(NODE_GROUP, "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Radius", in_out="INPUT", socket_type="NodeSocketFloat")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gin, gout = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    to_points, material = ng.nodes.new("GeometryNodeMeshToPoints"), ng.nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = _points_material()
    ng.links.new(gin.outputs["Geometry"], to_points.inputs["Mesh"])
    ng.links.new(gin.outputs["Radius"], to_points.inputs["Radius"])
    ng.links.new(to_points.outputs["Points"], material.inputs["Geometry"])
    ng.links.new(material.outputs["Geometry"], gout.inputs["Geometry"])
    return ng


def _points_material():
    mat = bpy.data.materials.get(MATERIAL)
    if mat is None:
        mat = bpy.data.materials.new(MATERIAL)
        nt = mat.node_tree
        attr = nt.nodes.new("ShaderNodeAttribute")
        attr.attribute_name = COLOUR_ATTRIBUTE
        bsdf = next(n for n in nt.nodes if n.type == "BSDF_PRINCIPLED")
        nt.links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def remove_preview() -> None:
    obj = bpy.data.objects.get(MODEL_OBJECT)
    if obj is not None:
        remove_object(obj)


def points_object(context, name: str, xyz: np.ndarray, rgba: np.ndarray, role: str, radius: float = 0.002):
    """A point-cloud object: a mesh of ``xyz`` with a ``Col`` attribute (sRGB ``rgba`` in 0-1) drawn
    as points of ``radius`` x the cloud's extent by the *Mesh to Points* modifier."""
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(xyz))
    mesh.vertices.foreach_set("co", np.asarray(xyz, dtype=np.float32).reshape(-1))
    colours = mesh.color_attributes.new(COLOUR_ATTRIBUTE, "BYTE_COLOR", "POINT")
    colours.data.foreach_set("color_srgb", np.asarray(rgba, dtype=np.float32).reshape(-1))
    mesh.color_attributes.active_color = colours
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj[ROLE] = role
    context.scene.collection.objects.link(obj)
    extent = float(np.linalg.norm(xyz.max(axis=0) - xyz.min(axis=0))) if len(xyz) > 1 else 1.0
    mod = obj.modifiers.new("SatSplat Points", "NODES")
    mod.node_group = _points_node_group()
    mod[mod.node_group.interface.items_tree["Radius"].identifier] = max(extent, 1e-6) * radius
    return obj


def show_preview(context, path, limit: int):
    """Replace the preview object by the ``limit`` most opaque Gaussians of ``path``."""
    xyz, rgba = preview_points(path, limit)
    remove_preview()
    return points_object(context, MODEL_OBJECT, xyz, rgba, "model")


def import_model(context, path: str, preview: bool = True, limit: int = 20000):
    summary = model_summary(bpy.path.abspath(path))
    props = context.scene.satsplat
    props.model_path = str(summary.path)
    props.model_info = summary.describe()
    if preview:
        show_preview(context, summary.path, limit)
    else:
        remove_preview()
    return summary


class SATSPLAT_OT_import_model(bpy.types.Operator, ImportHelper):
    """Use a trained 3DGS model (INRIA .ply) for the renders; optionally show it as coloured points"""

    bl_idname = "satsplat.import_model"
    bl_label = "Import 3DGS Model"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".ply"
    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.ply", options={"HIDDEN"})
    preview: BoolProperty(name="Show as points", default=True,
                          description="Add a point-cloud object of the model's most opaque Gaussians")
    preview_points: IntProperty(name="Points", default=20000, min=1, soft_max=200000,
                                description="At most this many points in the preview")

    @reports_errors
    def execute(self, context):
        summary = import_model(context, self.filepath, self.preview, self.preview_points)
        self.report({"INFO"}, f"3DGS model {summary.path.name}: {summary.describe()}")
        return {"FINISHED"}


class SATSPLAT_OT_clear_model_preview(bpy.types.Operator):
    """Remove the model's point-cloud preview (the model stays selected for rendering)"""

    bl_idname = "satsplat.clear_model_preview"
    bl_label = "Hide Model Points"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if bpy.data.objects.get(MODEL_OBJECT) is None:
            cls.poll_message_set("No model preview in the scene")
            return False
        return True

    def execute(self, context):
        remove_preview()
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(SATSPLAT_OT_import_model.bl_idname, text="SatSplat 3DGS model (.ply)")


CLASSES = (SATSPLAT_OT_import_model, SATSPLAT_OT_clear_model_preview)


def register_extra() -> None:
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister_extra() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
