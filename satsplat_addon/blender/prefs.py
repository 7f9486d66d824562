"""Add-on preferences: the detector, the compute device, and where torch comes from.

``bl_idname`` must be the add-on's module name: ``bl_ext.<repo>.satsplat`` when installed as
an extension (the parent of this ``satsplat_addon`` package), ``satsplat_addon`` when that
package is itself enabled as an add-on (tests, development). :func:`preferences` falls back to
the defaults when the add-on was registered without Blender's add-on system (the headless
scripts), so every operator reads its settings the same way.

Torch: Blender's Python has none. The folders on sys.path that this module added (the
preference's site-packages and the add-on's own install folder) are tracked in ``_added`` so a
changed preference swaps them; a torch that was already imported stays loaded until restart.
"""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from .. import torch_env
from ..assets import DEFAULT_DETECTOR

DEVICE_ITEMS = [
    ("auto", "Auto", "CUDA when torch sees a GPU, else the CPU"),
    ("cpu", "CPU", "Render on the CPU"),
    ("cuda", "CUDA", "Render on the GPU (needs a CUDA build of torch)"),
]
assert tuple(d for d, _, _ in DEVICE_ITEMS) == torch_env.DEVICES


def addon_module() -> str:
    """The add-on's module name (see the module docstring)."""
    package = __package__.rsplit(".", 1)[0]  # ...satsplat_addon
    parent = package.rpartition(".")[0]
    return parent or package


ADDON_ID = addon_module()
_added: set[str] = set()


class Defaults:
    """The preferences' defaults, for an add-on registered outside Blender's add-on system."""

    detector_path = str(DEFAULT_DETECTOR)
    device = "auto"
    torch_site_packages = ""
    torch_cpu_only = True


def preferences(context=None):
    addon = (context or bpy.context).preferences.addons.get(ADDON_ID)
    prefs = getattr(addon, "preferences", None)
    return prefs if prefs is not None else Defaults()


def install_dir(create: bool = False) -> Path:
    """Where the *Install torch* button puts torch: the extension's user folder (or a user
    resource folder when the add-on is not an extension)."""
    if ADDON_ID.startswith("bl_ext."):
        return Path(bpy.utils.extension_path_user(ADDON_ID, path="site-packages", create=create))
    return Path(bpy.utils.user_resource("DATAFILES", path="satsplat/site-packages", create=create))


def add_torch_path(path) -> bool:
    if torch_env.add_site_packages(path):
        _added.add(str(Path(path).resolve()))
        return True
    return False


def apply_torch_paths(prefs) -> None:
    """Put the preference's site-packages and the install folder on sys.path (and nothing else we added)."""
    wanted = set()
    if prefs.torch_site_packages:
        wanted.add(str(Path(bpy.path.abspath(prefs.torch_site_packages)).resolve()))
    target = install_dir()
    if target.is_dir() and any(target.iterdir()):
        wanted.add(str(target.resolve()))
    for path in sorted(_added - wanted):
        torch_env.remove_site_packages(path)
        _added.discard(path)
    for path in sorted(wanted):
        add_torch_path(path)


def _site_packages_changed(self, context):
    apply_torch_paths(self)


def torch_status() -> tuple[bool, str]:
    origin = torch_env.torch_origin()
    return (True, f"torch: {origin}") if origin else (False, torch_env.torch_missing_message())


class SatSplatPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    detector_path: StringProperty(name="Detector (ONNX)", subtype="FILE_PATH", default=str(DEFAULT_DETECTOR),
                                  description="YOLO model exported to ONNX (default: the shipped SatSplat model)")
    device: EnumProperty(name="Device", items=DEVICE_ITEMS, default="auto", description="Where the 3DGS renderer runs")
    torch_site_packages: StringProperty(
        name="Torch site-packages", subtype="DIR_PATH", update=_site_packages_changed,
        description="site-packages folder of a Python 3.11 environment that has torch (added to Blender's sys.path; "
                    "Poses from Images takes pycolmap and scipy from there too)")
    torch_cpu_only: BoolProperty(name="CPU build", default=True,
                                 description="Install the CPU build of torch (about 200 MB instead of several GB)")

    def draw(self, context):
        layout = self.layout
        col = layout.column()
        col.prop(self, "detector_path")
        if not Path(bpy.path.abspath(self.detector_path)).is_file():
            col.label(text="Detector file not found: detection is disabled", icon="ERROR")
        col.prop(self, "device")
        box = layout.box()
        ok, text = torch_status()
        box.label(text=text, icon="CHECKMARK" if ok else "ERROR")
        box.prop(self, "torch_site_packages")
        if self.torch_site_packages:
            problem = torch_env.check_site_packages(bpy.path.abspath(self.torch_site_packages))
            if problem:
                box.label(text=problem, icon="ERROR")
        row = box.row()
        row.prop(self, "torch_cpu_only")
        row.operator("satsplat.install_torch", icon="IMPORT",
                     text=f"Install {torch_env.TORCH_REQUIREMENT.replace('==', ' ')}")
        box.label(text=f"into {install_dir()}")
        if not bpy.app.online_access:
            box.label(text="Needs online access: Preferences > System > Network > Allow Online Access", icon="INFO")


CLASSES = (SatSplatPreferences,)


def register_extra() -> None:
    apply_torch_paths(preferences())


def unregister_extra() -> None:
    for path in sorted(_added):
        torch_env.remove_site_packages(path)
    _added.clear()
