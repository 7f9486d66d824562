"""What each step needs, and what to tell the user when it is missing.

Each check returns None when its input is there, else one sentence saying what to do. Operator
polls (through :class:`Needs`) and the panel's greyed hints use the same checks, so a disabled
button and its explanation cannot disagree. Checks are cheap (object scans and a few file
stats): polls run on every redraw.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from .. import torch_env
from .scene_data import objects_with_role


def _props(context):
    return context.scene.satsplat


def poses(context) -> str | None:
    return None if objects_with_role("real") else "Import camera poses first"


def model(context) -> str | None:
    from .session import model_file

    path = model_file(context)
    if path is None:
        return "Import a 3DGS model (.ply) first" + (" or train one" if _can_train() else "")
    return None if path.is_file() else f"3DGS model not found: {path}"


def torch(context) -> str | None:
    return None if torch_env.torch_available() else torch_env.torch_missing_message()


def renderer(context) -> str | None:
    """Rendering needs torch or the compiled rasterizer (numba, whose wheel the extension ships)."""
    from ..render.backends import numba_installed

    if torch_env.torch_available() or numba_installed():
        return None
    return ("No 3DGS renderer: numba (shipped with the extension) is missing and torch is not available; "
            "reinstall the extension, or set torch's site-packages in the add-on preferences")


def rig(context) -> str | None:
    return None if objects_with_role("rig") else "Build a rig first"


def camera(context) -> str | None:
    return None if cameras_to_render(context) else "Select a camera (or set the scene camera)"


def output(context) -> str | None:
    from .session import output_problem

    return output_problem(context)


def detector(context) -> str | None:
    from .session import detector_file

    path = detector_file(context)
    if not path.is_file():
        return f"Detector not found ({path.name}): set it here or in the add-on preferences"
    try:
        import importlib.util

        if importlib.util.find_spec("onnxruntime") is None:
            return "onnxruntime is missing (the extension's wheels provide it)"
    except (ImportError, ValueError):
        return "onnxruntime is missing (the extension's wheels provide it)"
    return None


def images(context) -> str | None:
    from .session import abspath

    props = _props(context)
    reals = objects_with_role("real")
    if not reals:
        return "Import camera poses first"
    folder = abspath(props.image_dir) if props.image_dir else None
    first = reals[0].get("satsplat_image", reals[0].name)
    if folder is None or not (folder / first).is_file():
        return f"The real frames' images are missing (expected {first} in {folder or 'an images folder'})"
    return None


def _results_dir(context) -> Path | None:
    from .session import output_dir, output_problem

    return None if output_problem(context) else output_dir(context)


def detections(context) -> str | None:
    out = _results_dir(context)
    if out is None or not (out / "real" / "detections").is_dir():
        return "Run the detector first"
    props = _props(context)
    if props.methods & {"satsplat", "wbf"}:
        from ..pipeline.stepwise import rig_dir
        from .session import rig_record

        rec = rig_record()
        if rec is None or not objects_with_role("rig"):
            return "SatSplatYOLO and WBF need a rig: build one (or choose Real/TTA only)"
        from ..pipeline import RigConfig

        key = RigConfig(rec["method"], rec["radius"], rec["m"], rec["seed"], rec["radius_unit"]).key
        if not (rig_dir(out, key) / "detections" / "detections").is_dir():
            return "Render the rig and run the detector on the renders first"
    return None


def tta(context) -> str | None:
    """TTA re-runs the detector on the real frames."""
    return detector(context) if "tta" in _props(context).methods else None


def methods(context) -> str | None:
    return None if _props(context).methods else "Choose at least one ensemble method"


def _can_train() -> bool:
    return hasattr(bpy.types, "SATSPLAT_OT_train_gaussians")


def cameras_to_render(context) -> list:
    """The selected camera objects, else the active object if it is a camera, else the scene camera."""
    picked = [o for o in getattr(context, "selected_objects", []) or [] if o.type == "CAMERA"]
    if picked:
        return picked
    active = getattr(context, "active_object", None)
    if active is not None and active.type == "CAMERA":
        return [active]
    return [context.scene.camera] if context.scene.camera is not None else []


CHECKS = {"poses": poses, "model": model, "torch": torch, "renderer": renderer, "rig": rig, "camera": camera, "output": output,
          "detector": detector, "images": images, "detections": detections, "methods": methods, "tta": tta}


def first_missing(context, needs) -> str | None:
    for name in needs:
        reason = CHECKS[name](context)
        if reason:
            return reason
    return None


class Needs:
    """Operator mix-in: ``needs = ("poses", "model", ...)``; enabled only when all are there,
    else the poll message says what is missing first."""

    needs: tuple[str, ...] = ()

    @classmethod
    def poll(cls, context):
        if getattr(cls, "running", False):
            cls.poll_message_set("Running (Esc cancels it)")
            return False
        reason = first_missing(context, cls.needs)
        if reason:
            cls.poll_message_set(reason)
            return False
        return True
