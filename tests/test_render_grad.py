"""Gradients of the renderer's custom backward against the independent float64 reference:
central finite differences (smooth scenes) and autograd through the reference (any scene), on
each backend (torch, and the compiled numba rasterizer)."""

import numpy as np
import pytest
import torch
from _backends import BACKENDS
from _render_reference import KEYS, as_tensors, reference_render
from _render_scenes import random_scene

from satsplat_addon.cameras import Camera, look_at_rotation
from satsplat_addon.gaussians import GaussianModel
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.render import render

BG = (0.3, 0.5, 0.1)


def _grad(t):
    """float64 gradient of a leaf (zeros where it did not take part, e.g. empty f_rest)."""
    return torch.zeros_like(t, dtype=torch.float64) if t.grad is None else t.grad.double()


def _loss_weights(rng, H, W):
    return (torch.tensor(rng.normal(size=(H, W, 3))), torch.tensor(rng.normal(size=(H, W))),
            torch.tensor(rng.normal(size=(H, W))))


def _loss(out, weights):
    rgb, alpha, depth = (out[k] if isinstance(out, dict) else getattr(out, k) for k in ("rgb", "alpha", "depth"))
    w_rgb, w_alpha, w_depth = weights
    return (rgb * w_rgb).sum() + (alpha * w_alpha).sum() + 0.1 * (depth * w_depth).sum()


def _renderer_grads(params, cam, weights, dtype=torch.float64, backend="torch"):
    model = GaussianModel.from_numpy(**params, dtype=dtype)
    for t in model.tensors().values():
        t.requires_grad_(True)
    out = render(model, cam, background=BG, return_depth=True, backend=backend)
    _loss(out, tuple(w.to(dtype) for w in weights)).backward()
    return {k: _grad(getattr(model, k)).numpy() for k in KEYS}, out


def _reference_autograd(params, cam, weights):
    p = as_tensors(params)
    for t in p.values():
        t.requires_grad_(True)
    ref = reference_render(p, cam, background=BG)
    _loss(ref, weights).backward()
    return {k: _grad(p[k]).numpy() for k in KEYS}, ref


def _smooth_scene(rng, n=4, W=24, H=20):
    """Large (sigma >= 7 px), moderately opaque Gaussians near the view axis: each covers every
    tile with alpha > 1/255, none clamps at 0.99, T stays far above 1e-4 and the colours stay
    positive, so no threshold is near and the image is a smooth function of the parameters."""
    params = dict(means=rng.normal(size=(n, 3)) * 0.1, f_dc=rng.normal(size=(n, 3)) * 0.5,
                  f_rest=rng.normal(size=(n, 15, 3)) * 0.05, opacity=rng.uniform(-1, 0.5, size=n),
                  log_scales=np.log(rng.uniform(1.0, 1.5, size=(n, 3))), quats=rng.normal(size=(n, 4)))
    C = np.array([0.0, 0.0, -4.0])
    R = look_at_rotation(C, np.zeros(3), [0, -1, 0])
    cam = Camera(30.0, 33.0, 12.5, 9.7, W, H, R, -R @ C)
    return params, cam


@pytest.mark.parametrize("backend", BACKENDS)
def test_gradients_match_finite_differences_of_reference(backend):
    rng = np.random.default_rng(1)
    params, cam = _smooth_scene(rng)
    weights = _loss_weights(rng, cam.height, cam.width)
    grads, out = _renderer_grads(params, cam, weights, backend=backend)
    ref_grads, ref = _reference_autograd(params, cam, weights)
    assert ref["stopped_pixels"] == 0 and float(ref["alpha"].detach().min()) > 0.2  # the premise: smooth, covered

    def loss_at(p):
        with torch.no_grad():
            return float(_loss(reference_render(p, cam, background=BG), weights))

    eps = 1e-6
    for key in KEYS:
        fd = np.zeros_like(params[key], dtype=np.float64)
        for idx in np.ndindex(fd.shape):
            q = {k: np.array(v, dtype=np.float64) for k, v in params.items()}
            q[key][idx] += eps
            plus = loss_at(q)
            q[key][idx] -= 2 * eps
            fd[idx] = (plus - loss_at(q)) / (2 * eps)
        scale = 1.0 + np.abs(fd).max()
        assert np.abs(grads[key] - fd).max() <= 1e-6 * scale, key
        assert np.abs(ref_grads[key] - fd).max() <= 1e-6 * scale, key
        assert np.abs(fd).max() > 1e-3, key  # every parameter matters in this scene


