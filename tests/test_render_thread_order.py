"""The blocks' thread order (numba_kernels.thread_order / block_walks): a permutation that balances
the static schedule's runs, and one that changes no output bit of the blend kernels."""

import numpy as np
import pytest

from satsplat_addon.render import numba_kernels as K


def _runs(order, cost, threads):
    size = len(order) // threads
    bounds = [k * size for k in range(threads)] + [len(order)]
    return [cost[order[bounds[k]:bounds[k + 1]]].sum() for k in range(threads)]


@pytest.mark.parametrize("threads", [1, 2, 3, 4, 7])
def test_thread_order_is_a_permutation_that_balances_the_runs(threads):
    rng = np.random.default_rng(threads)
    n = 1200
    cost = np.zeros(n, np.int64)
    cost[n // 2:] = rng.integers(0, 3000, n - n // 2)  # the work in the lower half of the image, as in training
    cost[rng.random(n) < 0.5] = 0
    order = K.thread_order(cost, threads)
    assert sorted(order.tolist()) == list(range(n))
    loads = _runs(order, cost, threads)
    assert max(loads) - min(loads) <= cost.max()
    if threads > 1:
        assert max(loads) < max(_runs(np.arange(n), cost, threads))


def test_thread_order_keeps_image_order_when_it_is_balanced():
    rng = np.random.default_rng(5)
    cost = rng.integers(900, 1000, 1200)  # every band about as heavy (a centred target)
    np.testing.assert_array_equal(K.thread_order(cost, 2), np.arange(1200))
    cost[:600] *= 2  # the first half twice as heavy: dealt by cost
    assert not np.array_equal(K.thread_order(cost, 2), np.arange(1200))


def test_thread_order_with_more_threads_than_blocks():
    assert sorted(K.thread_order(np.array([5, 1, 3]), 8).tolist()) == [0, 1, 2]


def test_block_walks_is_the_last_entry_used_per_block():
    rng = np.random.default_rng(0)
    W, H, s = 20, 12, 4
    nx, ny = W // s, H // s
    tile_start = np.r_[0, np.cumsum(rng.integers(0, 9, nx * ny))]
    last = np.zeros((H, W), np.int64)
    want = np.zeros(nx * ny, np.int64)
    for tl in range(nx * ny):
        ys, xs = (tl // nx) * s, (tl % nx) * s
        used = rng.integers(0, tile_start[tl + 1] - tile_start[tl] + 1, (s, s))
        last[ys:ys + s, xs:xs + s] = tile_start[tl] + used
        want[tl] = used.max()
    np.testing.assert_array_equal(K.block_walks(last, tile_start, W, H, s), want)


def test_the_blend_kernels_give_the_same_bits_in_any_block_order():
    import numba
    import torch

    from satsplat_addon.cameras import Camera, look_at_rotation
    from satsplat_addon.gaussians.synthetic import satellite_model
    from satsplat_addon.render.cpu_forward import BLOCK, camera_args, forward, pixel_scale

    model = satellite_model(4000, seed=1)
    inputs = tuple(np.ascontiguousarray(t.detach().to(torch.float32).numpy()) for t in
                   (model.means, model.f_dc, model.f_rest, model.opacity, model.log_scales, model.quats))
    inputs += (np.zeros((len(inputs[0]), 2), np.float32),)
    C = np.array([3.0, -4.0, -8.0])
    R = look_at_rotation(C, np.array([0.0, -1.0, 0.0]), [0, -1, 0])
    cam = Camera(90.0, 90.0, 48.0, 36.0, 96, 72, R, -R @ C, "c.png")
    res = forward(inputs, 3, camera_args(cam), pixel_scale(cam))
    ts, pg, gd = res["tile_start"], res["pair_gauss"], res["gd"]
    assert res["evaluations"] > 0
    rng = np.random.default_rng(0)
    ga, gt = rng.normal(size=(72, 96, 4)), rng.normal(size=(72, 96))
    image = np.arange(len(ts) - 1)
    ref_f = K.blend_forward(gd, ts, pg, 96, 72, BLOCK, image)
    ref_b = K.blend_backward(gd, ts, pg, ref_f[2], ref_f[1], ga, gt, 96, 72, BLOCK, image)
    threads = numba.get_num_threads()
    for order in (rng.permutation(len(image)), image[::-1].copy(), K.thread_order(np.diff(ts), threads)):
        got = K.blend_forward(gd, ts, pg, 96, 72, BLOCK, order)
        assert all(np.array_equal(a, b) for a, b in zip(got, ref_f))
        np.testing.assert_array_equal(K.blend_backward(gd, ts, pg, got[2], got[1], ga, gt, 96, 72, BLOCK, order), ref_b)
    # the forward the renderer runs is the balanced one, and gives the same image
    np.testing.assert_array_equal(res["acc"], ref_f[0])
