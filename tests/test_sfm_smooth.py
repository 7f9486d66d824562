"""The orbit path's smoothness prior (``poses.sfm_smooth``) against independent references: central
finite differences of its residuals (float64), the divided differences of polynomials written out,
a constant angular velocity, a similarity of the whole model, scipy's rotation vectors; the windows
enumerated by hand; in the bundle adjustment, a camera its observations hardly place pulled back to
a smooth path while a well-observed orbit stays where its observations put it; the CLI flag; and the
smoothing of a refinement's corrections against its Gaussian weights written out and a filter's
response to a harmonic."""

import numpy as np
import pytest

from test_sfm_parts import pose_errors, synthetic_orbit


def _random_poses(n, seed):
    from satsplat_addon.poses.sfm_geometry import so3_exp

    rng = np.random.default_rng(seed)
    return so3_exp(rng.normal(size=(n, 3)) * 0.5), rng.normal(size=(n, 3)) * 3.0


def test_windows_step_over_unregistered_frames_and_wrap_round_a_closed_orbit():
    from satsplat_addon.poses.sfm_smooth import orbit_windows

    reg = np.ones(8, bool)
    reg[3] = False
    w, t = orbit_windows(reg, closed=False, max_span=4, size=4)
    np.testing.assert_array_equal(w, [[0, 1, 2, 4], [1, 2, 4, 5], [2, 4, 5, 6], [4, 5, 6, 7]])
    np.testing.assert_array_equal(t, w)
    w, t = orbit_windows(reg, closed=False, max_span=3, size=4)  # no window may step over frame 3
    np.testing.assert_array_equal(w, [[4, 5, 6, 7]])
    w, t = orbit_windows(reg, closed=True, max_span=3, size=4)
    np.testing.assert_array_equal(w, [[4, 5, 6, 7], [5, 6, 7, 0], [6, 7, 0, 1], [7, 0, 1, 2]])
    np.testing.assert_array_equal(t, [[4, 5, 6, 7], [5, 6, 7, 8], [6, 7, 8, 9], [7, 8, 9, 10]])
    w, t = orbit_windows(reg, closed=True, max_span=5, size=6)  # six frames: only those without the gap
    np.testing.assert_array_equal(w, [[4, 5, 6, 7, 0, 1], [5, 6, 7, 0, 1, 2]])
    np.testing.assert_array_equal(t, [[4, 5, 6, 7, 8, 9], [5, 6, 7, 8, 9, 10]])
    w, t = orbit_windows(reg, closed=True, max_span=6, size=6)
    np.testing.assert_array_equal(w, [[0, 1, 2, 4, 5, 6], [1, 2, 4, 5, 6, 7], [2, 4, 5, 6, 7, 0], [4, 5, 6, 7, 0, 1],
                                      [5, 6, 7, 0, 1, 2], [6, 7, 0, 1, 2, 4], [7, 0, 1, 2, 4, 5]])
    np.testing.assert_array_equal(t[-1], [7, 8, 9, 10, 12, 13])
    # a chain whose loop is not closed: no window runs across its end (here frame 5 -> frame 6)
    w, t = orbit_windows(np.ones(8, bool), closed=True, size=4, seam=5)
    np.testing.assert_array_equal(w, [[6, 7, 0, 1], [7, 0, 1, 2], [0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]])
    np.testing.assert_array_equal(t, [[6, 7, 8, 9], [7, 8, 9, 10], [8, 9, 10, 11], [9, 10, 11, 12],
                                      [10, 11, 12, 13]])
    assert orbit_windows(np.ones(3, bool), closed=True, size=4)[0].shape == (0, 4)


