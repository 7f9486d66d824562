"""Rendering a rig to disk (resumable, atomic, progress) and ``satsplat render`` end to end."""

import json

import numpy as np
import pytest
import torch
from conftest import orbit_cameras

from satsplat_addon.cli import main
from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import write_ply
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.io.images import read_image
from satsplat_addon.io.progress import Cancelled
from satsplat_addon.poses import load_poses, write_transforms_json
from satsplat_addon.render import output_name, render, render_rig


@pytest.fixture(scope="module")
def model():
    return satellite_model(4000, seed=1)


def small_orbit(n=4):
    return orbit_cameras(n, radius=9.0, width=64, height=48, f=60.0)


def test_rig_images_are_the_renders(tmp_path, model):
    cams = small_orbit()
    result = render_rig(model, cams, tmp_path, background=(0.1, 0.2, 0.3))
    assert [p.name for p in result.paths] == sorted(output_name(c) for c in cams)
    assert result.skipped == []
    for cam in cams:
        rgb, alpha = read_image(tmp_path / output_name(cam), with_alpha=True)
        with torch.no_grad():
            ref = render(model, cam, background=(0.1, 0.2, 0.3))
        assert np.abs(rgb - ref.rgb.numpy()).max() <= 0.5 / 255 + 1e-6
        assert np.abs(alpha - ref.alpha.numpy()).max() <= 0.5 / 255 + 1e-6
        assert alpha.max() > 0.9 and alpha.min() < 0.1  # the satellite is in view, space around it


def test_rerun_skips_fresh_images_and_redoes_changed_ones(tmp_path, model):
    cams = small_orbit(3)
    render_rig(model, cams, tmp_path)
    mtimes = {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.png")}
    again = render_rig(model, cams, tmp_path)
    assert again.rendered == [] and len(again.skipped) == 3
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.glob("*.png")} == mtimes
    (tmp_path / output_name(cams[1])).unlink()  # a missing output is redone
    assert [p.name for p in render_rig(model, cams, tmp_path).rendered] == [output_name(cams[1])]
    assert len(render_rig(model, cams, tmp_path, background=(1, 1, 1)).rendered) == 3  # settings changed
    moved = model.to(dtype=torch.float32)
    moved.means = moved.means + 0.01
    assert len(render_rig(moved, cams, tmp_path, background=(1, 1, 1)).rendered) == 3  # model changed
    assert not list(tmp_path.glob(".*.tmp*"))  # no temporary files left behind


def test_progress_and_cancel_keep_finished_images(tmp_path, model):
    cams = small_orbit(4)
    seen = []

    def stop_after_two(done, total):
        seen.append((done, total))
        return done < 2

    with pytest.raises(Cancelled):
        render_rig(model, cams, tmp_path, progress=stop_after_two)
    assert seen == [(1, 4), (2, 4)]
    resumed = render_rig(model, cams, tmp_path)
    assert len(resumed.skipped) == 2 and len(resumed.rendered) == 2


def test_duplicate_output_names_are_refused(tmp_path, model):
    a, b = small_orbit(2)
    b = b.with_pose(b.R, b.t, name=a.name.replace(".png", ".jpg"))
    with pytest.raises(SatSplatError, match="same file"):
        render_rig(model, [a, b], tmp_path)


def test_satsplat_render_end_to_end(tmp_path, model, capsys):
    """write_ply -> satsplat rig -> satsplat render, in-process; rerun is a no-op."""
    ply = write_ply(tmp_path / "gaussians.ply", model)
    write_transforms_json(tmp_path / "scene" / "transforms.json", orbit_cameras(6, radius=9.0, width=64, height=48,
                                                                                f=60.0))
    assert main(["rig", "--poses", str(tmp_path / "scene"), "--m", "2", "--radius", "0.05", "--out",
                 str(tmp_path / "rig"), "--no-plot"]) == 0
    rig_cams = load_poses(tmp_path / "rig").cameras
    assert main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out", str(tmp_path / "renders"),
                 "--device", "auto", "--background", "0,0,0.5"]) == 0
    assert "rendered 12, up to date 0" in capsys.readouterr().out
    names = sorted(p.name for p in (tmp_path / "renders").glob("*.png"))
    assert names == sorted(output_name(c) for c in rig_cams) and len(names) == 12
    rgb, alpha = read_image(tmp_path / "renders" / output_name(rig_cams[0]), with_alpha=True)
    with torch.no_grad():
        ref = render(model, rig_cams[0], background=(0, 0, 0.5))
    assert np.abs(rgb - ref.rgb.numpy()).max() <= 0.5 / 255 + 1e-6
    manifest = json.loads((tmp_path / "renders" / ".satsplat-manifest.json").read_text())
    assert set(manifest) == set(names)
    threads = torch.get_num_threads()
    try:
        assert main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out",
                     str(tmp_path / "renders"), "--background", "0,0,0.5", "--threads", "1"]) == 0
    finally:
        torch.set_num_threads(threads)
    assert "rendered 0, up to date 12" in capsys.readouterr().out


