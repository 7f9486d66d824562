"""The core behind the Blender steps, without Blender: pixel layout, model preview, torch
environment, the step-wise pipeline (against run_scene / render_rig / detect_files)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from _tiny_scene import TINY_DETECTOR, build_tiny_scene
from conftest import REPO
from satsplat_addon import torch_env
from satsplat_addon.detect import Detector, detect_files, draw_detections, read_result, read_rgb8, result_path
from satsplat_addon.errors import SatSplatError
from satsplat_addon.gaussians import read_ply, write_ply
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.io.images import from_blender_pixels, to_blender_pixels
from satsplat_addon.pipeline import RigConfig, RunSettings, load_scene, run_scene
from satsplat_addon.pipeline.scene import scene_root, select_frames
from satsplat_addon.pipeline.stages import make_rig
from satsplat_addon.pipeline.stepwise import (detect_steps, ensemble_step, frame_images, render_file, render_name,
                                           render_steps, rig_dir, rig_render_files, summary)
from satsplat_addon.render import render_rig
from satsplat_addon.splat_points import SH_C0, model_summary, preview_points


# --- Blender's pixel layout -------------------------------------------------------------------

def test_blender_pixels_put_row_zero_at_the_bottom():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 10  # 2 rows, 3 columns
    alpha = np.array([[0.25, 0.5, 0.75], [1.0, 0.0, 0.5]], np.float32)
    flat = to_blender_pixels(rgb, alpha)
    assert flat.dtype == np.float32 and flat.shape == (2 * 3 * 4,)
    px = flat.reshape(2, 3, 4)  # Blender rows: index 0 = bottom image row
    # textbook: Blender pixel (x, y) with y up is image pixel (x, H-1-y)
    for y in range(2):
        for x in range(3):
            assert np.allclose(px[y, x, :3], rgb[1 - y, x] / 255.0)
            assert px[y, x, 3] == alpha[1 - y, x]
    back_rgb, back_a = from_blender_pixels(flat, 3, 2)
    assert np.allclose(back_rgb * 255, rgb) and np.array_equal(back_a, alpha)
    assert np.all(to_blender_pixels(rgb).reshape(2, 3, 4)[..., 3] == 1.0)
    with pytest.raises(SatSplatError, match="alpha"):
        to_blender_pixels(rgb, alpha[:, :2])
    with pytest.raises(SatSplatError, match="2x2"):
        from_blender_pixels(flat, 2, 2)


# --- model preview without torch ----------------------------------------------------------------

def test_preview_points_are_the_most_opaque_gaussians_with_their_base_colour(tmp_path):
    model = satellite_model(500, seed=3, sh_degree=1)
    path = write_ply(tmp_path / "m.ply", model)
    xyz, rgba = preview_points(path, 120)
    m = read_ply(path)  # the torch reader as the reference
    logits = m.opacity.double().numpy()
    keep = np.sort(np.argsort(-logits, kind="stable")[:120])
    assert np.allclose(xyz, m.means.double().numpy()[keep], atol=0)
    assert np.allclose(rgba[:, :3], np.clip(SH_C0 * m.f_dc.double().numpy()[keep] + 0.5, 0, 1), atol=1e-6)
    assert np.allclose(rgba[:, 3], 1 / (1 + np.exp(-logits[keep])), atol=1e-6)
    assert rgba[:, 3].min() >= np.sort(1 / (1 + np.exp(-logits)))[-120] - 1e-6  # nothing fainter kept
    all_xyz, _ = preview_points(path, 10_000)
    assert len(all_xyz) == len(m)
    s = model_summary(path)
    assert (s.count, s.sh_degree) == (500, 1)
    assert np.allclose(s.bounds_min, m.means.numpy().min(0)) and np.allclose(s.bounds_max, m.means.numpy().max(0))


def test_preview_refuses_what_is_not_a_3dgs_model(tmp_path):
    bad = tmp_path / "mesh.ply"
    bad.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                    b"property float z\nend_header\n" + np.zeros(3, "<f4").tobytes())
    with pytest.raises(SatSplatError, match="not a 3DGS model") as e:
        preview_points(bad, 10)
    assert str(bad) in str(e.value)
    with pytest.raises(SatSplatError, match="at least one point"):
        preview_points(bad, 0)


# --- torch environment --------------------------------------------------------------------------

def _fake_site(root: Path, tag: str | None = None) -> Path:
    (root / "torch").mkdir(parents=True)
    (root / "torch" / "__init__.py").write_text("")
    if tag:
        (root / "torch" / f"_C.{tag}-x86_64-linux-gnu.so").write_bytes(b"")
    return root


def test_site_packages_checks(tmp_path):
    assert "not a folder" in torch_env.check_site_packages(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    assert "no torch package" in torch_env.check_site_packages(tmp_path / "empty")
    assert torch_env.check_site_packages(_fake_site(tmp_path / "ok", sys.implementation.cache_tag)) is None
    wrong = torch_env.check_site_packages(_fake_site(tmp_path / "py39", "cpython-39"))
    assert "cpython-39" in wrong and sys.implementation.cache_tag in wrong


def test_site_packages_are_added_after_the_hosts_and_removed(tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    (site / "extra.pth").write_text(str(tmp_path / "from_pth") + "\n")
    (tmp_path / "from_pth").mkdir()
    monkeypatch.setattr(sys, "path", list(sys.path))
    first = sys.path[0]
    assert torch_env.add_site_packages(site) is True
    assert str(site.resolve()) in sys.path and str(tmp_path / "from_pth") in sys.path  # .pth honoured
    assert sys.path[0] == first  # appended: the host's own packages still win
    assert torch_env.add_site_packages(site) is False  # already there
    assert torch_env.remove_site_packages(site) is True and str(site.resolve()) not in sys.path
    assert torch_env.remove_site_packages(site) is False


def test_pip_command_and_the_pinned_torch():
    cmd = torch_env.pip_install_command("/x/site", cpu_only=True, python="/blender/python")
    assert cmd[:4] == ["/blender/python", "-m", "pip", "install"]
    assert cmd[cmd.index("--target") + 1] == "/x/site" and cmd[-1] == torch_env.TORCH_REQUIREMENT
    assert cmd[cmd.index("--index-url") + 1] == torch_env.CPU_INDEX_URL
    assert "--index-url" not in torch_env.pip_install_command("/x", cpu_only=False)
    pins = dict(line.split("==") for line in (REPO / "constraints" / "core.txt").read_text().split()
                if "==" in line)
    assert torch_env.TORCH_REQUIREMENT == f"torch=={pins['torch']}"
    assert torch_env.resolve_device("cpu") is None and torch_env.resolve_device(None) is None
    assert torch_env.resolve_device("auto") == ("cuda" if torch.cuda.is_available() else None)
    assert torch_env.torch_device("auto") == torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if torch.cuda.is_available():
        assert torch_env.resolve_device("cuda:0") == "cuda:0"
    else:
        with pytest.raises(SatSplatError, match="no CUDA GPU"):
            torch_env.resolve_device("cuda")
    with pytest.raises(SatSplatError, match="unknown device 'gpu'"):
        torch_env.torch_device("gpu")


def test_torch_free_modules_import_without_torch(tmp_path):
    """The preview, poses, rigs, detection and the step helpers must not import torch."""
    script = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ModuleNotFoundError("No module named 'torch' (blocked)")
sys.meta_path.insert(0, Block())
import satsplat_addon.splat_points, satsplat_addon.pipeline.stepwise, satsplat_addon.detect, satsplat_addon.torch_env
from satsplat_addon import torch_env
assert not torch_env.torch_available(), "the blocker hides torch"
assert torch_env.torch_missing_message().startswith("torch is not available")
print("torch" in sys.modules)
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stdout + r.stderr


# --- scene helpers ------------------------------------------------------------------------------

def test_scene_root_and_frame_selection(tmp_path):
    (tmp_path / "s" / "sparse" / "0").mkdir(parents=True)
    (tmp_path / "s" / "transforms.json").write_text("{}")
    assert scene_root(tmp_path / "s" / "sparse" / "0") == tmp_path / "s"
    assert scene_root(tmp_path / "s" / "sparse") == tmp_path / "s"
    assert scene_root(tmp_path / "s" / "transforms.json") == tmp_path / "s"
    assert scene_root(tmp_path / "s") == tmp_path / "s"
    assert select_frames(10, 4) == [0, 3, 6, 9] and select_frames(10) == list(range(10))
    assert select_frames(10, step=4) == [0, 4, 8]


# --- the pipeline step by step ------------------------------------------------------------------

@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    return build_tiny_scene(tmp_path_factory.mktemp("scene"), n=6, width=96, height=72, gaussians=1500)


@pytest.fixture(scope="module")
def detector():
    return Detector(TINY_DETECTOR, conf=0.01)


def test_render_names_are_render_rigs(orbit):
    from dataclasses import replace

    from satsplat_addon.render import output_name

    for name in ("frame_00001.png", "a.b.jpg", "frame_00001_r003.png", "noext"):
        cam = replace(orbit[0], name=name)
        assert render_name(cam) == output_name(cam)
    with pytest.raises(SatSplatError, match="no name"):
        render_name(replace(orbit[0], name=""))


def test_render_steps_equal_render_rig_and_resume(scene_dir, tmp_path):
    scene = load_scene(scene_dir)
    cams = list(scene.cameras[:3])
    model = read_ply(scene.model_path)
    render_rig(model, cams, tmp_path / "ref", model_id="m")
    steps = render_steps(model, cams, [tmp_path / "a", tmp_path / "b", tmp_path / "a"], "m")
    first = next(steps)
    assert first == (tmp_path / "a" / "frame_00000.png", True)  # one camera per step
    assert not (tmp_path / "b" / "frame_00001.png").exists()
    rest = list(steps)
    assert [p for p, _ in rest] == [tmp_path / "b" / "frame_00001.png", tmp_path / "a" / "frame_00002.png"]
    for (p, _), c in zip([first] + rest, cams):
        assert p.read_bytes() == (tmp_path / "ref" / f"{Path(c.name).stem}.png").read_bytes()
    again = list(render_steps(model, cams, [tmp_path / "a", tmp_path / "b", tmp_path / "a"], "m"))
    assert [fresh for _, fresh in again] == [False, False, False]  # up to date: kept
    with pytest.raises(SatSplatError, match="same file"):
        list(render_steps(model, [cams[0], cams[0]], [tmp_path / "a", tmp_path / "a"], "m"))


def test_detect_steps_equal_detect_files(scene_dir, detector, tmp_path):
    scene = load_scene(scene_dir)
    paths = [scene.image_path(c) for c in scene.cameras]
    done = list(detect_steps(detector, paths, tmp_path / "a", draw=True, batch=4))
    assert done == [4, 6]
    detect_files(detector, paths, tmp_path / "ref", draw=True)
    for p in paths:
        a = read_result(result_path(tmp_path / "a", p.name))[1]
        b = read_result(result_path(tmp_path / "ref", p.name))[1]
        assert np.array_equal(a.boxes, b.boxes) and np.array_equal(a.scores, b.scores)
        assert (tmp_path / "a" / "drawn" / f"{p.stem}.png").read_bytes() == \
               (tmp_path / "ref" / "drawn" / f"{p.stem}.png").read_bytes()
    with pytest.raises(SatSplatError, match="do not exist"):
        next(detect_steps(detector, [tmp_path / "missing.png"], tmp_path / "x", draw=False))


def test_ensemble_step_from_disk_equals_run_scene(scene_dir, detector, tmp_path):
    """Renders + detections laid out by the steps, then ensemble_step: the same results as run_scene."""
    scene = load_scene(scene_dir)
    cfg = RigConfig("circular-random", 0.08, 2, seed=3)
    settings = RunSettings(rigs=(cfg,), frames=4)
    ref = run_scene(scene, detector, settings, tmp_path / "ref", log=lambda *a: None)

    out = tmp_path / "steps"
    frames = scene.select(4)
    rig = make_rig(scene, frames, cfg, rig_dir(out, cfg.key) / "rig")
    model = read_ply(scene.model_path)
    from satsplat_addon.io.cache import file_digest

    list(render_steps(model, list(rig.cameras), [render_file(out, cfg.key, c).parent for c in rig.cameras],
                      file_digest(scene.model_path)))
    list(detect_steps(detector, [scene.image_path(scene.cameras[i]) for i in frames], out / "real", draw=True))
    list(detect_steps(detector, rig_render_files(out, cfg.key, rig), rig_dir(out, cfg.key) / "detections",
                      draw=False))
    run = ensemble_step(scene, frames, out, settings, detector, rig, cfg)
    assert set(run.results) == set(ref.results)
    for key in ref.results:
        for a, b in zip(run.results[key], ref.results[key]):
            assert np.array_equal(a.detections.boxes, b.detections.boxes) and a.origin == b.origin
    for key in ref.metrics:
        assert run.metrics[key].to_json() == ref.metrics[key].to_json()
    assert (out / "results.json").exists()
    digest = summary(run)
    assert digest["ground_truth"] and [r["method"] for r in digest["rows"]] == ["real", "tta", "satsplat", "wbf"]
    assert digest["rows"][0]["map50"] == pytest.approx(ref.metrics[("-", "real")].map50)

    # what a frame shows: ground truth, detections, each ensemble, its renders with their boxes
    pos = 1
    images = frame_images(scene, out, frames[pos], rig, cfg.key, pos)
    stem = Path(scene.cameras[frames[pos]].name).stem
    names = [fi.name for fi in images]
    assert names[:5] == [f"{stem} [ground truth]", f"{stem} [detections]", f"{stem} [TTA]", f"{stem} [SatSplatYOLO]",
                         f"{stem} [WBF]"]
    assert names[5:] == [f"{stem}_r000 [render]", f"{stem}_r000 [detections]", f"{stem}_r001 [render]",
                         f"{stem}_r001 [detections]"]
    real = read_rgb8(scene.image_path(scene.cameras[frames[pos]]))
    assert np.array_equal(images[3].rgb, draw_detections(real, ref.results[(cfg.key, "satsplat")][pos].detections))
    assert np.array_equal(images[1].rgb, draw_detections(real, ref.real[pos]))
    render_png = render_file(out, cfg.key, rig.children(pos)[0])
    assert np.array_equal(images[5].rgb, read_rgb8(render_png)) and images[5].alpha.shape == (72, 96)


def test_ensemble_step_says_what_is_missing(scene_dir, detector, tmp_path):
    scene = load_scene(scene_dir)
    with pytest.raises(SatSplatError, match="no detections yet"):
        ensemble_step(scene, [0, 1], tmp_path, RunSettings(rigs=(), methods=("real",)))