@pytest.mark.parametrize("size", [4, 6])
def test_jacobian_matches_central_differences(size):
    from satsplat_addon.poses.sfm_geometry import so3_exp
    from satsplat_addon.poses.sfm_smooth import orbit_windows, smooth_jacobian, smooth_residuals

    n = 11
    R, C = _random_poses(n, 0)
    reg = np.ones(n, bool)
    reg[[3, 8]] = False
    w, t = orbit_windows(reg, closed=True, max_span=size + 2, size=size)
    assert (np.diff(t, axis=1) > 1).any()  # divided differences included
    r, J = smooth_jacobian(R, C, w, t, 0.05, 0.004)
    np.testing.assert_allclose(r, smooth_residuals(R, C, w, t, 0.05, 0.004).ravel())
    h = 1e-6
    Jn = np.zeros_like(J)
    for i in range(n):
        for k in range(6):
            d = np.zeros((n, 6))
            d[i, k] = h
            plus = smooth_residuals(so3_exp(d[:, :3]) @ R, C + d[:, 3:], w, t, 0.05, 0.004)
            minus = smooth_residuals(so3_exp(-d[:, :3]) @ R, C - d[:, 3:], w, t, 0.05, 0.004)
            Jn[:, 6 * i + k] = (plus - minus).ravel() / (2 * h)
    assert np.abs(J - Jn).max() < 1e-6 * np.abs(J).max()
    assert not J[:, 6 * 3:6 * 4].any() and not J[:, 6 * 8:6 * 9].any()  # the unregistered frames


@pytest.mark.parametrize("size", [4, 6])
def test_centres_divided_differences_of_polynomials(size):
    from math import factorial

    from satsplat_addon.poses.sfm_smooth import orbit_windows, smooth_residuals

    n = 14
    reg = np.ones(n, bool)
    reg[[4, 9]] = False
    w, t = orbit_windows(reg, closed=False, max_span=size + 1, size=size)
    assert (np.diff(t, axis=1) > 1).any()
    R = np.tile(np.eye(3), (n, 1, 1))
    s = np.arange(float(n)) / 3.0  # positions are frame indices: s = index / 3
    u, v = np.array([1.0, 2.0, -0.5]), np.array([0.3, -1.0, 2.0])
    # a path of degree size - 2: every difference of order size - 1 is zero, with or without gaps
    low = 5.0 + s[:, None] * u + s[:, None] ** (size - 2) * v
    np.testing.assert_allclose(smooth_residuals(R, low, w, t, 0.1, 0.01)[:, 3:], 0.0, atol=1e-9)
    # index^(size-1) v: the divided difference is v, times (size-1)! for the unit-spacing stencil, over sigma L
    k = np.arange(float(n))
    top = k[:, None] ** (size - 1) * v
    a, b = w[:, 0], w[:, 1]
    L = np.sqrt(np.mean(((top[b] - top[a]) ** 2).sum(1) / (t[:, 1] - t[:, 0]) ** 2))
    np.testing.assert_allclose(smooth_residuals(R, top, w, t, 0.1, 0.01)[:, 3:],
                               np.tile(factorial(size - 1) * v / (0.1 * L), (len(w), 1)), rtol=1e-7)


def test_centres_third_difference_is_the_binomial_stencil():
    from satsplat_addon.poses.sfm_smooth import orbit_windows, smooth_residuals

    R = np.tile(np.eye(3), (12, 1, 1))
    wu, tu = orbit_windows(np.ones(12, bool), closed=False, size=4)
    C = np.random.default_rng(1).normal(size=(12, 3))
    Lu = np.sqrt(np.mean(((C[1:] - C[:-1]) ** 2).sum(1)[:9]))
    want = (C[3:] - 3 * C[2:-1] + 3 * C[1:-2] - C[:-3]) / (0.1 * Lu)
    np.testing.assert_allclose(smooth_residuals(R, C, wu, tu, 0.1, 0.01)[:, 3:], want)