@pytest.mark.parametrize("backend", BACKENDS)
def test_viewspace_points_gradient_is_inria_screen_gradient(backend):
    """``viewspace_points.grad`` = dL/d(pixel position) * (W/2, H/2), INRIA's NDC-scaled gradient."""
    rng = np.random.default_rng(2)
    params, cam = _smooth_scene(rng)
    weights = _loss_weights(rng, cam.height, cam.width)
    _, out = _renderer_grads(params, cam, weights, backend=backend)
    n = len(params["means"])
    eps = 1e-6
    fd = np.zeros((n, 2))
    for i in range(n):
        for j in range(2):
            off = np.zeros((n, 2))
            off[i, j] = eps
            with torch.no_grad():
                plus = float(_loss(reference_render(params, cam, background=BG, mean2d_offset=off), weights))
                minus = float(_loss(reference_render(params, cam, background=BG, mean2d_offset=-off), weights))
            fd[i, j] = (plus - minus) / (2 * eps) * 0.5 * (cam.width if j == 0 else cam.height)
    got = out.viewspace_points.grad.numpy()
    assert np.abs(got - fd).max() <= 1e-6 * (1 + np.abs(fd).max())
    assert np.abs(fd).max() > 1e-2


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("degree", [0, 1, 2, 3])
def test_gradients_match_reference_autograd_on_random_scenes(degree, backend):
    """Every feature at once (stops, 0.99 clamps, skips, culls, tile rule, SH clamps): the custom
    backward equals autograd through the sequential reference."""
    rng = np.random.default_rng(40 + degree)
    params, cam = random_scene(rng, n=120, degree=degree)
    weights = _loss_weights(rng, cam.height, cam.width)
    grads, _ = _renderer_grads(params, cam, weights, backend=backend)
    ref_grads, ref = _reference_autograd(params, cam, weights)
    assert ref["stopped_pixels"] > 0
    for key in KEYS:
        if ref_grads[key].size:
            scale = 1.0 + np.abs(ref_grads[key]).max()
            assert np.abs(grads[key] - ref_grads[key]).max() <= 1e-8 * scale, key


@pytest.mark.parametrize("backend", BACKENDS)
def test_float32_gradients_agree_with_float64(backend):
    """The float32 backward (prefix sums, divisions by 1 - alpha) keeps float32 accuracy on a
    realistic model."""
    model = satellite_model(3000, seed=3)
    C = np.array([3.0, -2.0, -7.0])
    R = look_at_rotation(C, np.zeros(3), [0, -1, 0])
    cam = Camera(70.0, 70.0, 40.0, 30.0, 80, 60, R, -R @ C)
    weights = _loss_weights(np.random.default_rng(0), cam.height, cam.width)
    grads = {}
    for dtype in (torch.float32, torch.float64):
        m = GaussianModel(**{k: v.detach().to(dtype).clone().requires_grad_(True) for k, v in model.tensors().items()})
        out = render(m, cam, background=BG, return_depth=True, backend=backend)
        _loss(out, tuple(w.to(dtype) for w in weights)).backward()
        grads[dtype] = {k: _grad(getattr(m, k)) for k in KEYS}
    for key in KEYS:
        g32, g64 = grads[torch.float32][key], grads[torch.float64][key]
        assert torch.linalg.norm(g32 - g64) <= 2e-3 * torch.linalg.norm(g64), key


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_grad_outputs_and_partial_requires_grad(backend):
    rng = np.random.default_rng(4)
    params, cam = random_scene(rng, n=60, degree=1)
    model = GaussianModel.from_numpy(**params)
    with torch.no_grad():
        out = render(model, cam, backend=backend)
    assert not out.rgb.requires_grad and not out.viewspace_points.requires_grad
    model.f_dc.requires_grad_(True)
    out = render(model.tensors(), cam, backend=backend)  # plain tensors work too
    out.rgb.sum().backward()
    assert model.f_dc.grad is not None and model.means.grad is None
    assert out.viewspace_points.grad is not None
    # the screen-space outputs the trainer's densification reads
    assert out.radii.dtype == torch.int32 and torch.equal(out.visible, out.radii > 0)
    uv, _ = cam.project(params["means"])
    vis = out.visible.numpy()
    assert np.abs(out.means2d.numpy()[vis] - uv[vis]).max() < 1e-3
