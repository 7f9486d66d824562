"""Show a 3D part map (``satsplat partmap``'s ``partmap.ply``) as a point cloud coloured by class.

One mesh of the Gaussians' means with a ``Col`` colour attribute (the most probable class's
colour, ``partmap.ply.CLASS_COLORS``; grey for "no part"), drawn as points by the same Geometry
Nodes modifier as the model preview. Optionally only the labelled Gaussians.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..partmap.ply import CLASS_COLORS, read_partmap_ply
from .ops_model import points_object
from .operators import reports_errors
from .props import ROLE
from .scene_data import remove_object

PARTMAP_OBJECT = "SatSplat Part Map"


def show_partmap(context, path: str, labelled_only: bool = False):
    means, probs = read_partmap_ply(bpy.path.abspath(path))
    best = np.argmax(probs, axis=1)
    keep = best < probs.shape[1] - 1 if labelled_only else np.ones(len(means), bool)
    xyz, cls = means[keep], best[keep]
    old = bpy.data.objects.get(PARTMAP_OBJECT)
    if old is not None:
        remove_object(old)
    rgba = np.concatenate([CLASS_COLORS[cls] / 255.0, np.ones((len(cls), 1))], axis=1)
    obj = points_object(context, PARTMAP_OBJECT, xyz, rgba, "partmap", radius=0.003)
    return obj, int(keep.sum())


class SATSPLAT_OT_import_partmap(bpy.types.Operator, ImportHelper):
    """Show a part map (partmap.ply from `satsplat partmap`) as points coloured by class"""

    bl_idname = "satsplat.import_partmap"
    bl_label = "Import Part Map"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".ply"
    filepath: StringProperty(subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.ply", options={"HIDDEN"})
    labelled_only: BoolProperty(name="Parts only", default=False,
                                description="Leave out the Gaussians labelled 'no part'")

    @reports_errors
    def execute(self, context):
        _, n = show_partmap(context, self.filepath, self.labelled_only)
        self.report({"INFO"}, f"part map: {n} points (antenna red, body green, solar panel blue, thruster yellow)")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(SATSPLAT_OT_import_partmap.bl_idname, text="SatSplat part map (.ply)")


def register_extra() -> None:
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister_extra() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)


CLASSES = (SATSPLAT_OT_import_partmap,)