def test_rotations_constant_angular_velocity_costs_nothing_and_a_kink_does():
    from satsplat_addon.poses.sfm_geometry import so3_exp
    from satsplat_addon.poses.sfm_smooth import orbit_windows, smooth_residuals

    n = 10
    reg = np.ones(n, bool)
    reg[5] = False
    w, t = orbit_windows(reg, closed=False, max_span=5, size=4)
    omega = np.radians([3.0, -1.0, 2.0])
    R0 = so3_exp(np.array([0.2, 0.1, -0.3]))
    R = np.array([so3_exp(k * omega) @ R0 for k in range(n)])
    C = np.arange(n)[:, None] * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(smooth_residuals(R, C, w, t, 0.1, np.radians(0.25))[:, :3], 0.0, atol=1e-9)
    w6, t6 = orbit_windows(reg, closed=False, max_span=7, size=6)
    np.testing.assert_allclose(smooth_residuals(R, C, w6, t6, 0.1, np.radians(0.25))[:, :3], 0.0, atol=1e-9)
    # a turn of 2 deg about the same axis added from frame 7 on: the window (3, 4, 6, 7) sees it in its
    # last step, weighted by the second divided difference of the velocities at the steps' midpoints
    # 3.5, 5, 6.5
    Rk = R.copy()
    Rk[7:] = so3_exp(np.radians(2.0) * omega / np.linalg.norm(omega)) @ Rk[7:]
    r = smooth_residuals(Rk, C, w, t, 0.1, np.radians(0.25))[:, :3]
    last = np.nonzero(w[:, 3] == 7)[0]
    np.testing.assert_array_equal(w[last], [[3, 4, 6, 7]])
    got = np.degrees(np.linalg.norm(r[last[0]]) * np.radians(0.25))
    assert got == pytest.approx(2.0 * 2.0 / ((6.5 - 3.5) * (6.5 - 5.0)), rel=1e-9)
    assert np.abs(r[w[:, 3] < 7]).max() < 1e-9


def test_residuals_are_unchanged_by_a_similarity_of_the_model():
    from satsplat_addon.poses.sfm_geometry import so3_exp
    from satsplat_addon.poses.sfm_smooth import orbit_windows, smooth_residuals

    R, C = _random_poses(9, 2)
    w, t = orbit_windows(np.ones(9, bool), closed=True)
    Q = so3_exp(np.array([0.4, -1.1, 0.7]))
    s, u = 3.7, np.array([10.0, -2.0, 5.0])
    r0 = smooth_residuals(R, C, w, t, 0.1, 0.01)
    r1 = smooth_residuals(R @ Q.T, s * C @ Q.T + u, w, t, 0.1, 0.01)
    np.testing.assert_allclose(np.linalg.norm(r1[:, :3], axis=1), np.linalg.norm(r0[:, :3], axis=1), rtol=1e-9)
    np.testing.assert_allclose(r1[:, 3:], r0[:, 3:] @ Q.T, rtol=1e-9, atol=1e-9)


def test_bundle_adjustment_prior_places_a_weakly_seen_camera_and_leaves_a_well_seen_orbit():
    from satsplat_addon.poses.sfm_geometry import bundle_adjust, so3_exp
    from satsplat_addon.poses.sfm_smooth import orbit_windows, path_sigmas

    n = 24
    cams, K, X, track, frame, xy = synthetic_orbit(n, points=400, noise=0.3, seed=4)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    w, t = orbit_windows(np.ones(n, bool), closed=True)
    smooth = (w, t, *path_sigmas(R0, w, t, 1.0))
    # well seen: started at the truth, the prior moves the orbit by a tiny fraction of its spread (this
    # orbit, 15 deg a frame with a wobble three times a turn, is rougher than any measured one)
    R, C, _, _ = bundle_adjust(K, R0, C0, X, frame, track, xy, iterations=30, fixed=[0])
    Rs, Cs, _, _ = bundle_adjust(K, R0, C0, X, frame, track, xy, iterations=30, fixed=[0], smooth=smooth)
    plain, rot_plain = pose_errors(R, C, R0, C0)
    prior, rot_prior = pose_errors(Rs, Cs, R0, C0)
    assert prior.max() < plain.max() + 0.1 and rot_prior.max() < rot_plain.max() + 0.05
    # weakly seen: camera 9 keeps 6 observations of close points, and starts 3 deg and 5 % of a step off
    obs9 = np.nonzero(frame == 9)[0]
    near = obs9[np.argsort(np.linalg.norm(xy[obs9] - xy[obs9].mean(0), axis=1))[:6]]
    keep = (frame != 9) | np.isin(np.arange(len(frame)), near)
    rng = np.random.default_rng(7)
    xw = xy.copy()
    xw[near] += rng.normal(0, 1.0, (len(near), 2))  # and those few are noisy
    Rp, Cp = R0.copy(), C0.copy()
    Rp[9] = so3_exp(np.radians([2.0, -1.5, 1.5])) @ R0[9]
    Cp[9] = C0[9] + 0.05 * np.linalg.norm(C0[10] - C0[9]) * np.array([1.0, 1.0, -1.0])
    others = [k for k in range(n) if k != 9]
    R, C, _, _ = bundle_adjust(K, Rp, Cp, X, frame[keep], track[keep], xw[keep], iterations=40, fixed=others)
    Rs, Cs, _, _ = bundle_adjust(K, Rp, Cp, X, frame[keep], track[keep], xw[keep], iterations=40, fixed=others,
                                 smooth=smooth)
    err = lambda R_, C_: (np.linalg.norm(C_[9] - C0[9]),
                          np.degrees(np.arccos(np.clip((np.trace(R_[9] @ R0[9].T) - 1) / 2, -1, 1))))
    (c_plain, r_plain), (c_prior, r_prior) = err(R, C), err(Rs, Cs)
    assert r_prior < 0.5 * r_plain and c_prior < 0.5 * c_plain, (r_plain, r_prior, c_plain, c_prior)
    np.testing.assert_array_equal(np.delete(Cs, 9, 0), np.delete(Cp, 9, 0))  # the fixed cameras stay


