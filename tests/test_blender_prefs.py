"""Add-on preferences and where torch comes from; the add-on without torch. Own processes
(preferences and sys.path are process-wide)."""

import base64
import hashlib
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from _tiny_scene import TINY_DETECTOR, build_tiny_scene
from conftest import REPO

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.bpy


def run_script(script: str, tmp_path: Path, timeout: int = 180) -> subprocess.CompletedProcess:
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"), PYTHONPATH=f"{REPO}{os.pathsep}{REPO / 'tests'}")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=timeout,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def fake_site(root: Path) -> Path:
    (root / "torch").mkdir(parents=True)
    (root / "torch" / "__init__.py").write_text("")
    return root


def test_preferences_of_the_directly_enabled_add_on_and_the_torch_path(tmp_path):
    one, two = fake_site(tmp_path / "env1"), fake_site(tmp_path / "env2")
    script = f"""
import bpy, addon_utils, sys
from pathlib import Path
addon_utils.enable("satsplat_addon", default_set=True)
from satsplat_addon.blender import prefs
assert prefs.ADDON_ID == "satsplat_addon"
p = bpy.context.preferences.addons["satsplat_addon"].preferences
assert type(p).bl_idname == "satsplat_addon" and prefs.preferences() == p
assert Path(p.detector_path) == Path({str(REPO)!r}) / "assets" / "detector" / "satsplat_yolo11n.onnx"
assert (p.device, p.torch_cpu_only) == ("auto", True)
one, two = {str(one.resolve())!r}, {str(two.resolve())!r}
p.torch_site_packages = one
assert one in sys.path
p.torch_site_packages = two  # swapped, not accumulated
assert two in sys.path and one not in sys.path
p.torch_site_packages = ""
assert two not in sys.path
p.torch_site_packages = one
import satsplat_addon
satsplat_addon.unregister()  # as at quit ...
assert one not in sys.path
satsplat_addon.register()  # ... and at the next start: the saved preference is applied on register
assert one in sys.path
addon_utils.disable("satsplat_addon", default_set=True)
assert one not in sys.path, "unregister takes its folders off sys.path"
assert not hasattr(bpy.types.Scene, "satsplat")
print("prefs ok")
"""
    assert "prefs ok" in run_script(script, tmp_path).stdout


def test_defaults_when_registered_outside_the_add_on_system(tmp_path):
    script = """
import bpy, satsplat_addon
satsplat_addon.register()
from satsplat_addon.blender.prefs import Defaults, preferences
assert isinstance(preferences(), Defaults) and preferences().device == "auto"
satsplat_addon.unregister()
print("defaults ok")
"""
    assert "defaults ok" in run_script(script, tmp_path).stdout


_BLOCKER = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)")
sys.meta_path.insert(0, Block())
"""


def test_without_torch_every_step_works_and_renders_what_torch_renders(tmp_path):
    """Blender's Python has no torch: the extension renders on the compiled rasterizer, the same files."""
    scene = build_tiny_scene(tmp_path / "scene", n=4, width=96, height=72, gaussians=800)
    script = _BLOCKER.format(blocked=["torch"]) + f"""
import bpy, satsplat_addon
from _panel_text import panel_text, poll_message
bpy.ops.wm.read_factory_settings(use_empty=True)
satsplat_addon.register()
try:
    p = bpy.context.scene.satsplat
    assert bpy.ops.satsplat.import_poses(filepath={str(scene)!r}) == {{"FINISHED"}}
    assert bpy.ops.satsplat.import_model(filepath={str(scene / "gaussians.ply")!r}) == {{"FINISHED"}}
    p.rig_m = 2  # live preview
    assert len([o for o in bpy.data.objects if o.get("satsplat_role") == "rig"]) == 8
    assert bpy.ops.satsplat.export_rig(directory={str(tmp_path / "rig")!r}) == {{"FINISHED"}}
    p.out_dir, p.detector_path, p.detect_conf = {str(tmp_path / "out")!r}, {str(TINY_DETECTOR)!r}, 0.01
    assert bpy.types.SATSPLAT_OT_render_rig.poll(bpy.context), poll_message(bpy.types.SATSPLAT_OT_render_rig)
    assert bpy.ops.satsplat.render_rig() == {{"FINISHED"}}
    try:
        bpy.ops.satsplat.render_rig(device="cuda")
        raise AssertionError("cuda without torch was accepted")
    except RuntimeError as e:
        assert "needs torch" in str(e), e
    assert bpy.ops.satsplat.detect() == {{"FINISHED"}}
    p.methods = {{"real", "tta", "satsplat"}}
    assert bpy.ops.satsplat.ensemble() == {{"FINISHED"}}
    assert "frame_00000 [TTA]" in bpy.data.images
    assert "torch is not available" in panel_text()  # training still needs it, and says so
finally:
    satsplat_addon.unregister()
print("torch imported:", sys.modules.get("torch") is not None)
"""
    r = run_script(script, tmp_path)
    assert "torch imported: False" in r.stdout, r.stdout
    renders = sorted((tmp_path / "out" / "rigs").glob("*/renders/*.png"))
    assert len(renders) == 8
    from satsplat_addon.gaussians.ply import read_ply
    from satsplat_addon.rig import read_rig
    from satsplat_addon.render import render_rig

    rig = read_rig(renders[0].parents[1] / "rig")
    render_rig(read_ply(scene / "gaussians.ply"), rig.cameras, tmp_path / "with_torch")
    for png in renders:  # what the extension rendered without torch is what torch renders
        assert png.read_bytes() == (tmp_path / "with_torch" / png.name).read_bytes(), png.name


