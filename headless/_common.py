"""Shared plumbing of the headless scripts.

They run the add-on's operators (``bpy.ops.satsplat.*``) in two ways:

* ``python headless/<step>.py ARGS``           -- under the ``bpy`` module (pip install 'satsplat[blender]')
* ``blender -b -P headless/<step>.py -- ARGS``  -- under a Blender binary (arguments after ``--``)

Blender runs a ``-P`` file in ``__main__`` without putting its folder on ``sys.path``: each
script puts its own folder there before ``import _common``, and nothing else relies on it.

Which copy of the add-on runs (:func:`select_addon`): when the SatSplat extension is installed
and enabled (``blender -b`` loads the user's preferences, so it is registered before the script
runs), the script drives that copy and registers nothing; otherwise it imports the repository's
``satsplat_addon`` (the folder above this one) and registers it for the duration. Never both.

Exit codes: 0 success, 2 a SatSplat error (message on stderr, no traceback), 1 anything else.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from pathlib import Path
from types import ModuleType

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # before torch loads OpenMP (see satsplat_addon.cli)
REPO = Path(__file__).resolve().parents[1]
EXTENSION_ID = "satsplat"  # blender_manifest.toml's id: the extension imports as bl_ext.<repo>.satsplat

_addon: ModuleType | None = None  # the satsplat_addon package in use
_installed = False  # True: it belongs to the enabled extension (already registered)


def script_args(argv: list[str] | None = None) -> list[str]:
    """Blender passes its own arguments first: ours are the ones after ``--`` when it is there."""
    argv = sys.argv if argv is None else argv
    return argv[argv.index("--") + 1:] if "--" in argv else argv[1:]


def enabled_extension() -> str | None:
    """The module name of the enabled SatSplat extension (``bl_ext.<repo>.satsplat``), or None."""
    import bpy

    for name in bpy.context.preferences.addons.keys():
        if name.startswith("bl_ext.") and name.rsplit(".", 1)[-1] == EXTENSION_ID:
            return name
    return None


def select_addon() -> tuple[ModuleType, bool]:
    """The ``satsplat_addon`` package to drive and whether it is the installed extension's."""
    global _addon, _installed
    if _addon is None:
        name = enabled_extension()
        if name is not None:
            _addon, _installed = importlib.import_module(f"{name}.satsplat_addon"), True
        else:
            if str(REPO) not in sys.path:
                sys.path.insert(0, str(REPO))
            _addon, _installed = importlib.import_module("satsplat_addon"), False
    return _addon, _installed


def core(module: str) -> ModuleType:
    """A module of the package in use, e.g. ``core("cli.run")``."""
    return importlib.import_module(f"{select_addon()[0].__name__}.{module}")


def error_type() -> type[Exception]:
    return core("errors").SatSplatError


@contextlib.contextmanager
def addon_registered():
    """The add-on's operators for the duration: the enabled extension's as they are, or the
    repository's, registered here and unregistered afterwards (a registered class hangs exit)."""
    addon, installed = select_addon()
    if installed:
        print(f"satsplat: using the installed extension {addon.__name__.rsplit('.', 1)[0]} "
              f"({getattr(addon, '__version__', '?')})")
        yield
        return
    addon.register()
    try:
        yield
    finally:
        addon.unregister()


def empty_scene() -> None:
    """An empty scene, keeping the preferences (read_factory_settings would disable the extension)."""
    import bpy

    bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)


def call(op, **kwargs) -> None:
    """Run an operator; its ERROR report or a CANCELLED result raises SatSplatError.

    In background mode bpy.ops turns an operator's ERROR report into RuntimeError("Error: ...").
    """
    try:
        result = op(**kwargs)
    except RuntimeError as e:  # a failed poll reads "Operator bpy.ops.x.y.poll() <its message>"
        text = str(e).strip().removeprefix("Error: ").strip()
        text = text.replace(f"Operator bpy.ops.{op.idname_py()}.poll() ", f"{op.idname_py()}: ")
        raise error_type()(text) from None
    if "FINISHED" not in result:
        raise error_type()(f"{op.idname_py()} did not finish ({', '.join(sorted(result))}); see the report above")