def test_bundle_adjustment_with_an_empty_prior_is_the_plain_one():
    from satsplat_addon.poses.sfm_geometry import bundle_adjust

    cams, K, X, track, frame, xy = synthetic_orbit(12, points=200, noise=0.2, seed=1)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    Cp = C0 + 0.01
    a = bundle_adjust(K, R0, Cp, X, frame, track, xy, iterations=5, fixed=[0])
    b = bundle_adjust(K, R0, Cp, X, frame, track, xy, iterations=5, fixed=[0],
                      smooth=(np.zeros((0, 4), np.int64), np.zeros((0, 4)), 0.1, 0.01))
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(x, y)


def test_the_path_smoothing_flag_reaches_the_options_and_bad_values_exit_2(tmp_path, capsys):
    from satsplat_addon.cli import build_parser, main
    from satsplat_addon.cli.sfm import options_from_args
    from satsplat_addon.errors import SatSplatError
    from satsplat_addon.poses.sfm import SfmOptions, _settings

    base = ["sfm", "--images", str(tmp_path), "--out", str(tmp_path / "o")]
    assert options_from_args(build_parser().parse_args(base)).path_smoothing == 1.0
    opts = options_from_args(build_parser().parse_args(base + ["--path-smoothing", "0"]))
    assert opts.path_smoothing == 0.0
    assert _settings(opts, None, False, "orbit")["path_smoothing"] == 0.0
    assert "path_smoothing" not in _settings(opts, None, False, "incremental")
    for bad in (-1.0, 101.0, float("nan")):
        with pytest.raises(SatSplatError, match="--path-smoothing"):
            SfmOptions(path_smoothing=bad).check()
    # the photometric refinement smooths its corrections (2 frames) only after the orbit mapper's smooth path,
    # whose errors are smooth along the orbit; elsewhere (or when asked) not
    from satsplat_addon.poses.sfm_inputs import parse_camera_params

    K = parse_camera_params("300,300,160,120")
    assert SfmOptions(intrinsics=K).resolved_photometric_smooth() == 2.0
    assert SfmOptions(intrinsics=K, path_smoothing=0.0).resolved_photometric_smooth() == 0.0
    assert SfmOptions().resolved_photometric_smooth() == 0.0  # no intrinsics: pycolmap's mapper
    assert SfmOptions(intrinsics=K, photometric_smooth=0.5).resolved_photometric_smooth() == 0.5
    capsys.readouterr()
    assert main(base + ["--path-smoothing", "-1"]) == 2
    assert "--path-smoothing" in capsys.readouterr().err


def test_relative_log_matches_scipy_from_zero_to_half_a_turn():
    from scipy.spatial.transform import Rotation

    from satsplat_addon.poses.sfm_smooth import relative_log

    rng = np.random.default_rng(3)
    axes = rng.normal(size=(400, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0], np.geomspace(1e-9, 3.1, 399)])
    w = axes * angles[:, None]
    Q = Rotation.from_rotvec(w).as_matrix()
    np.testing.assert_allclose(relative_log(Q), w, atol=1e-12)


