"""Choosing the rasterizer: torch and numba give the same images and gradients on a realistic
model, numba is deterministic whatever its thread count, and a numba that cannot serve falls
back to torch and says so (an unknown name is an error)."""

import sys
import warnings

import numpy as np
import pytest
import torch
from _backends import HAVE_NUMBA
from conftest import orbit_cameras

from satsplat_addon.cli import main
from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import write_ply
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.io.images import read_image
from satsplat_addon.poses import write_transforms_json
from satsplat_addon.render import backends, output_name, render
from satsplat_addon.render.backends import BackendFallback, resolve_backend

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")


@pytest.fixture(scope="module")
def model():
    return satellite_model(6000, seed=2)


@pytest.fixture(scope="module")
def camera():
    return orbit_cameras(3, radius=9.0, width=96, height=72, f=90.0)[1]


@pytest.fixture
def numba_broken(monkeypatch):
    """This process's numba check reports a load failure (as a missing wheel or an unsupported CPU would)."""
    monkeypatch.setattr(backends, "_numba_checked", True)
    monkeypatch.setattr(backends, "_numba_error", "ImportError: No module named 'numba'")


def _grads(model, camera, backend, weight):
    m = type(model)(**{k: v.detach().clone().requires_grad_(True) for k, v in model.tensors().items()})
    out = render(m, camera, background=(0.1, 0.2, 0.3), return_depth=True, backend=backend)
    ((out.rgb * weight).sum() + out.depth.sum() * 0.01 + out.alpha.sum()).backward()
    return out, {k: getattr(m, k).grad.clone() for k in m.tensors()} | {"viewspace": out.viewspace_points.grad}


@needs_numba
def test_numba_and_torch_agree_on_a_realistic_model(model, camera):
    weight = torch.rand((camera.height, camera.width, 3), generator=torch.Generator().manual_seed(0))
    out_t, g_t = _grads(model, camera, "torch", weight)
    out_n, g_n = _grads(model, camera, "numba", weight)
    assert out_n.rgb.dtype == torch.float32 and out_n.rgb.shape == (camera.height, camera.width, 3)
    assert float((out_n.rgb - out_t.rgb).detach().abs().max()) <= 1e-4
    assert float((out_n.alpha - out_t.alpha).detach().abs().max()) <= 1e-4
    assert float(out_t.alpha.detach().max()) > 0.99 and float(out_t.alpha.detach().min()) < 0.01  # satellite, space
    assert torch.equal(out_n.radii, out_t.radii) and torch.equal(out_n.visible, out_t.visible)
    vis = out_t.visible
    assert float((out_n.means2d[vis] - out_t.means2d[vis]).abs().max()) <= 1e-3
    for key, g in g_t.items():  # float32 torch vs float64 numba: float32 accuracy
        assert torch.linalg.norm(g_n[key] - g) <= 2e-3 * torch.linalg.norm(g), key
        assert float(g.abs().max()) > 0, key


@needs_numba
def test_numba_is_deterministic_whatever_the_thread_count(model, camera):
    import numba

    weight = torch.rand((camera.height, camera.width, 3), generator=torch.Generator().manual_seed(1))
    threads = torch.get_num_threads()
    results = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)  # the numba backend follows torch's thread count
            out, grads = _grads(model, camera, "numba", weight)
            assert numba.get_num_threads() == min(n, numba.config.NUMBA_NUM_THREADS)
            results.append((out.rgb.detach(), grads))
    finally:
        torch.set_num_threads(threads)
    (rgb1, g1), (rgb2, g2) = results
    assert torch.equal(rgb1, rgb2)
    assert all(torch.equal(g1[k], g2[k]) for k in g1)


def test_unknown_backend_is_an_error(model, camera):
    with pytest.raises(SatSplatError, match="unknown render backend 'cuda-fast'.*auto, torch, numba"):
        render(model, camera, backend="cuda-fast")


def test_broken_numba_falls_back_to_torch_and_says_so(model, camera, numba_broken):
    with pytest.warns(BackendFallback, match="numba backend cannot load.*No module named.*falling back to the torch"):
        out = render(model, camera, backend="numba")
    with torch.no_grad():
        ref = render(model, camera, backend="torch")
    assert torch.equal(out.rgb, ref.rgb)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # auto picks torch quietly
        assert resolve_backend("auto", torch.device("cpu")) == "torch"


def test_numba_load_failure_is_detected(monkeypatch):
    monkeypatch.setattr(backends, "_numba_checked", False)
    monkeypatch.setattr(backends, "_numba_error", None)
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba raises ImportError
    monkeypatch.delitem(sys.modules, "satsplat_addon.render.numba_kernels", raising=False)
    reason = backends.numba_unavailable()
    assert reason.startswith("ModuleNotFoundError") and "numba" in reason


def test_numba_on_another_device_falls_back_to_torch():
    with pytest.warns(BackendFallback, match="CPU only; falling back to torch on cuda"):
        assert resolve_backend("numba", torch.device("cuda")) == "torch"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert resolve_backend("auto", torch.device("cuda")) == "torch"
        assert resolve_backend("torch", torch.device("cpu")) == "torch"
        assert resolve_backend("auto", torch.device("cpu")) == ("numba" if HAVE_NUMBA else "torch")


def _cli_setup(tmp_path, model):
    ply = write_ply(tmp_path / "m.ply", model)
    cams = orbit_cameras(2, radius=9.0, width=64, height=48, f=60.0)
    write_transforms_json(tmp_path / "rig" / "transforms.json", cams)
    return ply, cams


@needs_numba
def test_satsplat_render_backends_write_the_same_images(tmp_path, model, capsys):
    ply, cams = _cli_setup(tmp_path, model)
    images = {}
    for backend in ("torch", "numba"):
        out = tmp_path / backend
        assert main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out", str(out),
                     "--backend", backend]) == 0
        assert f"({backend} rasterizer)" in capsys.readouterr().out
        images[backend] = [read_image(out / output_name(c), with_alpha=True) for c in cams]
    model64 = model.to(dtype=torch.float64)
    for cam, (rgb_t, a_t), (rgb_n, a_n) in zip(cams, images["torch"], images["numba"]):
        with torch.no_grad():
            exact = render(model64, cam, backend="torch")  # numba computes in float64
        assert np.abs(rgb_n - exact.rgb.numpy()).max() <= 0.5 / 255 + 1e-6
        assert np.abs(a_n - exact.alpha.numpy()).max() <= 0.5 / 255 + 1e-6
        # float32 torch: the same PNG but for the odd pixel where float32 takes the other side of a threshold
        assert np.mean(np.abs(rgb_t - rgb_n) <= 1 / 255 + 1e-6) > 0.999 and np.abs(a_t - a_n).max() <= 2 / 255


def test_satsplat_render_says_when_it_falls_back(tmp_path, model, capsys, numba_broken):
    ply, cams = _cli_setup(tmp_path, model)
    assert main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out", str(tmp_path / "o"),
                 "--backend", "numba"]) == 0
    captured = capsys.readouterr()
    assert "satsplat render: the numba backend cannot load" in captured.err and "Traceback" not in captured.err
    assert "(torch rasterizer)" in captured.out
    assert all((tmp_path / "o" / output_name(c)).exists() for c in cams)


def test_satsplat_render_refuses_an_unknown_backend(tmp_path, model, capsys):
    ply, _ = _cli_setup(tmp_path, model)
    rc = main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out", str(tmp_path / "o"),
               "--backend", "warp"])
    err = capsys.readouterr().err
    assert rc == 2 and "--backend: invalid choice: 'warp'" in err and len(err.strip().splitlines()) == 1
