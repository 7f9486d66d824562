"""The renderer against the independent float64 INRIA reference (tests/_render_reference.py),
on each backend (torch, and the compiled numba rasterizer)."""

import numpy as np
import pytest
import torch
from _backends import BACKENDS
from _render_reference import reference_render
from _render_scenes import random_camera, random_scene

from satsplat_addon.cameras import Camera
from satsplat_addon.gaussians import GaussianModel
from satsplat_addon.render import render

BG = (0.2, 0.3, 0.4)


def _render(params, cam, dtype, backend="torch", **kw):
    out = render(GaussianModel.from_numpy(**params, dtype=dtype), cam, background=BG, return_depth=True,
                 backend=backend, **kw)
    return {k: getattr(out, k).detach().numpy() for k in ("rgb", "alpha", "depth", "radii")}


def _ref(params, cam, **kw):
    r = reference_render(params, cam, background=BG, **kw)
    return {k: (v.numpy() if torch.is_tensor(v) else v) for k, v in r.items()}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("degree", [0, 1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_float32_matches_reference(degree, seed, backend):
    rng = np.random.default_rng(100 * degree + seed)
    params, cam = random_scene(rng, degree=degree)
    assert cam.fx != cam.fy and cam.cx != cam.width / 2
    ref = _ref(params, cam)
    out = _render(params, cam, torch.float32, backend)
    ok = ~ref["fragile"]
    assert ok.mean() > 0.99  # only a handful of pixels sit on a threshold
    assert np.abs(out["rgb"] - ref["rgb"]).max(axis=-1)[ok].max() <= 1e-4
    assert np.abs(out["alpha"] - ref["alpha"])[ok].max() <= 1e-4
    assert np.abs(out["depth"] - ref["depth"])[ok].max() <= 1e-4 * max(1.0, ref["depth"].max())
    np.testing.assert_array_equal(out["radii"], ref["radii"])
    # the scene exercises what it claims to: culled, stopped, visible Gaussians and a coloured image
    assert ref["stopped_pixels"] > 0
    assert (ref["radii"] == 0).sum() > 0 and (ref["radii"] > 0).sum() > 0
    assert ref["alpha"].max() > 0.99 and ref["rgb"].std() > 0.02


@pytest.mark.parametrize("block_size,chunk", [(8, 128), (4, 8), (16, 32), (2, 16)])
def test_float64_matches_reference_exactly_for_any_batching(block_size, chunk):
    rng = np.random.default_rng(7 + block_size)
    params, cam = random_scene(rng, degree=3)
    ref = _ref(params, cam)
    out = _render(params, cam, torch.float64, block_size=block_size, chunk=chunk)
    for key in ("rgb", "alpha", "depth"):
        assert np.abs(out[key] - ref[key]).max() <= 1e-9, key
    np.testing.assert_array_equal(out["radii"], ref["radii"])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", [7, 8])
def test_float64_matches_reference_exactly(seed, backend):
    rng = np.random.default_rng(seed)
    params, cam = random_scene(rng, degree=3)
    ref = _ref(params, cam)
    out = _render(params, cam, torch.float64, backend)
    for key in ("rgb", "alpha", "depth"):
        assert np.abs(out[key] - ref[key]).max() <= 1e-9, key
    np.testing.assert_array_equal(out["radii"], ref["radii"])
    assert ref["stopped_pixels"] > 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_centred_principal_point_equals_inria_pixel_frame(backend):
    """With cx = W/2 the reference is INRIA's own pipeline (projection matrix, ndc2Pix, integer
    pixel centres); the renderer uses the project camera with centres at i + 0.5."""
    rng = np.random.default_rng(5)
    params, cam = random_scene(rng, degree=2, centred=True)
    assert cam.cx == cam.width / 2 and cam.cy == cam.height / 2
    ref = _ref(params, cam)
    out = _render(params, cam, torch.float64, backend)
    assert np.abs(out["rgb"] - ref["rgb"]).max() <= 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_off_centre_principal_point_shifts_the_image(backend):
    """Moving cx by whole pixels shifts the image by as many pixels (the extension's meaning),
    for Gaussians well inside the view (off screen, the Jacobian clamp window follows the image)."""
    rng = np.random.default_rng(11)
    cam = random_camera(rng, centred=True, size=(64, 48))
    n = 80
    params = dict(means=rng.normal(0, 0.25, (n, 3)), f_dc=rng.normal(0, 1, (n, 3)),
                  f_rest=rng.normal(0, 0.3, (n, 3, 3)),
                  opacity=rng.normal(0, 2, n), log_scales=rng.normal(np.log(0.05), 0.4, (n, 3)),
                  quats=rng.normal(size=(n, 4)))
    shifted = Camera(cam.fx, cam.fy, cam.cx + 16, cam.cy - 16, cam.width, cam.height, cam.R, cam.t)
    a = _render(params, cam, torch.float64, backend)["rgb"]
    b = _render(params, shifted, torch.float64, backend)["rgb"]
    # whole tiles: the tile rule moves with the image, so the overlap is identical
    assert np.abs(b[:-16, 16:] - a[16:, :-16]).max() <= 1e-9
    assert np.abs(b - a).max() > 1e-2


@pytest.mark.parametrize("backend", BACKENDS)
def test_tile_rule_is_reproduced(backend):
    """A Gaussian's alpha reaches 1/255 beyond its 3-sigma tile rectangle; INRIA (and we) leave
    those tiles untouched. The plain per-pixel rule would differ."""
    cam = Camera(60.0, 60.0, 32.0, 32.0, 64, 64)
    # sigma 6 px at depth 2, INRIA x = 13: radius 19, tiles 0-1 only (pixels < 32), while
    # alpha = o exp(-(19/6.02)^2 / 2) > 1/255 still at pixel 32
    params = dict(means=np.array([[2.0 * (13.5 - 32) / 60, 0.0, 2.0]]), f_dc=np.ones((1, 3)),
                  f_rest=np.zeros((1, 0, 3)),
                  opacity=np.array([6.0]), log_scales=np.log(np.full((1, 3), 0.2)), quats=np.array([[1.0, 0, 0, 0]]))
    ref = _ref(params, cam)
    loose = _ref(params, cam, tile_rule=False)
    assert np.abs(ref["alpha"] - loose["alpha"]).max() > 2e-3
    out = _render(params, cam, torch.float32, backend)
    assert np.abs(out["alpha"] - ref["alpha"]).max() <= 1e-6
    assert np.abs(out["alpha"] - loose["alpha"]).max() > 2e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_near_plane_is_strict(backend):
    """z <= 0.2 is culled, z just above is kept (float64, identity camera: z is exact)."""
    cam = Camera(50.0, 50.0, 16.0, 16.0, 32, 32)
    z = np.array([0.2, 0.2 + 1e-9, 0.25])
    params = dict(means=np.stack([np.zeros(3), np.zeros(3), z], 1) * [[0, 0, 1]], f_dc=np.ones((3, 3)),
                  f_rest=np.zeros((3, 0, 3)), opacity=np.full(3, -2.0), log_scales=np.full((3, 3), -3.0),
                  quats=np.tile([1.0, 0, 0, 0], (3, 1)))
    out = _render(params, cam, torch.float64, backend)
    ref = _ref(params, cam)
    assert out["radii"][0] == 0 and out["radii"][1] > 0 and out["radii"][2] > 0
    np.testing.assert_array_equal(out["radii"], ref["radii"])
    assert np.abs(out["rgb"] - ref["rgb"]).max() <= 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_lower_sh_degree_on_request(backend):
    rng = np.random.default_rng(3)
    params, cam = random_scene(rng, degree=3)
    out = _render(params, cam, torch.float64, backend, sh_degree=1)
    ref = _ref(params, cam, sh_degree=1)
    assert np.abs(out["rgb"] - ref["rgb"]).max() <= 1e-9
    full = _ref(params, cam)
    assert np.abs(full["rgb"] - ref["rgb"]).max() > 1e-2


@pytest.mark.parametrize("backend", BACKENDS)
def test_empty_view_is_background(backend):
    rng = np.random.default_rng(2)
    cam = random_camera(rng)
    params = dict(means=cam.center[None] - cam.forward[None] * 2, f_dc=np.ones((1, 3)), f_rest=np.zeros((1, 0, 3)),
                  opacity=np.array([3.0]), log_scales=np.full((1, 3), -2.0), quats=np.array([[1.0, 0, 0, 0]]))
    out = _render(params, cam, torch.float32, backend)
    assert np.allclose(out["rgb"], np.array(BG, np.float32)) and np.all(out["alpha"] == 0)
    assert out["radii"][0] == 0
    empty = _render({k: v[:0] for k, v in params.items()}, cam, torch.float32, backend)
    assert np.allclose(empty["rgb"], np.array(BG, np.float32)) and empty["radii"].shape == (0,)


@pytest.mark.parametrize("backend", BACKENDS)
def test_expected_depth_is_the_alpha_normalised_blended_depth(backend):
    """``expected_depth`` (what registration through depth back-projects with) is the reference's
    blended depth over its alpha on both backends, 0 where nothing is hit; for Gaussians all at one
    view depth it is that depth, whatever their opacities (a weighted mean of equal values)."""
    rng = np.random.default_rng(9)
    params, cam = random_scene(rng, degree=1)
    ref = _ref(params, cam)
    out = render(GaussianModel.from_numpy(**params, dtype=torch.float64), cam, background=BG, return_depth=True,
                 backend=backend).expected_depth.numpy()
    hit = ref["alpha"] > 0
    assert hit.mean() > 0.3
    assert np.abs(out[hit] - ref["depth"][hit] / ref["alpha"][hit]).max() <= 1e-9 * ref["depth"].max()
    # a layer of Gaussians at one depth (identity camera: view depth = z)
    flat = Camera(60.0, 60.0, 24.0, 20.0, 48, 40)
    n = 30
    means = np.stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), np.full(n, 3.0)], 1)
    layer = dict(means=means, f_dc=rng.normal(0, 1, (n, 3)), f_rest=np.zeros((n, 0, 3)),
                 opacity=rng.normal(0, 2, n), log_scales=np.log(np.full((n, 3), 0.15)),
                 quats=np.tile([1.0, 0, 0, 0], (n, 1)))
    o = render(GaussianModel.from_numpy(**layer, dtype=torch.float64), flat, return_depth=True, backend=backend)
    d, a = o.expected_depth.numpy(), o.alpha.numpy()
    assert 0.2 < (a > 0).mean() < 1.0
    np.testing.assert_allclose(d[a > 0], 3.0, rtol=1e-12)
    assert np.all(d[a == 0] == 0)
