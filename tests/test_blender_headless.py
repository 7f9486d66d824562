"""The headless scripts run the way ``blender -b -P script.py -- ARGS`` runs them (emulated under the
bpy module by tests/_blender_p.py: in ``__main__``, the script's folder and the repository off
``sys.path``, arguments after ``--``, the user's preferences loaded first), in two user folders:

* ``bare``: nothing installed -- the script registers the repository's add-on and unregisters it;
* ``installed``: the extension zip built by Blender's own tool, installed and enabled through
  ``bpy.ops.extensions`` -- the script drives that copy and registers nothing itself.

Every step script in both; the whole pipeline equals ``satsplat run`` in both, byte for byte. As
in Blender's own Python, torch cannot be imported (the emulator blocks it): the scripts render on
the compiled CPU rasterizer the extension ships, and only training is run with torch (a user who
set torch's site-packages in the preferences). No Blender binary is on the test machines: the bpy
module stands in for it.
"""

import json

import pytest

from _extension import blender_p, build_zip, install_extension
from _tiny_scene import TINY_DETECTOR, build_tiny_scene
from conftest import REPO
from satsplat_addon.cli import main as satsplat

pytest.importorskip("bpy")
pytestmark = pytest.mark.bpy

HEADLESS = REPO / "headless"
RIG = ["--rig", "circular-random", "--radius", "0.06", "--m", "2", "--seed", "4", "--frames", "3"]
KEY = "circular-random_r0.06_m2_s4"
EXTENSION = "bl_ext.user_default.satsplat"


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return build_tiny_scene(tmp_path_factory.mktemp("scene"), n=5, width=96, height=72, gaussians=1000)


@pytest.fixture(scope="module", params=["bare", "installed"])
def user(request, tmp_path_factory):
    """A Blender user folder (BLENDER_USER_RESOURCES): empty, or with the built extension enabled."""
    user = tmp_path_factory.mktemp(f"user_{request.param}")
    if request.param == "installed":
        zip_path, _ = build_zip(tmp_path_factory.mktemp("zip"))
        installed = install_extension(zip_path, user)
        assert (installed / "satsplat_addon" / "blender" / "ops_render.py").exists()
    return request.param, user


def headless(user, script, *args, cwd, ok=True, torch=False):
    """Run ``headless/<script>`` as Blender would (without torch unless ``torch``); check which
    copy of the add-on it used."""
    mode, folder = user
    r, report = blender_p(HEADLESS / script, *args, user=folder, cwd=cwd, torch=torch)
    if ok:
        assert r.returncode == 0, r.stdout + r.stderr
    assert report, r.stdout + r.stderr
    assert report["torch_loaded"] is torch, report
    if mode == "installed":  # the enabled extension's operators, nothing registered beside them
        assert report["enabled_before"] == [EXTENSION]
        assert report["registered"] == [] and report["repo_package"] is None, report
        assert report["operators_after"] and all(m.startswith(EXTENSION + ".") for m in report["operators_after"])
        assert f"using the installed extension {EXTENSION}" in r.stdout
    else:  # the repository's copy, registered for the run and unregistered at its end
        assert report["enabled_before"] == []
        assert report["repo_package"] == str(REPO / "satsplat_addon" / "__init__.py")
        assert report["registered"] and all(c.startswith("satsplat_addon.") for c in report["registered"])
        assert report["operators_after"] == []
    return r


def common(scene):
    return ["--scene", scene, "--detector", TINY_DETECTOR, "--conf", "0.01", *RIG]


def files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


