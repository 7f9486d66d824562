"""Held-out evaluation: per-image metrics averaged (INRIA), LPIPS only from a local model, void statistics."""

import math

import numpy as np
import pytest
import torch

from _train_scene import ground_truth, make_scene
from satsplat_addon.errors import SatSplatError
from satsplat_addon.render import render
from satsplat_addon.train import evaluate, load_scene_data, lpips_status


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return load_scene_data(make_scene(tmp_path_factory.mktemp("eval_scene"), views=9)[0])


def test_metrics_are_per_view_means_and_the_ground_truth_scores_perfectly(data):
    gt = ground_truth()
    res = evaluate(gt, data.test)
    assert res.views == 2 and res.psnr > 45 and res.ssim > 0.999  # images are 8-bit renders of gt
    noisy = gt.detach()
    noisy.f_dc.add_(0.3)
    res = evaluate(noisy, data.test)
    ref = []
    for v in data.test:
        img = render(noisy, v.camera).rgb.clamp(0, 1).double().numpy()
        mse = np.mean((img - v.image.double().numpy()) ** 2)
        ref.append(10 * math.log10(1 / mse))
    assert res.psnr == pytest.approx(np.mean(ref), rel=1e-6)
    assert [r["name"] for r in res.per_view] == ["frame_00000.png", "frame_00008.png"]
    assert res.lpips is None and res.lpips_note == "LPIPS not requested"


def test_void_statistics_see_a_floater(data):
    gt = ground_truth()
    clean = evaluate(gt, data.test)
    assert clean.void_alpha < 1e-3
    v = data.test[0]
    # a bright opaque Gaussian in front of the camera, off the satellite (top-left corner of view 0)
    ray_o, ray_d = v.camera.ray(np.array([[4.0, 4.0]]))
    p = ray_o + 2.0 * ray_d[0]
    floater = dict(means=np.vstack([gt.means.numpy(), p]), f_dc=np.vstack([gt.f_dc.numpy(), [[2.0, 2.0, 2.0]]]),
                   opacity=np.append(gt.opacity.numpy(), 5.0), log_scales=np.vstack([gt.log_scales.numpy(),
                                                                                    [[-2.5] * 3]]),
                   quats=np.vstack([gt.quats.numpy(), [[1.0, 0, 0, 0]]]))
    from satsplat_addon.gaussians import GaussianModel

    dirty = evaluate(GaussianModel.from_numpy(**floater), data.test)
    assert dirty.void_alpha > 10 * max(clean.void_alpha, 1e-4) and dirty.void_rgb_p999 > 0.5


def test_lpips_from_a_local_torchscript_model(data, tmp_path):
    class MeanAbs(torch.nn.Module):  # stands in for an exported LPIPS network: (img, ref) NCHW in [-1, 1]
        def forward(self, a, b):
            return (a - b).abs().mean(dim=(1, 2, 3))

    gt = ground_truth()
    ref = np.mean([float((2 * render(gt, v.camera).rgb.clamp(0, 1) - 2 * v.image).abs().mean()) for v in data.test])
    example = (torch.zeros(1, 3, 36, 48), torch.ones(1, 3, 36, 48))  # distinct tensors: export must not alias them
    torch.export.save(torch.export.export(MeanAbs(), example), str(tmp_path / "lpips.pt2"))
    with pytest.warns(DeprecationWarning):
        torch.jit.script(MeanAbs()).save(str(tmp_path / "lpips.pt"))
    for path in (tmp_path / "lpips.pt2", tmp_path / "lpips.pt"):
        status = lpips_status(path)
        assert status.available and str(path) in status.reason
        res = evaluate(gt, data.test, lpips=status)
        assert res.lpips == pytest.approx(ref, rel=1e-5)
    with pytest.raises(SatSplatError, match="LPIPS model file not found"):
        lpips_status(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(SatSplatError, match="not a TorchScript or torch.export LPIPS model"):
        lpips_status(tmp_path / "junk.pt")


def test_lpips_without_weights_says_so():
    status = lpips_status(None)
    # this environment has no lpips package / backbone weights; the note must say why, never fake a value
    assert not status.available and "LPIPS not computed" in status.reason
