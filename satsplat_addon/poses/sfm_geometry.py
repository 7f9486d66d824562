"""Multi-view geometry for the orbit mapper: triangulation of many tracks at once and a sparse
Levenberg-Marquardt bundle adjustment with one fixed, shared pinhole camera, vectorised in numpy,
the loops over observations compiled (:mod:`.geometry_kernels`).

Conventions: world-to-camera rotations ``R`` (N, 3, 3) and translations ``t`` (N, 3) (OpenCV axes,
``x_cam = R X + t``), or centres ``C`` (``t = -R C``); pixels in the COLMAP convention (the image's
top-left corner at 0, 0); observations as parallel arrays ``track`` / ``frame`` (ints) and ``xy``
(N, 2).

- :func:`triangulate`: the linear (DLT) point of every track from its observations in the frames
  given, then per-track rejection of the worst observation while any exceeds ``thr_px`` (a few
  rounds), a positive depth in every kept view and a minimum triangulation angle.
- :func:`bundle_adjust`: cameras (rotation as a left increment, centre) and points, Cauchy loss
  by iteratively reweighted least squares, the points eliminated by the Schur complement (the
  reduced camera system is dense: 6 unknowns per camera, a few hundred cameras at most). Cameras
  named in ``fixed`` do not move; the gauge of a free model is held by damping and by fixing one
  camera (the scale of a model without fixed cameras drifts only along its null direction).
"""

from __future__ import annotations

import numpy as np


