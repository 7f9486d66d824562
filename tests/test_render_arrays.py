"""Rendering without torch (what the Blender extension does when torch is not installed): a model
read as numpy arrays, rendered on the compiled rasterizer, against the float64 INRIA reference, and
the same files as the torch path, byte for byte, in a process where torch cannot be imported."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from _backends import HAVE_NUMBA
from _render_reference import reference_render
from _render_scenes import random_scene
from conftest import REPO, orbit_cameras

from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import GaussianArrays, GaussianModel, read_ply, read_ply_arrays, write_ply
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.render import backends, model_digest, render, render_arrays, render_rig

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
BG = (0.2, 0.3, 0.4)


def arrays_of(params, dtype):
    return GaussianArrays(**{k: np.ascontiguousarray(np.asarray(v, dtype=dtype)) for k, v in params.items()})


@pytest.mark.parametrize("seed", [3, 4])
def test_float64_arrays_match_the_reference_exactly(seed):
    params, cam = random_scene(np.random.default_rng(seed), degree=3)
    ref = {k: (v.numpy() if torch.is_tensor(v) else v) for k, v in reference_render(params, cam, background=BG).items()}
    out = render_arrays(arrays_of(params, np.float64), cam, background=BG)
    assert out.rgb.dtype == np.float64
    for key in ("rgb", "alpha", "depth"):
        assert np.abs(getattr(out, key) - ref[key]).max() <= 1e-9, key
    assert ref["stopped_pixels"] > 0 and ref["alpha"].max() > 0.99


@pytest.mark.parametrize("degree", [0, 3])
def test_float32_arrays_equal_the_torch_models_render_bit_for_bit(degree):
    params, cam = random_scene(np.random.default_rng(10 + degree), degree=degree)
    model = GaussianModel.from_numpy(**params, dtype=torch.float32)
    arrays = GaussianArrays(**{k: v.numpy() for k, v in model.tensors().items()})
    out = render_arrays(arrays, cam, background=BG)
    with torch.inference_mode():
        numba = render(model, cam, background=BG, return_depth=True, backend="numba")
        torch_path = render(model, cam, background=BG, return_depth=True, backend="torch")
    for key in ("rgb", "alpha", "depth"):
        np.testing.assert_array_equal(getattr(out, key), getattr(numba, key).numpy(), err_msg=key)
        assert np.abs(getattr(out, key) - getattr(torch_path, key).numpy()).max() <= 1e-4, key
    lower = render_arrays(arrays, cam, background=BG, sh_degree=0)
    assert (degree == 0) == bool(np.array_equal(lower.rgb, out.rgb))


def test_ply_arrays_hold_what_read_ply_holds(tmp_path):
    model = satellite_model(500, seed=1)
    path = write_ply(tmp_path / "m.ply", model)
    arrays = read_ply_arrays(path)
    assert len(arrays) == 500 and arrays.sh_degree == model.sh_degree and arrays.dtype == np.float32
    for key, value in read_ply(path).tensors().items():
        np.testing.assert_array_equal(getattr(arrays, key), value.numpy(), err_msg=key)
    assert model_digest(arrays) == model_digest(model)
    write_ply(tmp_path / "again.ply", arrays)  # the arrays write the same file
    assert (tmp_path / "again.ply").read_bytes() == path.read_bytes()


def test_bad_arrays_and_requests_are_refused(tmp_path):
    model = satellite_model(50, seed=1)
    good = {k: v.numpy() for k, v in model.tensors().items()}
    with pytest.raises(SatSplatError, match="quats must have shape"):
        GaussianArrays(**{**good, "quats": good["quats"][:, :3]})
    with pytest.raises(SatSplatError, match="must be a numpy array"):
        GaussianArrays(**{**good, "means": model.means})
    with pytest.raises(SatSplatError, match="one dtype"):
        GaussianArrays(**{**good, "opacity": good["opacity"].astype(np.float64)})
    arrays = GaussianArrays(**good)
    cam = orbit_cameras(2, radius=9.0, width=32, height=24, f=30.0)[0]
    with pytest.raises(SatSplatError, match="sh_degree must be in"):
        render_arrays(arrays, cam, sh_degree=arrays.sh_degree + 1)
    with pytest.raises(SatSplatError, match="3 numbers"):
        render_arrays(arrays, cam, background=(0, 0))
    with pytest.raises(SatSplatError, match="torch backend renders a GaussianModel"):
        render_rig(arrays, [cam], tmp_path / "r", backend="torch")
    with pytest.raises(SatSplatError, match="CPU only"):
        render_rig(arrays, [cam], tmp_path / "r", device="cuda")
    with pytest.raises(SatSplatError, match="unknown render backend"):
        render_rig(arrays, [cam], tmp_path / "r", backend="numpy")
    assert not (tmp_path / "r").exists()


def test_without_numba_the_torch_free_path_says_what_to_install(monkeypatch):
    monkeypatch.setattr(backends, "_numba_checked", True)
    monkeypatch.setattr(backends, "_numba_error", "ImportError: No module named 'numba'")
    model = satellite_model(50, seed=1)
    arrays = GaussianArrays(**{k: v.numpy() for k, v in model.tensors().items()})
    cam = orbit_cameras(2, radius=9.0, width=32, height=24, f=30.0)[0]
    with pytest.raises(SatSplatError, match="install numba .* or torch"):
        render_arrays(arrays, cam)


_NO_TORCH = r"""
import json, sys
sys.modules["torch"] = None  # as in Blender's own Python: `import torch` fails
from pathlib import Path
from satsplat_addon.cameras import Camera
from satsplat_addon.gaussians import read_ply_arrays
from satsplat_addon.render import render_rig
spec = json.loads(Path(sys.argv[1]).read_text())
cams = [Camera(**c) for c in spec["cameras"]]
res = render_rig(read_ply_arrays(spec["model"]), cams, spec["out"], background=spec["background"])
print(json.dumps({"rendered": len(res.rendered), "torch": sys.modules.get("torch") is not None}))
"""


def test_a_process_without_torch_writes_the_torch_paths_files(tmp_path):
    path = write_ply(tmp_path / "m.ply", satellite_model(4000, seed=5))
    cams = orbit_cameras(4, radius=9.0, width=80, height=60, f=75.0)
    spec = {"model": str(path), "out": str(tmp_path / "no_torch"), "background": [0.1, 0.0, 0.2],
            "cameras": [dict(fx=c.fx, fy=c.fy, cx=c.cx, cy=c.cy, width=c.width, height=c.height, R=c.R.tolist(),
                             t=c.t.tolist(), name=c.name) for c in cams]}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    r = subprocess.run([sys.executable, "-c", _NO_TORCH, str(tmp_path / "spec.json")], capture_output=True, text=True,
                       cwd=REPO, timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1]) == {"rendered": 4, "torch": False}
    render_rig(read_ply(path), cams, tmp_path / "torch", background=spec["background"])
    names = sorted(p.name for p in (tmp_path / "torch").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "no_torch").iterdir()) and len(names) == 5  # + manifest
    for name in names:
        assert (tmp_path / "torch" / name).read_bytes() == (tmp_path / "no_torch" / name).read_bytes(), name
    # and each path trusts the other's renders: a rerun with torch renders nothing
    assert render_rig(read_ply(path), cams, tmp_path / "no_torch", background=spec["background"]).rendered == []


def test_depth_files_of_the_numpy_model_are_the_torch_models(tmp_path):
    from satsplat_addon.render.rig_render import depth_name, read_depth

    path = write_ply(tmp_path / "m.ply", satellite_model(3000, seed=6))
    cams = orbit_cameras(3, radius=9.0, width=64, height=48, f=60.0)
    render_rig(read_ply_arrays(path), cams, tmp_path / "np", depth=True)
    render_rig(read_ply(path), cams, tmp_path / "torch", depth=True)
    for cam in cams:
        d = read_depth(tmp_path / "np" / depth_name(cam))
        np.testing.assert_array_equal(d, read_depth(tmp_path / "torch" / depth_name(cam)))
        assert (d > 0).mean() > 0.05 and np.all(d[d > 0] > 5.0)  # the model sits about 9 m away
    assert render_rig(read_ply(path), cams, tmp_path / "np", depth=True).rendered == []