def _cams_on_circle(n, seed=0):
    from satsplat_addon.cameras import Camera, look_at_rotation

    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        c = np.array([10 * np.cos(a), 10 * np.sin(a), 1.0])
        R = look_at_rotation(c, np.zeros(3), np.array([0.0, 0.0, 1.0]))
        out.append(Camera.from_center(R, c, like=Camera(300, 300, 160, 120, 320, 240), name=f"f{i:02d}.png"))
    return out


def _corrected(cams, q, d):
    from satsplat_addon.cameras import Camera
    from satsplat_addon.poses.sfm_geometry import so3_exp

    return [Camera.from_center(c.R @ so3_exp(q[i]), c.center + d[i], like=c, name=c.name) for i, c in enumerate(cams)]


@pytest.mark.parametrize("closed", [True, False])
def test_smoothed_corrections_are_the_gaussian_average_of_the_neighbours(closed):
    from satsplat_addon.poses.sfm_smooth import relative_log, smooth_corrections

    n, sigma = 16, 1.5
    before = _cams_on_circle(n)
    rng = np.random.default_rng(5)
    q, d = rng.normal(0, 0.01, (n, 3)), rng.normal(0, 0.1, (n, 3))
    got = smooth_corrections(before, _corrected(before, q, d), sigma, closed)
    # written out: weights exp(-k^2 / 2 sigma^2) for |k| <= 3 sigma (5 here), wrapped or cut at the ends
    for i in (0, 7, n - 1):
        ks = np.arange(i - 5, i + 6)
        w = np.exp(-0.5 * ((ks - i) / sigma) ** 2)
        if closed:
            ks = ks % n
        else:
            w, ks = w[(ks >= 0) & (ks < n)], ks[(ks >= 0) & (ks < n)]
        w /= w.sum()
        np.testing.assert_allclose(got[i].center - before[i].center, w @ d[ks], atol=1e-12)
        np.testing.assert_allclose(relative_log(before[i].R.T @ got[i].R), w @ q[ks], atol=1e-12)
        assert got[i].name == before[i].name


def test_smoothing_keeps_a_smooth_correction_and_takes_out_jitter():
    from satsplat_addon.poses.sfm_smooth import relative_log, smooth_corrections

    n = 40
    before = _cams_on_circle(n)
    k = np.arange(n)
    bend = np.stack([0.02 * np.cos(2 * np.pi * k / n), 0.01 * np.sin(2 * np.pi * k / n), 0.0 * k], 1)
    jitter = 0.01 * (-1.0) ** k[:, None] * np.array([1.0, -1.0, 0.5])
    got = smooth_corrections(before, _corrected(before, bend + jitter, 10 * (bend + jitter)), 2.0, True)
    q = np.array([relative_log(b.R.T @ g.R) for b, g in zip(before, got)])
    d = np.array([g.center - b.center for b, g in zip(before, got)])
    # a filter's response to a harmonic: one turn of the orbit a period keeps sum_k g_k cos(2 pi k / 40) /
    # sum_k g_k (95 %, about exp(-(2 pi 2 / 40)^2 / 2)); a frame-to-frame sign flip, sum_k g_k (-1)^k / sum_k g_k,
    # under 1e-3 with the kernel cut at 3 sigma, goes
    ks = np.arange(-6, 7)
    g = np.exp(-0.5 * (ks / 2.0) ** 2)
    keep = (g * np.cos(2 * np.pi * ks / n)).sum() / g.sum()
    flip = abs((g * (-1.0) ** ks).sum()) / g.sum()
    assert abs(keep - np.exp(-0.5 * (2 * np.pi * 2.0 / n) ** 2)) < 0.01 and flip < 1e-3
    np.testing.assert_allclose(q, keep * bend, atol=0.011 * flip + 1e-9)
    np.testing.assert_allclose(d, 10 * keep * bend, atol=0.11 * flip + 1e-9)
    same = smooth_corrections(before, _corrected(before, bend, bend), 0.0, True)
    np.testing.assert_allclose([c.center for c in same], [c.center for c in _corrected(before, bend, bend)])
    with pytest.raises(ValueError, match="same images"):
        smooth_corrections(before, _corrected(before, bend, bend)[::-1], 2.0, True)
