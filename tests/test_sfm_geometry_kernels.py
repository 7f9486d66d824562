"""The compiled bundle-adjustment and triangulation loops (poses/geometry_kernels.py) against
brute-force references: a dense finite-difference Jacobian and its damped normal equations solved
whole, and numpy's per-track sums."""

import numpy as np

from satsplat_addon.poses import geometry_kernels as gk
from satsplat_addon.poses.sfm_geometry import so3_exp


def _problem(seed=0, n_cam=5, n_pt=12):
    rng = np.random.default_rng(seed)
    K = np.array([[300.0, 0, 160], [0, 310.0, 120], [0, 0, 1]])
    ang = np.linspace(0, 1.2, n_cam)
    C = np.stack([6 * np.sin(ang), 0.3 * rng.normal(size=n_cam), -6 * np.cos(ang)], 1)
    R = []
    for c in C:  # look at the origin
        f = -c / np.linalg.norm(c)
        r = np.cross([0, 1.0, 0], f)
        r /= np.linalg.norm(r)
        R.append(np.stack([r, np.cross(f, r), f]))
    R = np.array(R) @ so3_exp(0.02 * rng.normal(size=(n_cam, 3)))
    X = rng.normal(size=(n_pt, 3))
    cam, pt = np.meshgrid(np.arange(n_cam), np.arange(n_pt), indexing="ij")
    cam, pt = cam.ravel(), pt.ravel()
    keep = rng.random(len(cam)) < 0.8
    cam, pt = cam[keep], pt[keep]
    xc = np.einsum("nij,nj->ni", R[cam], X[pt] - C[cam])
    xy = xc[:, :2] / xc[:, 2:] * (K[0, 0], K[1, 1]) + (K[0, 2], K[1, 2]) + rng.normal(size=(len(cam), 2))
    A = rng.normal(size=(len(cam), 2, 2)) * 0.3 + np.eye(2)
    return K, R, C, X, cam, pt, xy, A


def _residuals(K, R, C, X, cam, pt, xy, A):
    xc = np.einsum("nij,nj->ni", R[cam], X[pt] - C[cam])
    u = xc[:, :2] / xc[:, 2:] * (K[0, 0], K[1, 1]) + (K[0, 2], K[1, 2]) - xy
    return np.einsum("nij,nj->ni", A, u)


def test_schur_step_matches_the_dense_damped_normal_equations():
    K, R, C, X, cam, pt, xy, A = _problem()
    n_cam, n_pt = len(R), len(X)
    fixed = 0
    free = [c for c in range(n_cam) if c != fixed]
    fid = np.full(n_cam, -1)
    fid[free] = np.arange(len(free))
    nf, s2, lam = len(free), 4.0, 0.3

    # dense reference: unknowns (w, dc) per free camera, then X per point; central differences
    def unpack(v):
        Rn, Cn = R.copy(), C.copy()
        for k, c in enumerate(free):
            Rn[c] = so3_exp(v[6 * k:6 * k + 3]) @ R[c]
            Cn[c] = C[c] + v[6 * k + 3:6 * k + 6]
        return Rn, Cn, X + v[6 * nf:].reshape(n_pt, 3)

    n = 6 * nf + 3 * n_pt
    r0 = _residuals(K, R, C, X, cam, pt, xy, A).ravel()
    J = np.zeros((len(r0), n))
    h = 1e-6
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (_residuals(K, *unpack(e), cam, pt, xy, A).ravel()
                   - _residuals(K, *unpack(-e), cam, pt, xy, A).ravel()) / (2 * h)
    w = np.repeat(1.0 / (1.0 + (r0.reshape(-1, 2) ** 2).sum(1) / s2), 2)
    H = J.T @ (w[:, None] * J)
    g = J.T @ (w * r0)
    Hd = H + lam * np.diag(np.diag(H))
    step = np.linalg.solve(Hd, -g)

    V, gp, U, gc, Wb = gk.normal_blocks(K[0, 0], K[1, 1], K[0, 2], K[1, 2], R, C, X, cam, pt, xy, A, True, s2,
                                        fid, nf)
    np.testing.assert_allclose(gc.ravel(), g[:6 * nf], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(gp.ravel(), g[6 * nf:], rtol=1e-5, atol=1e-6)
    fo = np.nonzero(fid[cam] >= 0)[0]
    order = fo[np.argsort(pt[fo], kind="stable")]
    start = np.searchsorted(pt[order], np.arange(n_pt + 1))
    S, rhs, Vi = gk.reduced_system(V, gp, U, gc, Wb, lam, start, order, fid[cam[order]], nf)
    dcf = np.linalg.solve(S, rhs)
    dp = gk.point_step(Vi, gp, Wb, dcf.reshape(nf, 6), start, order, fid[cam[order]])
    np.testing.assert_allclose(dcf, step[:6 * nf], rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(dp.ravel(), step[6 * nf:], rtol=1e-4, atol=1e-7)


def test_an_observation_behind_its_camera_gets_no_weight():
    K, R, C, X, cam, pt, xy, A = _problem(seed=1)
    fid = np.arange(len(R))
    base = gk.normal_blocks(K[0, 0], K[1, 1], K[0, 2], K[1, 2], R, C, X, cam, pt, xy, A, True, 1.0, fid, len(R))
    X2 = X.copy()
    p = pt[0]
    X2[p] = 2 * C[cam[0]] - X[p]  # mirrored through the first camera of its first observation: behind it
    moved = gk.normal_blocks(K[0, 0], K[1, 1], K[0, 2], K[1, 2], R, C, X2, cam[:1], pt[:1], xy[:1], A[:1], True,
                             1.0, fid, len(R))
    assert all(np.all(b == 0) for b in moved)
    assert np.any(base[0][p] != 0)


def test_dlt_systems_and_segment_reductions_match_numpy():
    rng = np.random.default_rng(3)
    n_obs, n_tracks = 200, 30
    R = so3_exp(rng.normal(size=(6, 3)))
    t = rng.normal(size=(6, 3))
    track, frame = rng.integers(0, n_tracks, n_obs), rng.integers(0, 6, n_obs)
    nrm = rng.normal(size=(n_obs, 2))
    obs = np.sort(rng.choice(n_obs, 150, replace=False))
    M, cnt = gk.dlt_systems(nrm, R, t, track, frame, obs, n_tracks)
    P = np.concatenate([R[frame], t[frame][:, :, None]], 2)
    ref = np.zeros((n_tracks, 4, 4))
    for k in obs:
        for axis in range(2):
            r = nrm[k, axis] * P[k, 2] - P[k, axis]
            r /= np.linalg.norm(r)
            ref[track[k]] += np.outer(r, r)
    np.testing.assert_allclose(M, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(cnt, np.bincount(track[obs], minlength=n_tracks))
    vals = rng.normal(size=n_obs)
    want = np.full(n_tracks, -0.5)
    np.maximum.at(want, track, vals)
    np.testing.assert_array_equal(gk.segment_max(track, vals, n_tracks, -0.5), want)
    rows = rng.normal(size=(n_obs, 3))
    sums = np.zeros((n_tracks, 3))
    np.add.at(sums, track, rows)
    np.testing.assert_allclose(gk.segment_sum_rows(track, rows, n_tracks), sums, rtol=1e-12, atol=1e-12)
