"""The Blender *Poses from Images* step (bpy wheel): it runs the core ``run_sfm`` and imports
what that writes; bad input is an ERROR report, not a traceback."""

import sys

import numpy as np
import pytest

from conftest import REPO
from satsplat_addon.poses import load_poses

bpy = pytest.importorskip("bpy")
pytest.importorskip("pycolmap")
pytestmark = pytest.mark.bpy


@pytest.mark.slow
def test_poses_from_images_imports_the_core_result(addon, tmp_path):
    sys.path.insert(0, str(REPO / "bench"))
    from proxy_scene import make_scene
    from satsplat_addon.blender.scene_data import objects_with_role

    truth = make_scene(tmp_path / "truth", views=84, ss=1, first=10)
    out = tmp_path / "sfm"
    assert bpy.ops.satsplat.sfm_poses(image_dir=str(truth / "images"), out_dir=str(out),
                                      intrinsics_path=str(truth / "sparse" / "0"), allow_partial=True) == {"FINISHED"}
    got = load_poses(out)
    cams = objects_with_role("real")
    assert len(cams) == len(got.cameras) >= 8 and (out / "sfm_report.json").is_file()
    assert bpy.context.scene.satsplat.poses_path == str(out / "sparse" / "0")
    # the Blender cameras sit at the core result's centres
    centres = sorted(tuple(np.round(o.matrix_world.translation[:], 4)) for o in cams)
    ref = sorted(tuple(np.round(c.center, 4)) for c in got.cameras)
    np.testing.assert_allclose(centres, ref, atol=1e-3)


def test_poses_from_images_reports_bad_input(addon, tmp_path):
    (tmp_path / "imgs").mkdir()
    with pytest.raises(RuntimeError, match="needs at least 3 images"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"))


@pytest.mark.parametrize("missing", [("scipy",), ("pycolmap", "scipy")])
def test_poses_from_images_without_pycolmap_or_scipy_says_where_to_get_them(addon, tmp_path, monkeypatch, missing):
    for name in missing:
        monkeypatch.setitem(sys.modules, name, None)  # `import name` raises ImportError
    with pytest.raises(RuntimeError, match=f"needs {' and '.join(missing)}, which Blender's Python does not have: "
                                           "in the add-on preferences set Torch site-packages"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"))
    assert not (tmp_path / "o").exists()


def test_poses_from_images_photometric_steps_reach_the_core_and_need_torch(addon, tmp_path, monkeypatch):
    from satsplat_addon.blender import ops_poses
    from satsplat_addon.errors import SatSplatError

    seen = []

    def core(images, out, opts, **kw):  # stands in for the core SfM: records what the operator asks for
        seen.append(opts)
        raise SatSplatError("stopped after the options")

    monkeypatch.setattr("satsplat_addon.poses.sfm.run_sfm", core)
    with pytest.raises(RuntimeError, match="stopped after the options"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"),
                                   refine_photometric=3000)
    assert [o.refine_photometric for o in seen] == [3000]
    assert (seen[0].photometric_rate, seen[0].photometric_silhouette, seen[0].photometric_rounds) == (1e-2, 1.0, 1)
    with pytest.raises(RuntimeError, match="stopped after the options"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"),
                                   refine_photometric=3000, photometric_bent=True)
    # the CLI's --photometric-rounds 2
    assert (seen[1].photometric_rate, seen[1].photometric_silhouette, seen[1].photometric_rounds) == (1e-2, 1.0, 2)
    del seen[1]
    # without torch it says so before anything runs, and how to go on without it
    monkeypatch.setattr(ops_poses.torch_env, "torch_available", lambda: False)
    with pytest.raises(RuntimeError, match=r"Photometric Steps \(3000\) trains a 3DGS model, which needs torch: "
                                           r"torch is not available.*or set Photometric Steps to 0"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"),
                                   refine_photometric=3000)
    assert len(seen) == 1
    # the default leaves it off and needs no torch
    with pytest.raises(RuntimeError, match="stopped after the options"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"))
    assert seen[-1].refine_photometric == 0
    # Smooth Path: on by default, the CLI's default strength; off is --path-smoothing 0
    assert seen[-1].path_smoothing == 1.0
    with pytest.raises(RuntimeError, match="stopped after the options"):
        bpy.ops.satsplat.sfm_poses(image_dir=str(tmp_path / "imgs"), out_dir=str(tmp_path / "o"), smooth_path=False)
    assert seen[-1].path_smoothing == 0.0