@pytest.mark.parametrize("argv_tail,message", [
    (["--background", "0,0"], "--background"),
    (["--background", "0,0,2"], "--background"),
    (["--sh-degree", "5"], "--sh-degree"),
    (["--threads", "0"], "--threads"),
])
def test_satsplat_render_bad_options(tmp_path, model, capsys, argv_tail, message):
    ply = write_ply(tmp_path / "m.ply", model)
    write_transforms_json(tmp_path / "rig" / "transforms.json", small_orbit(2))
    rc = main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out", str(tmp_path / "o")]
              + argv_tail)
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err


def test_satsplat_render_cuda_request_without_gpu(tmp_path, model, capsys):
    if torch.cuda.is_available():
        pytest.skip("a CUDA GPU is present")
    ply = write_ply(tmp_path / "m.ply", model)
    write_transforms_json(tmp_path / "rig" / "transforms.json", small_orbit(2))
    rc = main(["render", "--model", str(ply), "--rig", str(tmp_path / "rig"), "--out", str(tmp_path / "o"),
               "--device", "cuda"])
    assert rc == 2 and "CUDA" in capsys.readouterr().err


def test_satsplat_render_several_rigs_each_into_its_folder(tmp_path, model, capsys):
    ply = write_ply(tmp_path / "m.ply", model)
    write_transforms_json(tmp_path / "near" / "transforms.json", small_orbit(3))
    write_transforms_json(tmp_path / "far" / "sparse_src" / "transforms.json",
                          orbit_cameras(2, radius=14.0, width=64, height=48, f=60.0))
    far = tmp_path / "far" / "sparse_src"
    assert main(["render", "--model", str(ply), "--rig", str(tmp_path / "near"), str(far), "--out",
                 str(tmp_path / "both")]) == 0
    out = capsys.readouterr().out
    assert "rendered 3, up to date 0" in out and "rendered 2, up to date 0" in out
    for rig, name in ((tmp_path / "near", "near"), (far, "sparse_src")):  # each as a one-rig render makes it
        assert main(["render", "--model", str(ply), "--rig", str(rig), "--out", str(tmp_path / "one" / name)]) == 0
        one = sorted((tmp_path / "one" / name).iterdir())
        assert [p.name for p in one] == sorted(p.name for p in (tmp_path / "both" / name).iterdir())
        assert all(p.read_bytes() == (tmp_path / "both" / name / p.name).read_bytes() for p in one)
    write_transforms_json(tmp_path / "x" / "near" / "transforms.json", small_orbit(2))
    rc = main(["render", "--model", str(ply), "--rig", str(tmp_path / "near"), str(tmp_path / "x" / "near"),
               "--out", str(tmp_path / "dup")])
    err = capsys.readouterr().err
    assert rc == 2 and "several rigs are named 'near'" in err and "Traceback" not in err


def test_rig_depth_files_are_the_expected_depth_and_resume(tmp_path, model):
    from satsplat_addon.render.rig_render import depth_name, read_depth

    cams = small_orbit(3)
    render_rig(model, cams, tmp_path)  # without depth first: no depth files
    assert not list(tmp_path.glob("*.depth.npz"))
    first = render_rig(model, cams, tmp_path, depth=True)  # the images are fresh but their depth is missing
    assert len(first.rendered) == 3
    for cam in cams:
        with torch.no_grad():
            ref = render(model, cam, return_depth=True).expected_depth.numpy()
        d = read_depth(tmp_path / depth_name(cam))
        assert d.dtype == np.float32 and d.shape == (cam.height, cam.width)
        np.testing.assert_allclose(d, ref, rtol=1e-6, atol=0)
        assert d.max() > 5.0 and np.all(d[ref == 0] == 0)
    assert render_rig(model, cams, tmp_path, depth=True).rendered == []
    assert render_rig(model, cams, tmp_path).rendered == []  # without depth the images are still fresh
    (tmp_path / depth_name(cams[2])).write_bytes(b"damaged")
    assert [p.name for p in render_rig(model, cams, tmp_path, depth=True).rendered] == [output_name(cams[2])]
    assert np.array_equal(read_depth(tmp_path / depth_name(cams[2])).shape, (48, 64))
    # prune keeps the depth of the cameras kept and drops the others'
    render_rig(model, cams[:2], tmp_path, prune=True)
    assert sorted(p.name for p in tmp_path.glob("*.depth.npz")) == sorted(depth_name(c) for c in cams[:2])


def test_damaged_or_missing_depth_files_are_named(tmp_path):
    from satsplat_addon.render.rig_render import read_depth

    with pytest.raises(SatSplatError, match="render the rig with depth"):
        read_depth(tmp_path / "missing.depth.npz")
    (tmp_path / "bad.depth.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(SatSplatError, match="bad.depth.npz"):
        read_depth(tmp_path / "bad.depth.npz")
    np.savez_compressed(tmp_path / "nan.depth.npz", depth=np.full((4, 4), np.nan, np.float32))
    with pytest.raises(SatSplatError, match="finite"):
        read_depth(tmp_path / "nan.depth.npz")