def test_without_torch_and_numba_rendering_is_disabled_with_a_reason(tmp_path):
    scene = build_tiny_scene(tmp_path / "scene", n=3, width=48, height=36, gaussians=200)
    script = _BLOCKER.format(blocked=["torch", "numba"]) + f"""
import bpy, satsplat_addon
from _panel_text import panel_text, poll_message
bpy.ops.wm.read_factory_settings(use_empty=True)
satsplat_addon.register()
try:
    assert bpy.ops.satsplat.import_poses(filepath={str(scene)!r}) == {{"FINISHED"}}
    assert bpy.ops.satsplat.import_model(filepath={str(scene / "gaussians.ply")!r}) == {{"FINISHED"}}
    bpy.context.scene.satsplat.rig_m = 2
    print("poll:", poll_message(bpy.types.SATSPLAT_OT_render_rig))
    print("view:", poll_message(bpy.types.SATSPLAT_OT_render_view))
finally:
    satsplat_addon.unregister()
"""
    r = run_script(script, tmp_path)
    for line in ("poll: No 3DGS renderer: numba", "view: No 3DGS renderer: numba"):
        assert line in r.stdout, r.stdout


def _probe_wheel(folder: Path) -> Path:
    """A minimal pure-Python wheel, so pip can install it offline."""
    folder.mkdir()
    files = {"satsplat_probe/__init__.py": b"VALUE = 42\n",
             "satsplat_probe-1.0.dist-info/METADATA": b"Metadata-Version: 2.1\nName: satsplat_probe\nVersion: 1.0\n",
             "satsplat_probe-1.0.dist-info/WHEEL": b"Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\n"
                                                   b"Tag: py3-none-any\n"}
    record = []
    for name, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        record.append(f"{name},sha256={digest},{len(data)}")
    record.append("satsplat_probe-1.0.dist-info/RECORD,,")
    path = folder / "satsplat_probe-1.0-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        for name, data in files.items():
            z.writestr(name, data)
        z.writestr("satsplat_probe-1.0.dist-info/RECORD", "\n".join(record) + "\n")
    return path


def test_install_button_runs_pip_into_a_folder_it_puts_on_sys_path(tmp_path):
    wheels = _probe_wheel(tmp_path / "wheels").parent
    target = tmp_path / "site"
    script = f"""
import bpy, satsplat_addon
satsplat_addon.register()
try:
    r = bpy.ops.satsplat.install_torch(requirement="satsplat_probe==1.0", target={str(target)!r},
                                       pip_args="--no-index --find-links {wheels}")
    assert r == {{"FINISHED"}}, r
    import satsplat_probe
    assert satsplat_probe.VALUE == 42 and satsplat_probe.__file__.startswith({str(target)!r})
    try:
        bpy.ops.satsplat.install_torch(requirement="satsplat_absent==9", target={str(target)!r},
                                       pip_args="--no-index --find-links {wheels}")
        raise SystemExit("a failing pip must fail the operator")
    except RuntimeError as e:
        assert "pip failed" in str(e), e
finally:
    satsplat_addon.unregister()
print("install ok")
"""
    assert "install ok" in run_script(script, tmp_path).stdout


def test_install_button_refuses_to_download_while_online_access_is_off(addon, tmp_path):
    bpy = addon
    if bpy.app.online_access:
        pytest.skip("this Blender allows online access")
    target = tmp_path / "site"
    with pytest.raises(RuntimeError, match="Allow Online Access"):
        bpy.ops.satsplat.install_torch(requirement="satsplat_probe==1.0", target=str(target))
    assert not target.exists() or not any(target.iterdir())  # pip never ran
