"""Run a script the way ``blender -b -P SCRIPT -- ARGS`` does, under the bpy module.

    python tests/_blender_p.py REPORT.json SCRIPT [ARGS...]

No Blender binary is on the test machines, so this emulates what one does with a ``-P`` file:

* the user's preferences are loaded first (``wm.read_userpref``; ``blender -b`` does it at start-up),
  so an extension installed and enabled in ``BLENDER_USER_RESOURCES`` is registered before the script;
* the script runs in ``__main__`` (``runpy.run_path``) with ``sys.argv`` = Blender's own arguments,
  then ``--``, then ARGS;
* neither the script's folder nor the repository is on ``sys.path``, and the editable install of
  the repository is taken off ``sys.meta_path``: what the script imports it must find by itself;
* torch cannot be imported (Blender's Python ships none) unless SATSPLAT_BLENDER_TORCH=1, which
  stands for a user who pointed the add-on preferences at a torch ``site-packages``.

Afterwards REPORT.json records the exit code, every SatSplat class the script registered and
where from, whether the repository's ``satsplat_addon`` was imported, and the modules of the
operators registered at the end. The enabled extension is then disabled (a registered operator
class makes the process hang at exit) and the process exits with the script's code.
"""

from __future__ import annotations

import json
import os
import runpy
import sys
from pathlib import Path


def _isolate(script: Path) -> None:
    repo = script.resolve().parents[1]
    blocked = {str(script.resolve().parent), str(repo), "", "."}
    sys.path[:] = [p for p in sys.path if p not in blocked and Path(p or ".").resolve() != repo]
    sys.meta_path[:] = [f for f in sys.meta_path if not getattr(f, "__module__", "").startswith("__editable__")]
    for name in [m for m in sys.modules if m == "satsplat_addon" or m.startswith("satsplat_addon.")]:
        del sys.modules[name]


def main(report: str, script: str, *args: str) -> int:
    path = Path(script)
    _isolate(path)
    if os.environ.get("SATSPLAT_BLENDER_TORCH") != "1":
        for name in ("torch", "torchvision"):
            sys.modules[name] = None  # `import torch` raises ImportError, as in Blender's own Python
    import bpy

    import addon_utils  # Blender's own module, importable once bpy is

    bpy.ops.wm.read_userpref()
    enabled_before = sorted(k for k in bpy.context.preferences.addons.keys() if k.endswith(".satsplat"))
    registered: list[str] = []
    real_register = bpy.utils.register_class

    def register_class(cls):
        if cls.__name__.upper().startswith("SATSPLAT"):
            registered.append(f"{cls.__module__}.{cls.__name__}")
        return real_register(cls)

    bpy.utils.register_class = register_class
    sys.argv = [sys.executable, "-b", "--factory-startup", "-P", str(path), "--", *args]
    code = 0
    try:
        runpy.run_path(str(path), run_name="__main__")
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    finally:
        bpy.utils.register_class = real_register
    ops = sorted({getattr(bpy.types, n).__module__ for n in dir(bpy.types) if n.startswith("SATSPLAT_OT_")})
    repo_pkg = sys.modules.get("satsplat_addon")
    Path(report).write_text(json.dumps({
        "code": code, "enabled_before": enabled_before, "registered": registered, "operators_after": ops,
        "repo_package": getattr(repo_pkg, "__file__", None) if repo_pkg else None,
        "torch_loaded": sys.modules.get("torch") is not None,
    }))
    for name in enabled_before:
        addon_utils.disable(name, default_set=False)
    sys.stdout.flush()
    sys.stderr.flush()
    return code


if __name__ == "__main__":
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    sys.exit(main(*sys.argv[1:]))
