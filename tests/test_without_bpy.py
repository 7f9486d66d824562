"""The core installs and runs without Blender (`pip install satsplat`, no `blender` extra): every
module outside satsplat_addon/blender imports with bpy blocked, a core command runs, and a command
that needs bpy says in one line how to get it."""

import subprocess
import sys

from conftest import REPO

BLOCK = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name in ("bpy", "mathutils", "addon_utils") or name.startswith(("bpy.", "bpy_")):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name.split(".")[0])
sys.meta_path.insert(0, Block())
"""


def run(code, tmp_path):
    return subprocess.run([sys.executable, "-c", BLOCK + code], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"})


def test_every_core_module_imports_without_bpy(tmp_path):
    modules = sorted(".".join(p.relative_to(REPO).with_suffix("").parts) for p in (REPO / "satsplat_addon").rglob("*.py")
                     if "blender" not in p.relative_to(REPO).parts and p.name != "__main__.py")
    assert "satsplat_addon.synth.options" in modules and "satsplat_addon.cli.synth" in modules
    code = f"""
import importlib
for m in {modules!r}:
    importlib.import_module(m.removesuffix(".__init__"))
print("bpy" in sys.modules, len({modules!r}))
"""
    r = run(code, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.split() == ["False", str(len(modules))]


def test_core_commands_run_and_bpy_commands_say_how_to_get_it(tmp_path):
    code = f"""
from satsplat_addon.cli import main
from satsplat_addon.poses import write_colmap_text
sys.path.insert(0, {str(REPO / "tests")!r})
from conftest import orbit_cameras
write_colmap_text("poses/sparse/0", orbit_cameras(6))
assert main(["rig", "--poses", "poses", "--method", "circular-equidistant", "--m", "2", "--out", "rig"]) == 0
print("CODE", main(["synth", "scene", "--out", "synth", "--frames", "1"]))
"""
    r = run(code, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "CODE 2" in r.stdout and (tmp_path / "rig" / "rig.json").exists()
    err = r.stderr.strip().splitlines()
    assert err == ["satsplat: error: `satsplat synth` needs Blender's Python module bpy (5.0.1, Python 3.11), which is "
                   "not installed: pip install 'satsplat[blender]' (make demo and make test set it up in .venv)"], err
    assert not (tmp_path / "synth").exists()
