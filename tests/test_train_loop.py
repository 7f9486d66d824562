"""The training loop on a tiny synthetic scene: it learns, resumes exactly, runs from the CLI,
keeps black space empty, and refuses bad input with SatSplatError."""

import json
import shutil

import numpy as np
import pytest
import torch

from _train_scene import make_scene
from satsplat_addon.cli import main as cli_main
from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import read_ply
from satsplat_addon.io.images import write_image
from satsplat_addon.io.progress import Cancelled
from satsplat_addon.train import TrainConfig, load_scene_data, train

# a test-sized schedule (the defaults are for 84 views at 320x240)
TINY = dict(threads=1, coarse_iterations=0, densify_from=20, densify_until=100, densify_every=20, sh_degree=0,
            feature_lr=0.01, opacity_lr=0.05, eval_every=0, checkpoint_every=0)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder, gt = make_scene(tmp_path_factory.mktemp("tiny_scene"))
    return folder


def test_training_raises_held_out_psnr_well_above_the_initial_model(scene, tmp_path):
    evals = []
    res = train(scene, tmp_path / "m.ply", TrainConfig(iterations=200, **{**TINY, "eval_every": 100}),
                on_eval=lambda step, t, r: evals.append((step, r.psnr, r.ssim)))
    (s0, p0, ss0), (s_end, p_end, ss_end) = evals[0], evals[-1]
    assert s0 == 0 and s_end == 200
    assert p_end > p0 + 5.0, evals  # measured: 18.5 -> 24.9 dB
    assert ss_end > ss0 + 0.1
    assert res.log["train_views"] + res.log["test_views"] == 10 and res.log["test_views"] == 2  # idx 0 and 8
    assert any(d["split"] + d["cloned"] > 0 for d in res.log["densify"])
    # the written .ply is the trained model
    m = read_ply(tmp_path / "m.ply")
    assert len(m) == len(res.model)
    torch.testing.assert_close(m.means, res.model.means.float())
    log = json.loads((tmp_path / "m.train.json").read_text())
    assert log["final"]["psnr"] == pytest.approx(p_end) and [e["step"] for e in log["evaluations"]] == [0, 100, 200]
    assert all(e["wall_s"] >= e["train_s"] >= 0 for e in log["evaluations"])
    assert "LPIPS not computed" in log["final"]["lpips_note"] and log["final"]["lpips"] is None


@pytest.fixture(scope="module")
def scene_without_points(tmp_path_factory):
    return make_scene(tmp_path_factory.mktemp("tiny_nopts"), with_points=False)[0]


def test_void_penalty_keeps_black_space_empty(scene_without_points):
    """Random initial Gaussians fill the view sphere; on black, black floaters cost nothing in the
    photometric loss, so only the void term removes them. Held-out void pixels are the measure."""
    cfg = dict(TINY, random_init_points=2000)
    plain = train(scene_without_points, None, TrainConfig(iterations=150, void_alpha_weight=0.0, **cfg)).final
    ours = train(scene_without_points, None, TrainConfig(iterations=150, **cfg)).final  # default weight 0.1
    assert ours.void_alpha < 0.02 and ours.void_alpha < plain.void_alpha / 4, (plain.void_alpha, ours.void_alpha)
    assert ours.psnr > plain.psnr - 0.5  # at no cost to the satellite


@pytest.mark.slow
def test_random_background_with_an_alpha_channel(tmp_path):
    """RGBA images: INRIA's random background (ground truth composited with its alpha) also empties the void."""
    folder = make_scene(tmp_path / "rgba", with_points=False, with_alpha=True)[0]
    data = load_scene_data(folder)
    assert data.train[0].alpha is not None
    cfg = dict(TINY, random_init_points=2000, void_alpha_weight=0.0)
    black = train(folder, None, TrainConfig(iterations=150, **cfg), data=data).final
    rand = train(folder, None, TrainConfig(iterations=150, random_background=True, **cfg), data=data).final
    assert rand.void_alpha < 0.6 * black.void_alpha, (black.void_alpha, rand.void_alpha)


def test_resume_continues_exactly_like_an_uninterrupted_run(scene, tmp_path):
    cfg = TrainConfig(iterations=60, **TINY)
    full = train(scene, tmp_path / "full.ply", cfg)
    stop_at = 45  # after densifications at 40, before the last at 60
    with pytest.raises(Cancelled):
        train(scene, tmp_path / "part.ply", cfg, progress=lambda done, total: done < stop_at)
    assert not (tmp_path / "part.ply").exists() and (tmp_path / "part.ckpt.pt").exists()
    resumed = train(scene, tmp_path / "part.ply", None, resume=True)
    assert resumed.steps == 60
    for k, v in full.model.tensors().items():
        torch.testing.assert_close(resumed.model.tensors()[k], v, rtol=0, atol=1e-6)
    assert resumed.final.psnr == pytest.approx(full.final.psnr, abs=1e-4)
    assert [d["step"] for d in resumed.log["densify"]] == [d["step"] for d in full.log["densify"]]