def centres(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return -np.einsum("nji,nj->ni", R, t)


def project(K: np.ndarray, R: np.ndarray, t: np.ndarray, X: np.ndarray, frame: np.ndarray):
    """Pixels (N, 2) and depths (N,) of points ``X`` (N, 3) in frames ``frame`` (N,)."""
    Xc = np.einsum("nij,nj->ni", R[frame], X) + t[frame]
    z = Xc[:, 2]
    safe = np.where(np.abs(z) < 1e-12, 1e-12, z)
    uv = Xc[:, :2] / safe[:, None] * (K[0, 0], K[1, 1]) + (K[0, 2], K[1, 2])
    return uv, z


def reprojection_errors(K, R, t, X, frame, xy, whiten=None):
    """Per observation: the reprojection error (px; with ``whiten`` (N, 2, 2) the norm of the
    whitened residual, see :func:`bundle_adjust`) and the depth."""
    uv, z = project(K, R, t, X, frame)
    r = uv - xy
    if whiten is not None:
        r = np.einsum("nij,nj->ni", whiten, r)
    return np.linalg.norm(r, axis=1), z


def triangulate(K: np.ndarray, R: np.ndarray, t: np.ndarray, track: np.ndarray, frame: np.ndarray, xy: np.ndarray,
                use: np.ndarray, n_tracks: int, thr_px: float = 2.0, min_angle_deg: float = 1.5, rounds: int = 3,
                whiten: np.ndarray | None = None):
    """Triangulate every track from its observations with ``use`` set.

    Returns ``X`` (n_tracks, 3), ``ok`` (n_tracks,) and ``kept`` (len(track),): the observations
    the point was triangulated from (a subset of ``use``), each within ``thr_px`` of the point's
    projection, in front of the camera. A track is ``ok`` with at least two kept observations
    whose rays meet at ``min_angle_deg`` or more. With ``whiten`` (len(track), 2, 2) the errors
    compared with ``thr_px`` are whitened (:func:`reprojection_errors`); the point is the DLT's.
    """
    from . import geometry_kernels as gk  # numba: here, so that the module's small helpers load without it

    Ki = np.linalg.inv(K)
    nrm = np.ascontiguousarray(xy @ Ki[:2, :2].T + Ki[:2, 2])
    R, t = np.ascontiguousarray(R, np.float64), np.ascontiguousarray(t, np.float64)
    track, frame = np.asarray(track, np.int64), np.asarray(frame, np.int64)
    idx = np.nonzero(use)[0]
    active = np.ones(len(idx), bool)
    X = np.zeros((n_tracks, 3))
    okt = np.zeros(n_tracks, bool)
    changed = np.ones(n_tracks, bool)  # tracks whose observations changed since their last solve
    for it in range(rounds + 1):
        ii = idx[active]
        M, cnt = gk.dlt_systems(nrm, R, t, track, frame, ii, n_tracks)
        X[changed] = 0.0
        okt[changed] = False
        two = np.nonzero(changed & (cnt >= 2))[0]
        _, V = np.linalg.eigh(M[two])
        Xh = V[:, :, 0]
        good = np.abs(Xh[:, 3]) > 1e-12
        X[two[good]] = Xh[good, :3] / Xh[good, 3:4]
        okt[two[good]] = True
        e, z = reprojection_errors(K, R, t, X[track[idx]], frame[idx], xy[idx],
                                   None if whiten is None else whiten[idx])
        bad = active & (~okt[track[idx]] | (z <= 0) | (e > thr_px))
        if not bad.any():
            break
        if it == rounds:  # last round: every offender goes
            active &= ~bad
            continue
        # otherwise only each track's worst offender: one bad observation must not condemn the rest
        score = np.where(bad, e + np.where(z <= 0, 1e6, 0.0), -1.0)
        worst = gk.segment_max(track[idx], score, n_tracks, -1.0)
        drop = bad & (score >= worst[track[idx]])
        active &= ~drop
        changed[:] = False
        changed[track[idx[drop]]] = True
    ii = idx[active]
    cnt = np.bincount(track[ii], minlength=n_tracks)
    C = centres(R, t)
    ray = X[track[ii]] - C[frame[ii]]
    ray /= np.linalg.norm(ray, axis=1, keepdims=True) + 1e-12
    mean = gk.segment_sum_rows(track[ii], ray, n_tracks)
    mean /= np.linalg.norm(mean, axis=1, keepdims=True) + 1e-12
    half = gk.segment_max(track[ii], np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", ray, mean[track[ii]]), -1, 1))),
                          n_tracks, 0.0)
    ok = okt & (cnt >= 2) & (2.0 * half >= min_angle_deg)
    kept = np.zeros(len(track), bool)
    kept[ii] = ok[track[ii]]
    return X, ok, kept


def _skew(v: np.ndarray) -> np.ndarray:
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def so3_exp(w: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    Kx = _skew(w / np.maximum(th[..., 0], 1e-12))
    return np.eye(3) + np.sin(th) * Kx + (1.0 - np.cos(th)) * Kx @ Kx


def rotation_angle_deg(A: np.ndarray, B: np.ndarray) -> float:
    """The angle in degrees of the rotation taking ``B`` to ``A`` (3x3 rotation matrices)."""
    return float(np.degrees(np.arccos(np.clip((np.trace(A @ B.T) - 1.0) / 2.0, -1.0, 1.0))))


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of rotation matrices (..., 3, 3) (angles below pi)."""
    from scipy.spatial.transform import Rotation

    shape = R.shape[:-2]
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(*shape, 3)


def bundle_adjust(K: np.ndarray, R: np.ndarray, C: np.ndarray, X: np.ndarray, cam: np.ndarray, pt: np.ndarray,
                  xy: np.ndarray, *, loss_scale: float = 1.0, iterations: int = 20, fixed=(),
                  tolerance: float = 1e-6, whiten: np.ndarray | None = None,
                  prior: tuple | None = None, smooth: tuple | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Refine rotations ``R`` (n, 3, 3), centres ``C`` (n, 3) and points ``X`` (p, 3) from observations
    ``xy`` of point ``pt`` in camera ``cam``; returns new arrays and a summary (cost before / after,
    iterations). Cameras without observations, and those in ``fixed``, stay where they are.
    ``whiten`` (N, 2, 2), per observation: the pixel residual is multiplied by it before the loss (the
    square root of the observation's information matrix, in units of 1/px: the identity for an
    isotropic 1 px error; see :func:`edge_whitening`); None: the identity for all.
    ``prior`` ``(cameras, R0, C0, sigma_rad, sigma_centre)``: a Gaussian prior on those (free) cameras'
    poses, ``0.5 |log(R R0^T)|^2 / sigma_rad^2 + 0.5 |C - C0|^2 / sigma_centre^2`` added to the cost
    (in the pixel cost's units: a prior of sigma_rad counts like a 1 px residual).
    ``smooth`` ``(windows, times, sigma_step, sigma_rad)``: the smoothness prior of :mod:`.sfm_smooth`
    on the path through the cameras' windows (m, q) of consecutive frames at positions ``times``
    (m, q) along the orbit (:func:`.sfm_smooth.orbit_windows`), ``0.5 |r|^2`` added to the cost in
    the same units (a difference of ``sigma_step`` steps, or ``sigma_rad``, counts like a 1 px
    residual)."""
    from . import geometry_kernels as gk
    from .sfm_smooth import smooth_jacobian, smooth_residuals

    R, C, X = R.copy(), C.copy(), X.copy()
    Wr = None if whiten is None else np.asarray(whiten, np.float64)
    nc, npt, no = len(R), len(X), len(cam)
    summary = {"observations": int(no), "points": int(npt), "iterations": 0}
    fx, fy = K[0, 0], K[1, 1]
    s2 = float(loss_scale) ** 2
    free = np.zeros(nc, bool)
    free[np.unique(cam)] = True
    free[np.asarray(list(fixed), dtype=np.int64)] = False
    nf = int(free.sum())
    if no == 0:
        summary.update(initial_cost=0.0, final_cost=0.0)
        return R, C, X, summary
    fid = np.full(nc, -1)
    fid[free] = np.arange(nf)
    # the observations in free cameras grouped by point (stable): the pairs the Schur complement sums
    fo = np.nonzero(free[cam])[0]
    by_pt = fo[np.argsort(pt[fo], kind="stable")]
    pt_start = np.searchsorted(pt[by_pt], np.arange(npt + 1))
    by_pt_fid = fid[cam[by_pt]]
    whiten_arg = Wr if Wr is not None else np.zeros((1, 2, 2))
    cam_i, pt_i = np.asarray(cam, np.int64), np.asarray(pt, np.int64)
    xy = np.asarray(xy, np.float64)

    def residual(R, C, X):
        xc = np.einsum("nij,nj->ni", R[cam], X[pt] - C[cam])
        z = xc[:, 2]
        safe = np.where(z > 1e-12, z, 1e-12)
        r = np.stack([fx * xc[:, 0] / safe + K[0, 2], fy * xc[:, 1] / safe + K[1, 2]], 1) - xy
        if Wr is not None:
            r = np.einsum("nij,nj->ni", Wr, r)
        return r, xc

    if prior is not None:
        pc, R0, C0, sig_r, sig_c = prior
        pc = np.asarray(pc, np.int64)
        keep = free[pc]
        pc, R0, C0 = pc[keep], np.asarray(R0)[keep], np.asarray(C0)[keep]
        prior_w = np.r_[np.full(3, 1.0 / sig_r ** 2), np.full(3, 1.0 / sig_c ** 2)]

    def prior_residual(R, C):
        return np.concatenate([so3_log(R[pc] @ np.swapaxes(R0, 1, 2)), C[pc] - C0], 1)

    if smooth is not None:
        sw, st, sig_step, sig_rot = smooth
        sw, st = np.atleast_2d(np.asarray(sw, np.int64)), np.atleast_2d(np.asarray(st, np.float64))
        if not len(sw):
            smooth = None
        cols = (6 * np.nonzero(free)[0][:, None] + np.arange(6)).ravel()

    def cost(R, C, X):
        r, xc = residual(R, C, X)
        c = 0.5 * s2 * np.log1p((r ** 2).sum(1) / s2).sum() + 1e6 * (xc[:, 2] <= 1e-12).sum()
        if prior is not None and len(pc):
            c += 0.5 * (prior_residual(R, C) ** 2 * prior_w).sum()
        if smooth is not None:
            c += 0.5 * (smooth_residuals(R, C, sw, st, sig_step, sig_rot) ** 2).sum()
        return c

    cur = cost(R, C, X)
    summary["initial_cost"] = float(cur)
    lam = 1e-3
    for it in range(iterations):
        V, gp, U, gc, Wb = gk.normal_blocks(fx, fy, K[0, 2], K[1, 2], R, C, X, cam_i, pt_i, xy, whiten_arg,
                                            Wr is not None, s2, fid, nf)
        if prior is not None and len(pc):
            U[fid[pc]] += np.diag(prior_w)
            gc[fid[pc]] += prior_residual(R, C) * prior_w
        if smooth is not None:
            rs, Js = smooth_jacobian(R, C, sw, st, sig_step, sig_rot)
            Js = Js[:, cols]
            Hs, gs = Js.T @ Js, Js.T @ rs
        improved = False
        for _ in range(10):
            S, rhs, Vi = gk.reduced_system(V, gp, U, gc, Wb, lam, pt_start, by_pt, by_pt_fid, nf)
            if smooth is not None:
                S += Hs
                rhs -= gs
            if nf:
                try:
                    dcf = np.linalg.solve(S, rhs).reshape(nf, 6)
                except np.linalg.LinAlgError:
                    lam *= 10.0
                    continue
            else:
                dcf = np.zeros((0, 6))
            dc = np.zeros((nc, 6))
            dc[free] = dcf
            dp = gk.point_step(Vi, gp, Wb, dcf, pt_start, by_pt, by_pt_fid)
            Rn, Cn, Xn = so3_exp(dc[:, :3]) @ R, C + dc[:, 3:], X + dp
            new = cost(Rn, Cn, Xn)
            if new < cur:
                rel = (cur - new) / max(cur, 1e-12)
                R, C, X, cur = Rn, Cn, Xn, new
                lam = max(lam / 3.0, 1e-7)
                improved = True
                break
            lam *= 5.0
        summary["iterations"] = it + 1
        if not improved or rel < tolerance:
            break
    summary["final_cost"] = float(cur)
    return R, C, X, summary
