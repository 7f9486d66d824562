"""The trainer's silhouette term (``cover_alpha_weight``): its mask against a brute-force erosion,
and the loss it adds against a render of the same model."""

import numpy as np
import pytest
import torch

from _train_scene import make_scene
from satsplat_addon.errors import SatSplatError
from satsplat_addon.render import render
from satsplat_addon.train import TrainConfig, load_scene_data
from satsplat_addon.train.data import cover_mask
from satsplat_addon.train.trainer import Trainer

TINY = dict(threads=1, coarse_iterations=0, densify_from=20, densify_until=100, densify_every=20, sh_degree=0,
            eval_every=0, checkpoint_every=0, test_every=0)


def brute_cover(inside: np.ndarray, k: int) -> np.ndarray:
    """Inside pixels with no outside pixel (or the image's outside) within Chebyshev distance k."""
    h, w = inside.shape
    out = np.zeros_like(inside)
    for y in range(h):
        for x in range(w):
            if not inside[y, x]:
                continue
            ok = True
            for yy in range(y - k, y + k + 1):
                for xx in range(x - k, x + k + 1):
                    if not (0 <= yy < h and 0 <= xx < w) or not inside[yy, xx]:
                        ok = False
            out[y, x] = ok
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cover_mask_is_the_silhouette_shrunk_past_its_edge(seed):
    rng = np.random.default_rng(seed)
    h, w = 40, 52
    yy, xx = np.mgrid[:h, :w]
    rgb = np.zeros((h, w, 3))
    rgb[rng.random((h, w)) < 0.02] = 1.0 / 255  # sensor speckle in the black space
    blob = ((yy - 18) / 11.0) ** 2 + ((xx - 24) / 17.0) ** 2 < 1.0
    rgb[blob] = rng.uniform(0.002, 0.02, (int(blob.sum()), 3))  # a dark satellite: non-void, but nearly black
    rgb[30:40, 40:52] = 0.5  # a part cut by the frame's corner
    got = cover_mask(torch.from_numpy(rgb), None, 0.5 / 255).numpy()
    want = brute_cover(~np.all(rgb <= 0.5 / 255, axis=-1), 1)  # at least one pixel inside the silhouette
    np.testing.assert_array_equal(got, want)
    assert got[18, 24] and not got[0, 0] and not got[39, 51]  # the frame's edge counts as outside
    assert not np.any(got & ~blob & (rgb[..., 0] == 1.0 / 255))  # isolated speckles are never cover


def test_cover_mask_from_an_alpha_channel():
    alpha = np.zeros((20, 30), np.float32)
    alpha[4:15, 5:25] = 1.0
    alpha[4, 5:25] = 0.4  # an anti-aliased row: outside at 0.5
    rgb = torch.full((20, 30, 3), 0.3)  # premultiplied colour is not used when there is an alpha channel
    got = cover_mask(rgb, torch.from_numpy(alpha), 0.5 / 255).numpy()
    np.testing.assert_array_equal(got, brute_cover(alpha > 0.5, 1))
    assert got.sum() == 8 * 18  # rows 6-13, columns 6-23: only the alpha decides


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("cover_scene"))[0]


def test_cover_term_adds_its_weight_times_the_missing_alpha_inside(scene):
    """First step of two trainers that differ only in the weight: the losses differ by
    w x mean(1 - alpha) over the cover pixels of the view rendered, alpha from a separate render."""
    data = load_scene_data(scene, test_every=0)
    w = 0.7
    a = Trainer(data, TrainConfig(iterations=5, **TINY), torch.device("cpu"))
    b = Trainer(data, TrainConfig(iterations=5, cover_alpha_weight=w, **TINY), torch.device("cpu"))
    probe = Trainer(data, TrainConfig(iterations=5, **TINY), torch.device("cpu"))
    view = data.train[probe._next_view()]
    with torch.no_grad():
        alpha = render(probe.tr.model(), view.camera).alpha.numpy()
    inside = ~np.all(view.image.numpy() <= 0.5 / 255, axis=-1)
    cover = brute_cover(inside, 1)
    assert 0 < cover.sum() < inside.sum()
    want = w * float(np.mean(1.0 - alpha[cover]))
    assert want > 1e-3  # the initial model does not yet cover the silhouette
    la, lb = a.train_step()["loss"], b.train_step()["loss"]
    assert lb - la == pytest.approx(want, rel=1e-4, abs=1e-6)


def test_cover_weight_must_not_be_negative():
    with pytest.raises(SatSplatError, match="cover_alpha_weight"):
        TrainConfig(cover_alpha_weight=-1.0)
