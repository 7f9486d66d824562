"""The Blender extension skeleton through the bpy wheel: manifest, registration, operators, headless scripts."""

import os
import subprocess
import sys

import numpy as np
import pytest

from _extension import build_zip
from conftest import REPO, orbit_cameras
from satsplat_addon.poses import write_colmap_text
from satsplat_addon.rig import METHODS, attention_centre, build_rig, read_rig
from satsplat_addon.rig.rigs import world_radius

bpy = pytest.importorskip("bpy")
pytestmark = pytest.mark.bpy


@pytest.fixture
def pose_dir(tmp_path):
    # off-centre principal points and fx != fy exercise shift and pixel aspect
    cams = orbit_cameras(8, width=320, height=240, f=300.0, cx=150.25, cy=131.5)
    write_colmap_text(tmp_path / "sparse" / "0", cams)
    return tmp_path, cams


def blender_pixels(scene, obj, X, W, H):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    out = []
    for x in X:
        v = world_to_camera_view(scene, obj, Vector(x.tolist()))
        out.append([v.x * W, (1.0 - v.y) * H])  # Blender: origin bottom-left, y up
    return np.array(out)


def test_extension_installs_enables_and_runs_as_bl_ext(tmp_path, pose_dir):
    """Blender imports extensions as bl_ext.<repo>.satsplat: relative imports and the preferences'
    bl_idname must hold. Own process."""
    zip_path, _ = build_zip(tmp_path)
    script = f"""
import bpy, sys
from pathlib import Path
bpy.ops.extensions.package_install_files(filepath={str(zip_path)!r}, repo="user_default", enable_on_install=True)
assert "bl_ext.user_default.satsplat" in bpy.context.preferences.addons.keys()
prefs = bpy.context.preferences.addons["bl_ext.user_default.satsplat"].preferences
assert type(prefs).bl_idname == "bl_ext.user_default.satsplat", type(prefs).bl_idname
root = Path(sys.modules["bl_ext.user_default.satsplat"].__file__).parent
assert Path(prefs.detector_path) == root / "assets" / "detector" / "satsplat_yolo11n.onnx", prefs.detector_path
from bl_ext.user_default.satsplat.satsplat_addon.blender import prefs as prefs_mod
assert prefs_mod.preferences() == prefs
target = prefs_mod.install_dir(create=True)
assert target.is_dir() and target.name == "site-packages" and ".user" in target.parts, target
assert bpy.ops.satsplat.import_poses(filepath={str(pose_dir[0])!r}) == {{"FINISHED"}}
assert bpy.ops.satsplat.build_rig() == {{"FINISHED"}}
bpy.ops.preferences.addon_disable(module="bl_ext.user_default.satsplat")
print("OK", len([o for o in bpy.data.objects if o.get("satsplat_role") in ("real", "rig")]))
"""
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "OK 72" in r.stdout  # 8 real + 8 * 8 rig cameras


