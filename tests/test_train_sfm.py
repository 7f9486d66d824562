"""``satsplat sfm`` (pycolmap) on a small ray-cast orbit: poses agree with the truth up to a
similarity; bad input and partial results end in one clear line (exit 2), never silently."""

import json
import shutil
import sys

import numpy as np
import pytest

from conftest import REPO
from satsplat_addon.cli import main as cli_main
from satsplat_addon.errors import SatSplatError
from satsplat_addon.poses import load_poses
from satsplat_addon.poses.sfm import run_sfm

pytest.importorskip("pycolmap")


def umeyama(src, dst):
    """Similarity (s, R, t) minimising |s R src + t - dst|^2 (Umeyama 1991), written apart from the code's."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt))
    R = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / (a ** 2).sum(1).mean()
    return s, R, mu_d - s * R @ mu_s


@pytest.fixture(scope="module")
def arc(tmp_path_factory):
    sys.path.insert(0, str(REPO / "bench"))
    from proxy_scene import make_scene

    root = tmp_path_factory.mktemp("sfm")
    return make_scene(root / "truth", views=84, ss=1, first=16)  # the first 16 frames of an 84-view orbit


@pytest.mark.slow
def test_sfm_registers_the_arc_and_lists_what_it_cannot(arc, tmp_path, capsys):
    images = tmp_path / "images"
    shutil.copytree(arc / "images", images)
    first = sorted(images.iterdir())[0]
    for name in ("zz_blank_a.png", "zz_blank_b.png"):  # frames of empty space: nothing to register
        import cv2

        cv2.imwrite(str(images / name), np.zeros((240, 320, 3), np.uint8))
    out = tmp_path / "scene"
    rc = cli_main(["sfm", "--images", str(images), "--out", str(out), "--threads", "2", "--open",
                   "--intrinsics", str(arc / "sparse" / "0"), "--truth", str(arc)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "registered 16 of 18 images" in err[0] and "--allow-partial" in err[0]
    report = json.loads((out / "sfm_report.json").read_text())
    assert report["unregistered"] == ["zz_blank_a.png", "zz_blank_b.png"]
    got = load_poses(out)
    assert len(got.cameras) == 16 and len(got.points_xyz) > 50
    assert (out / "transforms.json").exists()
    assert all((out / "images" / c.name).exists() for c in got.cameras)
    ref = {c.name: c for c in load_poses(arc).cameras}
    src = np.array([c.center for c in got.cameras])
    dst = np.array([ref[c.name].center for c in got.cameras])
    allc = np.array([c.center for c in ref.values()])
    spread = np.sqrt(((allc - allc.mean(0)) ** 2).sum(1).mean())
    s, R, t = umeyama(src, dst)
    err = np.linalg.norm(s * src @ R.T + t - dst, axis=1)
    radius = np.linalg.norm(dst, axis=1).mean()
    # measured: median 0.8 %, max 3.8 % of the radius (the old default: median 1-4 %, max 2-10 %)
    assert np.median(err) < 0.015 * radius and err.max() < 0.06 * radius, err / radius
    rot = [np.degrees(np.arccos(np.clip((np.trace(ref[c.name].R @ (c.R @ R.T).T) - 1) / 2, -1, 1)))
           for c in got.cameras]
    # a 68-degree arc of 16 centres fixes the alignment's rotation loosely (measured 3-4 degrees here;
    # 0.6 degrees on the default scene's 130-degree model)
    assert np.median(rot) < 6.0, rot
    # the report's numbers are the same errors, over the true centres' spread
    assert report["errors"]["centre_median_pct"] == pytest.approx(np.median(err) / spread * 100, rel=1e-6)
    assert report["errors"]["rotation_median_deg"] == pytest.approx(np.median(rot), abs=1e-6)
    assert report["registered"] == 16 and report["mean_reprojection_error_px"] < 1.0
    assert report["track_length_mean"] >= 2


def test_sfm_refuses_too_few_images(tmp_path):
    (tmp_path / "imgs").mkdir()
    with pytest.raises(SatSplatError, match="at least 3 images"):
        run_sfm(tmp_path / "imgs", tmp_path / "out")
    with pytest.raises(SatSplatError, match="image folder not found"):
        run_sfm(tmp_path / "nope", tmp_path / "out")


def _images(folder, sizes):
    import cv2

    folder.mkdir()
    rng = np.random.default_rng(0)
    for k, (w, h) in enumerate(sizes):
        cv2.imwrite(str(folder / f"f{k}.png"), (rng.random((h, w, 3)) * 255).astype(np.uint8))
    return folder


@pytest.mark.parametrize("extra, message", [
    ([], "differ in size: 3 are 64x48, f3.png is 80x48"),
    (["--camera-params", "50,50,100,24"], None),
    (["--priors", "PRIORS"], "not among the images"),
    (["--intrinsics", "INTR"], "are for 320x240 images but the images are 64x48"),
])
def test_sfm_bad_input_is_one_line_exit_2(tmp_path, capsys, extra, message):
    sizes = [(64, 48)] * 3 + ([(80, 48)] if message and "differ" in message else [])
    images = _images(tmp_path / "imgs", sizes)
    (tmp_path / "p.csv").write_text("other.png,0,0,0,1\n")
    (tmp_path / "k.json").write_text('{"fx": 300, "fy": 300, "cx": 160, "cy": 120, "width": 320, "height": 240}')
    extra = [{"PRIORS": str(tmp_path / "p.csv"), "INTR": str(tmp_path / "k.json")}.get(e, e) for e in extra]
    rc = cli_main(["sfm", "--images", str(images), "--out", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert (message or "principal point") in err[0]
    assert not (tmp_path / "out" / "sparse").exists()
