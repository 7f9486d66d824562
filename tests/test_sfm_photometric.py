"""Photometric pose refinement (``poses.sfm_photometric``): the correction moves the Gaussians
exactly as the corrected camera would see them; poses perturbed by ~1 deg / a few % of the orbit
come back towards the truth that rendered the images; bad input is one clear error."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from conftest import orbit_cameras
from _train_scene import ground_truth, make_scene
from satsplat_addon.cli import main as cli_main
from satsplat_addon.errors import SatSplatError
from satsplat_addon.poses import load_poses
from satsplat_addon.poses.sfm_photometric import (PASS_SMOOTH_FACTOR, PhotometricOptions, corrected_camera,
                                                  moved_gaussians, orbit_basis, pass_smoothing_matrix,
                                                  photometric_options, pose_rate_multiplier, refine_poses)
from satsplat_addon.poses.sfm_report import SfmReport
from satsplat_addon.poses.types import PoseSet
from satsplat_addon.render import render


def _rodrigues(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _errors(cams, truth):
    """(centre errors as % of the true centres' RMS spread, rotation errors deg) after a least-squares
    similarity (Umeyama), written apart from the project's report code."""
    src = np.array([c.center for c in cams])
    dst = np.array([c.center for c in truth])
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = np.trace(np.diag(S) @ D) / (a ** 2).sum(1).mean()
    spread = np.sqrt((b ** 2).sum(1).mean())
    centre = np.linalg.norm(s * src @ R.T + mu_d - s * R @ mu_s - dst, axis=1) / spread * 100
    rot = [np.degrees(np.arccos(np.clip((np.trace(t.R @ (c.R @ R.T).T) - 1) / 2, -1, 1))) for c, t in zip(cams, truth)]
    return centre, np.array(rot)


def test_a_correction_moves_the_gaussians_as_the_corrected_camera_sees_them():
    gt = ground_truth(n=200)
    cam = orbit_cameras(1, radius=4.5, width=48, height=36, f=43.0)[0]
    centre, extent = np.array([0.1, -0.2, 0.05]), 3.0
    w, b = np.array([0.02, -0.015, 0.01]), np.array([0.004, 0.003, -0.006])
    with torch.no_grad():
        moved = moved_gaussians(gt, torch.tensor(w, dtype=torch.float32), torch.tensor(b, dtype=torch.float32),
                                torch.tensor(centre, dtype=torch.float32), extent)
        a = render(moved, cam, backend="torch").rgb
        ref = render(gt, corrected_camera(cam, w, b, centre, extent), backend="torch").rgb
        plain = render(gt, cam, backend="torch").rgb
    assert (a - plain).abs().max() > 0.05  # the correction is visible ...
    assert (a - ref).abs().max() < 2e-3  # ... and is the corrected camera's image


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder, _ = make_scene(tmp_path_factory.mktemp("photometric") / "truth", views=32, width=48, height=36,
                           points=400, point_noise=0.005)
    return folder


def _perturbed(truth: PoseSet, deg: float, pct: float, seed: int = 1) -> PoseSet:
    rng = np.random.default_rng(seed)
    spread = np.sqrt(((truth.centers() - truth.centers().mean(0)) ** 2).sum(1).mean())
    cams = []
    for c in truth.cameras:
        R = _rodrigues(rng.normal(size=3), np.radians(deg)) @ c.R
        C = c.center + rng.normal(size=3) / np.sqrt(3) * pct / 100 * spread
        cams.append(replace(c, R=R, t=-R @ C))
    return PoseSet(cams, truth.source, truth.image_dir, truth.points_xyz, truth.points_rgb)


@pytest.mark.slow
def test_refinement_brings_perturbed_poses_back_towards_the_truth(scene):
    """32 views at 48x36 perturbed by 1 deg / 2 % (1.2 deg, 1.5 % after the alignment); measured
    after 1,000 steps with the default rates and ramp: 0.65 deg, 1.1 % (about 40 s on 2 shared
    cores, minutes under load). The scene is a cloud of 400 small Gaussians, not a solid body, so
    its "silhouette" is speckle and the silhouette terms are left at the trainer's own (with them:
    2.3 deg, 3.7 %)."""
    truth = load_poses(scene)
    start = _perturbed(truth, deg=1.0, pct=2.0)
    c0, r0 = _errors(start.cameras, truth.cameras)
    opts = PhotometricOptions(iterations=1000, warmup=200, silhouette_weight=None, threads=2,
                              train=dict(densify_from=100, densify_until=400, densify_every=100,
                                         opacity_reset_every=0, sh_degree=0, feature_lr=0.01, opacity_lr=0.05))
    res = refine_poses(start, options=opts)
    c1, r1 = _errors(res.cameras, truth.cameras)
    assert len(res.cameras) == len(truth.cameras)
    assert [c.name for c in res.cameras] == [c.name for c in start.cameras]
    assert np.median(r1) < 0.75 * np.median(r0), (np.median(r0), np.median(r1))
    assert np.median(c1) < 0.85 * np.median(c0), (np.median(c0), np.median(c1))
    assert res.log["losses"] and res.seconds > 0


def test_two_rounds_are_one_round_then_another_from_its_poses(scene):
    """A round trains a new model from the last round's poses: two rounds give exactly what two
    separate refinements give, one after the other; the log and the monitor count on."""
    truth = load_poses(scene)
    start = _perturbed(truth, deg=1.0, pct=2.0)
    kw = dict(iterations=24, warmup=8, threads=1, silhouette_weight=1.0, train=dict(sh_degree=0))
    steps = []
    both = refine_poses(start, options=PhotometricOptions(rounds=2, **kw), monitor=lambda s, c: steps.append(s),
                        monitor_every=8)
    first = refine_poses(start, options=PhotometricOptions(**kw))
    again = PoseSet(first.cameras, start.source, start.image_dir, start.points_xyz, start.points_rgb)
    second = refine_poses(again, options=PhotometricOptions(**kw))
    for a, b in zip(both.cameras, second.cameras):
        assert a.same_as(b, atol=1e-9)
    assert not first.cameras[0].same_as(second.cameras[0], atol=1e-9)  # the second round moved them again
    assert [r["round"] for r in both.log["rounds"]] == [1, 2] and both.log["losses"][-1][0] == 48
    assert steps == [16, 24, 40, 48]
    # the corrections reported are from the input poses, over both rounds
    angle = np.degrees(np.arccos(np.clip((np.trace(both.cameras[3].R @ start.cameras[3].R.T) - 1) / 2, -1, 1)))
    assert both.rotation_deg[3] == pytest.approx(angle, abs=1e-9)
    with pytest.raises(SatSplatError, match="rounds"):
        PhotometricOptions(rounds=0).check()


def test_the_pose_rates_ramp_up_from_zero_then_decay_log_linearly():
    """The schedule against the formula written out: 1000 steps, 200 warm-up, ramp over the first
    quarter of the 800 pose steps, decay to a tenth."""
    opts = PhotometricOptions(iterations=1000, warmup=200, rate_ramp=0.25, lr_final_mult=0.1)
    for step, want in [(200, 0.0), (300, 0.1 ** 0.125 * 0.5), (400, 0.1 ** 0.25), (600, 0.1 ** 0.5),
                       (1000, 0.1), (100, 0.0)]:
        assert pose_rate_multiplier(step, opts) == pytest.approx(want, rel=1e-12, abs=1e-15), step
    flat = replace(opts, rate_ramp=0.0)
    assert pose_rate_multiplier(201, flat) == pytest.approx(0.1 ** (1 / 800), rel=1e-12)
    with pytest.raises(SatSplatError, match="rate_ramp"):
        replace(opts, rate_ramp=1.5).check()


def test_a_cameras_first_pose_step_is_the_scheduled_rate(scene):
    """Adam's first step is the rate in every coordinate whatever the gradient's size (the reason
    for the ramp): each camera moved once, by sqrt(3) x rate x the multiplier of its step."""
    truth = load_poses(scene)
    opts = PhotometricOptions(iterations=18, warmup=8, rotation_lr=1e-2, translation_lr=1e-2, rate_ramp=0.5,
                              remove_mean=False, threads=1, train=dict(sh_degree=0))
    res = refine_poses(_perturbed(truth, deg=1.0, pct=2.0), options=opts)
    moved = np.sort(res.rotation_deg[res.rotation_deg > 1e-4])  # the rest: rounding only
    want = np.sort([np.degrees(np.sqrt(3) * 1e-2 * pose_rate_multiplier(s, opts)) for s in range(9, 19)])
    assert len(moved) == 10  # one camera per pose step (32 views, 10 steps)
    assert moved == pytest.approx(want, rel=1e-4)


def test_orbit_modes_are_the_textbook_harmonics_and_cosines():
    """Closed orbit: cos, sin(2 pi k i / n); arc: the DCT-II cosines cos(pi k (i + 1/2) / n), k >= 1.
    Each sums to zero over the images and they are orthogonal with norm n / 2 (discrete Fourier
    orthogonality), so they neither move the mean correction nor each other's share."""
    n = 84
    closed, arc = orbit_basis(n, 3, closed=True), orbit_basis(n, 3, closed=False)
    assert closed.shape == arc.shape == (n, 6) and orbit_basis(n, 0).shape == (n, 0)
    for i in (0, 17, 83):
        for k in (1, 2, 3):
            assert closed[i, k - 1] == pytest.approx(np.cos(2 * np.pi * k * i / n), abs=1e-12)
            assert closed[i, k + 2] == pytest.approx(np.sin(2 * np.pi * k * i / n), abs=1e-12)
        for k in range(1, 7):
            assert arc[i, k - 1] == pytest.approx(np.cos(np.pi * k * (i + 0.5) / n), abs=1e-12)
    for B in (closed, arc):
        assert np.abs(B.sum(0)).max() < 1e-9
        assert B.T @ B == pytest.approx(n / 2 * np.eye(6), abs=1e-9)
    with pytest.raises(SatSplatError, match="orbit_modes"):
        PhotometricOptions(orbit_modes=-1).check()


def _axis_angle(A):
    """The rotation vector of a rotation matrix (Rodrigues' formula inverted; angles well below pi)."""
    angle = np.arccos(np.clip((np.trace(A) - 1) / 2, -1, 1))
    axis = np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    return axis * (angle / (2 * np.sin(angle)) if angle > 1e-12 else 0.5)


def test_orbit_modes_move_every_camera_along_the_orbit_by_their_scheduled_rate(scene):
    """One pose step with two orbit modes: the camera rendered moves by its own step and its share
    of the modes, every other camera by its share only. Read back from the cameras (A = R^T R'),
    the others' rotations are the basis times one (4, 3) coefficient matrix whose entries all moved
    by Adam's first step: the rate x mode_rate x the step's multiplier; the translations alike."""
    truth = load_poses(scene)
    opts = PhotometricOptions(iterations=9, warmup=8, rotation_lr=1e-2, translation_lr=1e-2, rate_ramp=0.0,
                              orbit_modes=2, mode_rate=0.5, remove_mean=False, threads=1, train=dict(sh_degree=0))
    start = _perturbed(truth, deg=1.0, pct=2.0)
    res = refine_poses(start, options=opts)
    W = np.array([_axis_angle(a.R.T @ b.R) for a, b in zip(start.cameras, res.cameras)])
    B = orbit_basis(len(W), 2)
    fit = np.linalg.lstsq(B, W, rcond=None)[0]
    alone = int(np.argmax(np.linalg.norm(W - B @ fit, axis=1)))  # the one rendered: its own step as well
    rest = np.arange(len(W)) != alone
    M = np.linalg.lstsq(B[rest], W[rest], rcond=None)[0]
    assert np.abs(W[rest] - B[rest] @ M).max() < 1e-6
    step = 1e-2 * 0.5 * pose_rate_multiplier(9, opts)
    assert np.abs(M) == pytest.approx(np.full((4, 3), step), rel=1e-3)
    own = W[alone] - B[alone] @ M
    assert np.abs(own) == pytest.approx(np.full(3, 1e-2 * pose_rate_multiplier(9, opts)), rel=1e-3)
    # the translations alike: t' = t + R (c - A c + e b), so b = (R^T (t' - t) - c + A c) / e
    c, e = np.array(res.log["centre"]), res.log["extent"]
    T = np.array([(a.R.T @ (b.t - a.t) - c + (a.R.T @ b.R) @ c) / e for a, b in zip(start.cameras, res.cameras)])
    Mb = np.linalg.lstsq(B[rest], T[rest], rcond=None)[0]
    assert np.abs(T[rest] - B[rest] @ Mb).max() < 1e-5
    assert np.abs(Mb) == pytest.approx(np.full((4, 3), step), rel=1e-2)


def test_the_pass_smoothing_is_the_gaussian_of_the_orbit_order_whatever_the_cameras_order():
    """Cameras listed out of their orbit's order: entry (i, j) is the weight exp(-k^2 / 2 sigma^2) of
    their distance k along the orbit (the names' order, wrapping round a closed orbit), cut at 3 sigma
    and renormalised per row."""
    names = [f"frame_{i:03d}.png" for i in range(20)]
    perm = np.random.default_rng(3).permutation(20)
    shuffled = [names[i] for i in perm]
    sigma = 1.5
    K = pass_smoothing_matrix(shuffled, sigma, closed=True)
    for a in range(20):
        k = (perm - perm[a] + 10) % 20 - 10  # signed distance along the closed orbit
        w = np.where(np.abs(k) <= 5, np.exp(-0.5 * (k / sigma) ** 2), 0.0)
        np.testing.assert_allclose(K[a], w / w.sum(), atol=1e-12)
    arc = pass_smoothing_matrix(shuffled, sigma, closed=False)
    first = int(np.argmin(perm))  # frame 0: neighbours on one side only
    k = perm - perm[first]
    w = np.where((k >= 0) & (k <= 5), np.exp(-0.5 * (k / sigma) ** 2), 0.0)
    np.testing.assert_allclose(arc[first], w / w.sum(), atol=1e-12)


def test_each_pass_over_the_views_smooths_the_corrections_changes_along_the_orbit(scene):
    """With pass smoothing the refinement is the same as without it until the last pose step of the
    first pass (one per view), where every camera's correction becomes the Gaussian average of its
    neighbours' along the orbit: read back from the cameras, W_smoothed = K W_plain for rotations and
    translations, with K in the cameras' own (shuffled) order."""
    truth = load_poses(scene)
    start = _perturbed(truth, deg=1.0, pct=2.0)
    perm = np.random.default_rng(4).permutation(len(start.cameras))
    start = PoseSet([start.cameras[i] for i in perm], start.source, start.image_dir, start.points_xyz,
                    start.points_rgb)
    n = len(start.cameras)
    kw = dict(iterations=8 + n, warmup=8, rate_ramp=0.0, remove_mean=False, threads=1, silhouette_weight=None,
              train=dict(sh_degree=0))
    plain = refine_poses(start, options=PhotometricOptions(**kw))
    smooth = refine_poses(start, options=PhotometricOptions(pass_smooth_frames=1.5, **kw))

    def read_back(res):
        c, e = np.array(res.log["centre"]), res.log["extent"]
        W = np.array([_axis_angle(a.R.T @ b.R) for a, b in zip(start.cameras, res.cameras)])
        T = np.array([(a.R.T @ (b.t - a.t) - c + (a.R.T @ b.R) @ c) / e for a, b in zip(start.cameras, res.cameras)])
        return W, T

    (W0, T0), (W1, T1) = read_back(plain), read_back(smooth)
    assert np.abs(W0).max() > 1e-3  # the plain run moved the cameras
    K = pass_smoothing_matrix([c.name for c in start.cameras], 1.5, closed=True)
    np.testing.assert_allclose(W1, K @ W0, atol=1e-6)
    np.testing.assert_allclose(T1, K @ T0, atol=1e-5)
    assert np.abs(W1 - W0).max() > 1e-4  # and the smoothing changed them
    assert photometric_options(30, smooth=2.0).pass_smooth_frames == PASS_SMOOTH_FACTOR * 2.0
    assert photometric_options(30, smooth=2.0, pass_smooth=0.0).pass_smooth_frames == 0.0
    with pytest.raises(SatSplatError, match="pass_smooth_frames"):
        PhotometricOptions(pass_smooth_frames=-1.0).check()


def test_bad_input_is_one_clear_error(scene, tmp_path):
    truth = load_poses(scene)
    no_images = PoseSet(truth.cameras, truth.source, tmp_path / "missing", truth.points_xyz, truth.points_rgb)
    with pytest.raises(SatSplatError, match="image folder"):
        refine_poses(no_images, options=PhotometricOptions(iterations=2, warmup=1))
    with pytest.raises(SatSplatError, match="warm-up"):
        refine_poses(truth, options=PhotometricOptions(iterations=10, warmup=10))
    with pytest.raises(SatSplatError, match="positive"):
        refine_poses(truth, options=PhotometricOptions(iterations=10, warmup=1, rotation_lr=0.0))
    with pytest.raises(SatSplatError, match="PoseSet"):
        refine_poses(list(truth.cameras), options=PhotometricOptions(iterations=10, warmup=1))
    assert cli_main(["sfm", "--images", str(scene / "images"), "--out", str(tmp_path / "o"),
                     "--refine-photometric", "-3"]) == 2


def test_the_silhouette_weight_sets_both_alpha_terms_of_the_trainer():
    cfg = PhotometricOptions(iterations=30, warmup=10, silhouette_weight=0.7).train_config()
    assert (cfg.void_alpha_weight, cfg.cover_alpha_weight, cfg.iterations, cfg.test_every) == (0.7, 0.7, 30, 0)
    cfg = PhotometricOptions(iterations=30, warmup=10, silhouette_weight=1.0,
                             train={"cover_alpha_weight": 0.0}).train_config()
    assert (cfg.void_alpha_weight, cfg.cover_alpha_weight) == (1.0, 0.0)  # an explicit override wins
    cfg = PhotometricOptions(iterations=30, warmup=10).train_config()
    assert (cfg.void_alpha_weight, cfg.cover_alpha_weight) == (1.0, 1.0)  # the default: 1
    cfg = PhotometricOptions(iterations=30, warmup=10, silhouette_weight=None).train_config()
    assert (cfg.void_alpha_weight, cfg.cover_alpha_weight) == (0.1, 0.0)  # None: the trainer's own
    with pytest.raises(SatSplatError, match="silhouette_weight"):
        PhotometricOptions(iterations=30, warmup=10, silhouette_weight=-1.0).check()


def test_the_report_says_the_refinement_ran_and_the_errors_before():
    rep = SfmReport(images=3, registered=3, unregistered=[], models=[3], points=10, mean_reprojection_error_px=0.5,
                    track_length_mean=3.0, track_length_median=3.0, track_length_max=3, seconds=1.0, settings={},
                    photometric={"iterations": 900, "warmup": 300, "seconds": 12.0, "gaussians": 5000,
                                 "correction_deg_median": 0.2, "correction_deg_max": 0.5,
                                 "errors_before": {"centre_median_pct": 0.52, "centre_max_pct": 1.9,
                                                   "rotation_median_deg": 0.43, "rotation_max_deg": 1.14}})
    text = rep.summary()
    assert "photometric pose refinement: 900 steps through" in text
    assert "before it: centre error median 0.52 % / max 1.90 %, rotation median 0.43 deg" in text
    assert '"photometric"' in rep.to_json()
    rep.photometric.update(rate=0.01, silhouette_weight=1.0, rounds=2)
    assert ("photometric pose refinement: 900 steps x 2 rounds at rate 0.01, silhouette weight 1 through"
            in rep.summary())
    rep.photometric.update(modes=3)
    assert "900 steps x 2 rounds, 3 orbit modes at rate 0.01, silhouette weight 1 through" in rep.summary()
    rep.photometric.update(modes=0, smooth_frames=2.0)
    assert "900 steps x 2 rounds, corrections smoothed over 2 frames at rate 0.01" in rep.summary()
    rep.photometric.update(pass_smooth_frames=4.0)
    assert "corrections smoothed over 2 frames (4 during the rounds) at rate 0.01" in rep.summary()
    rep.photometric.update(smooth_frames=0.0)
    assert "x 2 rounds, each pass's changes smoothed over 4 frames at rate 0.01" in rep.summary()


def test_the_summary_suggests_the_bend_setting_only_for_a_weakly_closed_loop():
    def summary(mapping, photometric=None):
        return SfmReport(images=84, registered=84, unregistered=[], models=[84], points=9000,
                         mean_reprojection_error_px=0.5, track_length_mean=4.0, track_length_median=3.0,
                         track_length_max=29, seconds=60.0, settings={}, mapping=mapping,
                         photometric=photometric).summary()

    loop = {"closed": True, "common_tracks": 40, "inliers": 14, "scale": 1.003, "rotation_deg": 1.08}
    assert "loop closed on only 14 inlier tracks" in summary({"loop_closure": loop})
    assert "--refine-photometric 3000 --photometric-rounds 2 reduces such a bend" in summary({"loop_closure": loop})
    strong = dict(loop, common_tracks=716, inliers=445)
    assert "note:" not in summary({"loop_closure": strong})
    assert "placed by constant motion, so the orbit may be bent" in summary(
        {"loop_closure": strong, "predicted_registrations": [43, 44]})
    ran = {"iterations": 3000, "warmup": 1000, "seconds": 300.0, "gaussians": 40000, "correction_deg_median": 1.0,
           "correction_deg_max": 3.0}
    # refined in one round: a second one is suggested; in two, nothing more
    assert "a second round (--photometric-rounds 2) may take out more" in summary({"loop_closure": loop}, ran)
    assert "note:" not in summary({"loop_closure": loop}, dict(ran, rounds=2))
    assert "note:" not in summary({"loop_closure": strong}, ran)


def test_sfm_writes_the_refined_poses_and_reports_the_errors_before(scene, tmp_path):
    import shutil

    from satsplat_addon.io.progress import Cancelled
    from satsplat_addon.poses.sfm import (PHOTOMETRIC_STEPS, STEPS, SfmOptions, SfmResult, _photometric_progress,
                                          _refine_photometric, progress_steps)

    out = tmp_path / "out"
    shutil.copytree(scene, out)
    truth = load_poses(scene)
    start = _perturbed(truth, deg=1.0, pct=2.0)
    from satsplat_addon.poses import write_colmap_text

    write_colmap_text(out / "sparse" / "0", start.cameras, start.points_xyz, start.points_rgb)
    got = load_poses(out / "sparse" / "0")
    result = SfmResult(got, len(got.cameras), len(got.cameras), (), len(got.points_xyz), out)
    opts = SfmOptions(refine_photometric=30, threads=2, photometric_rate=5e-3, photometric_silhouette=0.5,
                      photometric_rounds=2, photometric_modes=2)
    opts.check()
    names = [c.name for c in got.cameras]
    total = progress_steps(opts)
    assert total == STEPS + PHOTOMETRIC_STEPS and progress_steps(SfmOptions()) == STEPS
    seen = []
    refined, info = _refine_photometric(result, out, out / "images", names, opts, truth,
                                        _photometric_progress(lambda done, of: seen.append((done, of)), total))
    # 2 rounds of 30 steps: after the mapping's 3 steps, each new percent of the 60, once
    assert seen == [(STEPS - 1 + p, total) for p in sorted({k * PHOTOMETRIC_STEPS // 60 for k in range(1, 61)})]
    assert seen[-1] == (total - 1, total)  # the report is the last step
    assert info["iterations"] == 30 and info["warmup"] == 10 and info["seconds"] > 0
    assert info["rate"] == 5e-3 and info["silhouette_weight"] == 0.5 and info["rounds"] == 2 and info["modes"] == 2
    c0, r0 = _errors(got.cameras, truth.cameras)
    assert info["errors_before"]["rotation_median_deg"] == pytest.approx(np.median(r0), rel=1e-6)
    assert info["errors_before"]["centre_median_pct"] == pytest.approx(np.median(c0), rel=1e-6)
    written = load_poses(out / "sparse" / "0")
    assert [c.name for c in written.cameras] == [c.name for c in got.cameras]
    moved = max(np.linalg.norm(a.center - b.center) for a, b in zip(written.cameras, got.cameras))
    assert moved > 0 and len(written.points_xyz) == len(got.points_xyz)
    assert refined.poses.cameras[0].same_as(written.cameras[0], atol=1e-6)
    assert load_poses(out / "transforms.json").cameras[0].same_as(written.cameras[0], atol=1e-5)
    with pytest.raises(SatSplatError, match="refine-photometric"):
        SfmOptions(refine_photometric=-1).check()
    # False from the callback (Esc in Blender) stops the refinement half way
    stop = _photometric_progress(lambda done, of: done < STEPS - 1 + PHOTOMETRIC_STEPS // 2, total)
    with pytest.raises(Cancelled, match="cancelled at step 30 of 60"):
        _refine_photometric(result, out, out / "images", names, opts, truth, stop)


def test_the_photometric_flags_reach_the_options_and_bad_values_exit_2(tmp_path, capsys):
    from satsplat_addon.cli import build_parser
    from satsplat_addon.cli.sfm import options_from_args
    from satsplat_addon.poses.sfm import SfmOptions

    base = ["sfm", "--images", str(tmp_path), "--out", str(tmp_path / "o"), "--refine-photometric", "30"]
    opts = options_from_args(build_parser().parse_args(base))
    assert (opts.photometric_rate, opts.photometric_silhouette, opts.photometric_rounds,
            opts.photometric_modes, opts.photometric_smooth) == (1e-2, 1.0, 1, 0, None)
    opts = options_from_args(build_parser().parse_args(base + ["--photometric-rate", "0.003",
                                                               "--photometric-silhouette", "0.5",
                                                               "--photometric-rounds", "2",
                                                               "--photometric-modes", "3", "--open",
                                                               "--photometric-smooth", "0"]))
    assert (opts.photometric_rate, opts.photometric_silhouette, opts.photometric_rounds,
            opts.photometric_modes, opts.photometric_smooth) == (0.003, 0.5, 2, 3, 0.0)
    popts = photometric_options(30, modes=opts.photometric_modes, closed=opts.closed, smooth=opts.photometric_smooth)
    assert (popts.orbit_modes, popts.closed, popts.smooth_frames, popts.pass_smooth_frames) == (3, False, 0.0, 0.0)
    for bad in ({"photometric_rate": 0.0}, {"photometric_rate": 0.5}, {"photometric_silhouette": -1.0},
                {"photometric_rounds": 0}, {"photometric_modes": -1}, {"photometric_modes": 21},
                {"photometric_smooth": -1.0}, {"photometric_smooth": 51.0}):
        with pytest.raises(SatSplatError, match="--photometric-"):
            SfmOptions(**bad).check()
    capsys.readouterr()
    assert cli_main(base + ["--photometric-rate", "0"]) == 2
    assert "--photometric-rate" in capsys.readouterr().err