def test_register_unregister_leaves_nothing_and_the_process_exits():
    script = """
import bpy, satsplat_addon
from satsplat_addon import blender
from satsplat_addon.blender import MODULES
import importlib, sys
menus_before = len(bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize())
path_before = list(sys.path)
names = []
for _ in range(2):
    satsplat_addon.register()
    names = [c.__name__ for m in MODULES for c in importlib.import_module("satsplat_addon.blender." + m).CLASSES]
    assert all(hasattr(bpy.types, n) for n in names if not n.startswith("SatSplat")), names
    assert hasattr(bpy.types.Scene, "satsplat")
    assert len(bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()) == menus_before + 3  # poses, 3DGS model, part map
    satsplat_addon.unregister()
    assert not hasattr(bpy.types.Scene, "satsplat")
    left = [n for n in names if hasattr(bpy.types, n) or getattr(getattr(bpy.types, n, None), "is_registered", False)]
    assert not left, left
    assert len(bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()) == menus_before
    assert sys.path == path_before
print("clean", len(names))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 0 and "clean" in r.stdout, r.stdout + r.stderr


def test_imported_cameras_project_like_the_core(addon, pose_dir):
    path, cams = pose_dir
    assert bpy.ops.satsplat.import_poses(filepath=str(path)) == {"FINISHED"}
    objs = sorted(bpy.data.collections["SatSplat Cameras"].objects, key=lambda o: o["satsplat_index"])
    assert len(objs) == len(cams)
    scene = bpy.context.scene
    rng = np.random.default_rng(0)
    X = rng.normal(scale=0.8, size=(25, 3))
    from satsplat_addon.blender.camera_sync import use_camera

    for obj, cam in zip(objs, cams):
        use_camera(scene, obj)
        uv, z = cam.project(X)
        assert np.all(z > 0)
        assert np.abs(blender_pixels(scene, obj, X, cam.width, cam.height) - uv).max() < 0.5
        assert scene.render.resolution_x == 320 and scene.render.resolution_y == 240


def test_attention_centre_empty(addon, pose_dir):
    path, cams = pose_dir
    bpy.ops.satsplat.import_poses(filepath=str(path))
    assert bpy.ops.satsplat.attention_centre() == {"FINISHED"}
    ref = attention_centre([c.center for c in cams], [c.forward for c in cams]).point
    assert np.allclose(bpy.data.objects["SatSplat Attention"].location, ref, atol=1e-5)


@pytest.mark.parametrize("method", METHODS)
def test_each_rig_kind_matches_the_core(addon, pose_dir, method, tmp_path):
    path, cams = pose_dir
    bpy.ops.satsplat.import_poses(filepath=str(path))
    props = bpy.context.scene.satsplat
    props.rig_method, props.rig_radius, props.rig_radius_unit, props.rig_m, props.rig_seed = method, 0.15, "distance", 5, 7
    assert bpy.ops.satsplat.build_rig() == {"FINISHED"}
    p = attention_centre([c.center for c in cams], [c.forward for c in cams]).point
    ref = build_rig(cams, p, method, world_radius(0.15, "distance", cams, p), 5, 7)
    from satsplat_addon.blender.scene_data import objects_with_role
    from satsplat_addon.blender.camera_sync import camera_from_object

    got = [camera_from_object(o) for o in objects_with_role("rig")]
    assert len(got) == len(ref.cameras) == 40
    for g, r in zip(got, ref.cameras):
        assert np.allclose(g.center, r.center, atol=1e-5) and np.allclose(g.R, r.R, atol=1e-5)
        assert np.allclose([g.fx, g.fy, g.cx, g.cy], [r.fx, r.fy, r.cx, r.cy], atol=1e-3)
    assert len(bpy.data.collections["SatSplat Rig"].children) == len(cams)
    assert bpy.ops.satsplat.export_rig(directory=str(tmp_path / "rig")) == {"FINISHED"}
    back = read_rig(tmp_path / "rig")
    assert all(a.same_as(b, atol=1e-6) for a, b in zip(back.cameras, ref.cameras))


def test_operators_refuse_without_poses(addon):
    assert not bpy.ops.satsplat.build_rig.poll()
    with pytest.raises(RuntimeError, match="no such file"):
        bpy.ops.satsplat.import_poses(filepath="/nonexistent/poses")


def test_headless_rig_script(pose_dir, tmp_path):
    path, cams = pose_dir
    out = tmp_path / "rig"
    r = subprocess.run([sys.executable, str(REPO / "headless" / "rig.py"), "--poses", str(path), "--method",
                        "circular-equidistant", "--radius", "0.2", "--m", "3", "--out", str(out), "--blend",
                        str(tmp_path / "s.blend")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert len(read_rig(out).cameras) == 24 and (tmp_path / "s.blend").exists()
    # the `blender -b -P script -- ARGS` form: everything before `--` belongs to Blender
    r2 = subprocess.run([sys.executable, str(REPO / "headless" / "rig.py"), "--", "--poses", str(path), "--m", "2",
                         "--out", str(tmp_path / "rig2")], capture_output=True, text=True, timeout=120)
    assert r2.returncode == 0, r2.stdout + r2.stderr
    assert len(read_rig(tmp_path / "rig2").cameras) == 16
    bad = subprocess.run([sys.executable, str(REPO / "headless" / "rig.py"), "--poses", str(tmp_path / "nope"),
                          "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no such file" in bad.stderr and "Traceback" not in bad.stderr
