"""Build the extension zip with Blender's own blender_ext.py (from the bpy wheel), install it
through Blender's extension system, and run scripts as ``blender -b -P`` does.

CI has no wheels/ folder (the wheels are fetched by tools/fetch_wheels.py, never committed), so
:func:`extension_copy` copies the extension root and drops from its manifest the wheels that
are not there; everything else -- validation, the build's exclusion patterns -- is the real thing.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from conftest import REPO

_IGNORE = shutil.ignore_patterns(".git", ".venv*", "wheels", "__pycache__", ".pytest_cache", "out", "runs", "dist",
                                 "build", "*.egg-info")


def blender_ext() -> Path:
    import bpy

    return Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"


def extension_copy(dest: Path, with_wheels: bool = True) -> tuple[Path, list[str]]:
    """A copy of the extension root in ``dest``; returns it and the manifest wheels left out."""
    shutil.copytree(REPO, dest, ignore=_IGNORE)
    manifest = (dest / "blender_manifest.toml").read_text()
    dropped = []
    for rel in re.findall(r'"(\./wheels/[^"]+\.whl)"', manifest):
        src = REPO / rel
        if with_wheels and src.exists():
            (dest / "wheels").mkdir(exist_ok=True)
            shutil.copy2(src, dest / rel)
        else:
            manifest = re.sub(rf'\s*"{re.escape(rel)}",?', "", manifest)
            dropped.append(Path(rel).name)
    (dest / "blender_manifest.toml").write_text(manifest)
    return dest, dropped


def run_blender_ext(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(blender_ext()), *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def build_zip(tmp: Path, with_wheels: bool = False) -> tuple[Path, list[str]]:
    src, dropped = extension_copy(tmp / "src", with_wheels)
    out = tmp / "dist"
    out.mkdir()
    r = run_blender_ext("build", "--source-dir", src, "--output-dir", out)
    if r.returncode != 0 or "FATAL" in r.stdout + r.stderr:
        raise AssertionError(r.stdout + r.stderr)
    return next(out.glob("satsplat-*.zip")), dropped


_INSTALL = """
import sys

import bpy

import addon_utils

zip_path = sys.argv[1]
r = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
assert r == {"FINISHED"}, r
assert "bl_ext.user_default.satsplat" in bpy.context.preferences.addons, "not enabled"
bpy.ops.wm.save_userpref()  # what Blender keeps: the next start-up enables it
addon_utils.disable("bl_ext.user_default.satsplat", default_set=False)
"""


def install_extension(zip_path: Path, user: Path) -> Path:
    """Install and enable ``zip_path`` through Blender's extension system into the user folder
    ``user`` (BLENDER_USER_RESOURCES) and save the preferences; returns the installed folder."""
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(user)}
    env.pop("PYTHONPATH", None)
    r = subprocess.run([sys.executable, "-c", _INSTALL, str(zip_path)], capture_output=True, text=True, env=env,
                       cwd=user, timeout=300)
    if r.returncode != 0:
        raise AssertionError(r.stdout + r.stderr)
    return user / "extensions" / "user_default" / "satsplat"


def blender_p(script: Path, *args, user: Path, cwd: Path, timeout: int = 300, torch: bool = False):
    """``blender -b -P script -- args`` emulated under the bpy module (tests/_blender_p.py) with
    BLENDER_USER_RESOURCES=user, without torch (as Blender ships) unless ``torch``; returns the
    finished process and the emulator's report."""
    report = Path(tempfile.mkstemp(suffix=".json", dir=cwd)[1])
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(user), "SATSPLAT_BLENDER_TORCH": "1" if torch else "0"}
    env.pop("PYTHONPATH", None)
    r = subprocess.run([sys.executable, str(Path(__file__).with_name("_blender_p.py")), str(report), str(script),
                        *map(str, args)], capture_output=True, text=True, env=env, cwd=cwd, timeout=timeout)
    data = json.loads(report.read_text()) if report.stat().st_size else {}
    report.unlink()
    return r, data
