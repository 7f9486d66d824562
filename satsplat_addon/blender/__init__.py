"""The Blender layer: the only sub-package that imports ``bpy``.

It converts between Blender objects and the core's plain data and calls the core functions.
Each module listed in ``MODULES`` exposes ``CLASSES`` (registered in order, unregistered in
reverse) and optionally ``register_extra()`` / ``unregister_extra()`` for properties and menus.
"""

from __future__ import annotations

import importlib

MODULES: tuple[str, ...] = (
    "props",
    "prefs",
    "ops_poses",
    "ops_model",
    "ops_partmap",
    "ops_rig",
    "ops_render",
    "ops_results",
    "ops_torch",
    "ops_synth",
    "ops_train",
    "panel",
)

_registered: list = []


def _modules():
    return [importlib.import_module(f".{name}", __name__) for name in MODULES]


def register() -> None:
    import bpy

    if _registered:  # already registered (e.g. add-on reloaded without unregister)
        unregister()
    mods = _modules()
    for mod in mods:
        for cls in getattr(mod, "CLASSES", ()):
            bpy.utils.register_class(cls)
            _registered.append(cls)
        if hasattr(mod, "register_extra"):
            mod.register_extra()


def unregister() -> None:
    import bpy

    for mod in reversed(_modules()):
        if hasattr(mod, "unregister_extra"):
            mod.unregister_extra()
    while _registered:
        cls = _registered.pop()
        if getattr(cls, "is_registered", True):
            bpy.utils.unregister_class(cls)