def save_blend(path: str | None) -> None:
    if path:
        import bpy

        Path(path).parent.mkdir(parents=True, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(Path(path).resolve()))


def main(build_parser, body) -> None:
    """Parse the script's arguments, run ``body(args)`` with the add-on registered, exit with its code."""
    try:
        import bpy  # noqa: F401
    except ModuleNotFoundError:
        print("satsplat: error: this script needs Blender: run it as `blender -b -P SCRIPT -- ARGS`, or under "
              "Python 3.11 with the bpy module (pip install 'satsplat[blender]')", file=sys.stderr)
        sys.exit(2)
    select_addon()
    parser: argparse.ArgumentParser = build_parser()
    args = parser.parse_args(script_args())
    try:
        with addon_registered():
            body(args)
    except error_type() as e:
        print(f"satsplat: error: {e}", file=sys.stderr)
        sys.exit(2)
    sys.exit(0)


def add_scene_arguments(p) -> None:
    """The arguments of ``satsplat run`` (same names, same defaults) plus --out, --open and --blend."""
    core("cli.run").add_run_arguments(p, scene_default="")
    p.add_argument("--out", help="output folder (renders, detections, results), as `satsplat run --out`")
    p.add_argument("--open", help="start from this .blend (poses, model and rig as saved) instead of --scene")
    p.add_argument("--blend", help="save the scene as this .blend at the end")


def prepare_scene(args, rig: bool = True) -> None:
    """Through the operators: poses, model, attention centre and rig from ``args`` (or a saved
    .blend with --open), then the output folder and detector settings on the scene."""
    import bpy

    if len(args.rig) > 1 or len(args.radius) > 1:
        raise error_type()("a Blender scene holds one rig: give one --rig and one --radius")
    if args.open:
        bpy.ops.wm.open_mainfile(filepath=str(Path(args.open).resolve()))
    else:
        if not args.scene:
            raise error_type()("give --scene (or --open a .blend)")
        empty_scene()
        call(bpy.ops.satsplat.import_poses, filepath=str(Path(args.scene).resolve()))
    props = bpy.context.scene.satsplat
    if args.model:
        call(bpy.ops.satsplat.import_model, filepath=str(Path(args.model).resolve()), preview=False)
    if args.out:
        props.out_dir = str(Path(args.out).resolve())
    props.detector_path = str(Path(args.detector).resolve())
    props.detect_conf, props.detect_render_conf, props.detect_iou = args.conf, args.render_conf, args.iou
    props.methods = set(args.methods)
    props.params_path = str(Path(args.params).resolve()) if args.params else ""
    props.report_frames = args.report_frames
    if args.open or not rig:
        return
    props.rig_live = False  # set every setting, then build once
    props.rig_method, props.rig_radius, props.rig_m, props.rig_seed = args.rig[0], args.radius[0], args.m, args.seed
    props.rig_frames = args.frames or 0
    call(bpy.ops.satsplat.attention_centre)
    call(bpy.ops.satsplat.build_rig)


def print_summary() -> None:
    """The panel's metrics (or box counts) of the last ensemble run, as a table."""
    import json

    import bpy

    text = bpy.context.scene.satsplat.results_summary
    if not text:
        return
    summary = json.loads(text)
    print(f"{'rig':<40} {'method':<14} {'boxes':>6} {'P':>7} {'R':>7} {'mAP50':>7} {'mAP50-95':>8}")
    for r in summary["rows"]:
        nums = [r.get(k) for k in ("precision", "recall", "map50", "map50_95")]
        cells = " ".join("      -" if v is None else f"{v:7.3f}" for v in nums)
        print(f"{r['rig']:<40} {r['method']:<14} {r['boxes']:>6} {cells}")