def test_cli_trains_a_scene_folder_end_to_end(scene, tmp_path, capsys):
    out = tmp_path / "cli.ply"
    rc = cli_main(["train", "--scene", str(scene), "--out", str(out), "--iterations", "30", "--threads", "1",
                   "--coarse-iterations", "10", "--densify-from", "5", "--densify-every", "10", "--eval-every", "15",
                   "--quiet", "--eval-dir", str(tmp_path / "renders"), "--sh-degree", "1"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "held-out (2 views)" in text and "LPIPS not computed" in text and "step     15" in text
    m = read_ply(out)
    assert m.sh_degree == 1 and len(m) > 0
    assert sorted(p.name for p in (tmp_path / "renders").iterdir()) == ["frame_00000.png", "frame_00008.png"]
    log = json.loads((tmp_path / "cli.train.json").read_text())
    assert log["config"]["iterations"] == 30 and log["config"]["coarse_iterations"] == 10
    # resume with more iterations: continues from step 30, keeps the other settings
    rc = cli_main(["train", "--scene", str(scene), "--out", str(out), "--resume", "--iterations", "40", "--quiet"])
    assert rc == 0
    log = json.loads((tmp_path / "cli.train.json").read_text())
    assert log["steps"] == 40 and log["config"]["densify_every"] == 10 and log["evaluations"][-1]["step"] == 40


def test_transforms_json_source_and_random_init_without_points(tmp_path):
    folder, _ = make_scene(tmp_path / "s", views=9, with_points=False)
    shutil.rmtree(folder / "sparse")
    data = load_scene_data(folder / "transforms.json")
    assert data.poses.points_xyz is None or len(data.poses.points_xyz) == 0
    res = train(folder / "transforms.json", None, TrainConfig(iterations=20, random_init_points=500, **TINY))
    assert "random points" in res.log["init"]


def test_bad_input_is_refused_with_a_project_error(tmp_path, scene):
    # no images
    s1 = tmp_path / "noimg"
    shutil.copytree(scene, s1)
    shutil.rmtree(s1 / "images")
    with pytest.raises(SatSplatError, match="no image folder"):
        load_scene_data(s1)
    # one image missing
    s2 = tmp_path / "missing"
    shutil.copytree(scene, s2)
    (s2 / "images" / "frame_00003.png").unlink()
    with pytest.raises(SatSplatError, match="frame_00003.png.*not found|not found.*frame_00003"):
        load_scene_data(s2)
    # an image of the wrong size
    s3 = tmp_path / "size"
    shutil.copytree(scene, s3)
    write_image(s3 / "images" / "frame_00002.png", np.zeros((20, 30, 3)))
    with pytest.raises(SatSplatError, match="30x20 but its camera"):
        load_scene_data(s3)
    # no cameras at all
    (tmp_path / "empty").mkdir()
    with pytest.raises(SatSplatError, match="no poses found"):
        load_scene_data(tmp_path / "empty")
    s4 = tmp_path / "nocams"
    shutil.copytree(scene, s4)
    lines = (s4 / "sparse" / "0" / "images.txt").read_text().splitlines()
    (s4 / "sparse" / "0" / "images.txt").write_text("\n".join(line for line in lines if line.startswith("#")) + "\n")
    with pytest.raises(SatSplatError, match="no registered images|no posed cameras"):
        load_scene_data(s4)
    # CLI: the error is printed, exit 2
    assert cli_main(["train", "--scene", str(s1), "--out", str(tmp_path / "x.ply")]) == 2
    (tmp_path / "typo.json").write_text(json.dumps({"iterationz": 5}))
    assert cli_main(["train", "--scene", str(scene), "--out", str(tmp_path / "x.ply"), "--config",
                     str(tmp_path / "typo.json")]) == 2
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(SatSplatError, match="not valid JSON"):
        from satsplat_addon.cli import build_parser

        args = build_parser().parse_args(["train", "--scene", str(scene), "--out", "x.ply", "--config",
                                          str(tmp_path / "bad.json")])
        args.func(args)
    # resume without a checkpoint
    with pytest.raises(SatSplatError, match="no checkpoint"):
        train(scene, tmp_path / "none.ply", None, resume=True)