@pytest.fixture(scope="module")
def cli_run(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    assert satsplat(["run", *map(str, common(scene)), "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_pipeline_script_writes_what_satsplat_run_writes(user, scene, cli_run, tmp_path):
    r = headless(user, "pipeline.py", *common(scene), "--out", tmp_path / "blender", "--blend", tmp_path / "s.blend",
                 cwd=tmp_path)
    assert "satsplat" in r.stdout and (tmp_path / "s.blend").exists()
    assert files(tmp_path / "blender") == files(cli_run)
    a = json.loads((tmp_path / "blender" / "results.json").read_text())
    b = json.loads((cli_run / "results.json").read_text())
    assert a["frames"] == b["frames"] and a["rigs"] == b["rigs"] and a["metrics"] == b["metrics"]
    assert a["outputs"] == b["outputs"]  # the same boxes, to the last bit
    for rel in (f"rigs/{KEY}/rig/rig.json", f"rigs/{KEY}/renders/frame_00002_r001.png", "real/labels/frame_00004.txt"):
        assert (tmp_path / "blender" / rel).read_bytes() == (cli_run / rel).read_bytes(), rel


@pytest.mark.slow
def test_each_step_script(user, scene, tmp_path):
    out = tmp_path / "out"
    run = lambda script, *args: headless(user, script, *args, cwd=tmp_path)  # noqa: E731
    r = run("import_poses.py", scene, "--blend", tmp_path / "poses.blend")
    assert "imported 5 cameras" in r.stdout and (tmp_path / "poses.blend").exists()
    run("rig.py", "--poses", scene, "--method", "circular-random", "--radius", "0.06", "--m", "2", "--seed", "4",
        "--out", tmp_path / "rig", "--blend", tmp_path / "rig.blend")
    assert json.loads((tmp_path / "rig" / "rig.json").read_text())["m"] == 2
    r = run("import_model.py", scene / "gaussians.ply", "--open", tmp_path / "rig.blend", "--points", "300",
            "--blend", tmp_path / "model.blend")
    assert "1000 Gaussians" in r.stdout
    run("render.py", "--open", tmp_path / "model.blend", "--out", out)
    assert len(list((out / "rigs" / KEY / "renders").glob("*.png"))) == 10
    run("render.py", *common(scene), "--out", out, "--camera", "frame_00001.png")
    assert (out / "views" / "renders" / "frame_00001.png").exists()
    run("render.py", *common(scene), "--out", out)  # the 3-frame rig of the other steps
    r = run("detect.py", *common(scene), "--out", out)
    assert "detections of 3 real frames and 6 renders" in r.stdout + r.stderr
    r = run("ensemble.py", *common(scene), "--out", out, "--methods", "real", "satsplat", "--no-report")
    assert KEY in r.stdout and not (out / "report").exists()
    data = json.loads((out / "results.json").read_text())
    assert [m["method"] for m in data["metrics"]] == ["real", "satsplat"]


@pytest.mark.slow
def test_train_and_synth_scripts(user, tmp_path):
    from _train_scene import make_scene
    from satsplat_addon.gaussians.ply import read_ply

    train_scene = make_scene(tmp_path / "train_scene", views=9)[0]
    settings = tmp_path / "s.json"
    settings.write_text(json.dumps(dict(threads=1, coarse_iterations=0, densify_from=5, densify_every=5, eval_every=0,
                                        checkpoint_every=0)))
    headless(user, "train.py", "--scene", train_scene, "--out", tmp_path / "m.ply", "--iterations", "6",
             "--threads", "1", "--settings", settings, cwd=tmp_path, torch=True)
    assert read_ply(tmp_path / "m.ply").sh_degree == 1
    headless(user, "synth_scene.py", "--out", tmp_path / "synth", "--family", "unknown", "--seed", "1", "--frames",
             "2", "--width", "48", "--height", "36", "--samples", "1", "--no-denoise", cwd=tmp_path)
    assert len(list((tmp_path / "synth" / "images").iterdir())) == 2


def test_failures_exit_2_with_a_message(user, scene, tmp_path):
    r = headless(user, "pipeline.py", "--scene", tmp_path / "nope", "--out", tmp_path / "o", cwd=tmp_path, ok=False)
    assert r.returncode == 2 and "no such file" in r.stderr and "Traceback" not in r.stderr
    r = headless(user, "detect.py", "--scene", scene, "--detector", tmp_path / "none.onnx", "--out", tmp_path / "o",
                 cwd=tmp_path, ok=False)
    assert r.returncode == 2 and "satsplat.detect: Detector not found (none.onnx)" in r.stderr, r.stderr
    r = headless(user, "pipeline.py", "--scene", scene, "--rig", "circular-random", "spherical-random", "--out",
                 tmp_path, cwd=tmp_path, ok=False)
    assert r.returncode == 2 and "one rig" in r.stderr
