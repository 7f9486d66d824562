"""Compiled inner loops of the orbit mapper's geometry (:mod:`.sfm_geometry`).

For :func:`.sfm_geometry.bundle_adjust`: the normal equations of one Levenberg-Marquardt step,
block by block, the Schur complement that eliminates the points and the points' back-substitution,
as loops over the observations (numba); for :func:`.sfm_geometry.triangulate`: the per-track DLT
systems and the per-track maxima and sums (numpy's ``ufunc.at``, slow). The arithmetic is the one
``bundle_adjust`` documents (its tests hold it to the optimum of constructed orbits, and
``tests/test_sfm_geometry_kernels.py`` to a dense brute-force Jacobian). numpy's batched products of
2x3 and 6x3 matrices and their temporaries were the mapper's largest cost (a profile of the default
scene: 24 of its 72 s in the adjustment's own array lines); these loops allocate nothing per
observation.

Conventions as in :mod:`.sfm_geometry`: ``R`` world-to-camera rotations, ``C`` centres, the camera
increment ``(w, dc)``: a left rotation increment ``exp(w) R`` and a centre step. ``fid`` maps a
camera to its index among the free cameras (-1: fixed).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def normal_blocks(fx, fy, cx, cy, R, C, X, cam, pt, xy, whiten, use_whiten, s2, fid, nf):
    """The blocks of ``J^T W J`` and ``J^T W r`` for Cauchy IRLS weights ``W`` at the current state.

    Returns ``V`` (points, 3, 3), ``gp`` (points, 3), ``U`` (nf, 6, 6), ``gc`` (nf, 6) and ``Wb``
    (observations, 6, 3): the camera-point block of every observation in a free camera (zero
    for the others). An observation behind its camera (depth <= 1e-9) gets no weight."""
    no = cam.shape[0]
    npt = X.shape[0]
    V = np.zeros((npt, 3, 3))
    gp = np.zeros((npt, 3))
    U = np.zeros((nf, 6, 6))
    gc = np.zeros((nf, 6))
    Wb = np.zeros((no, 6, 3))
    Pj = np.zeros((2, 3))
    Jp = np.zeros((2, 3))
    Jc = np.zeros((2, 6))
    r = np.zeros(2)
    for o in range(no):
        c, p = cam[o], pt[o]
        d0, d1, d2 = X[p, 0] - C[c, 0], X[p, 1] - C[c, 1], X[p, 2] - C[c, 2]
        x0 = R[c, 0, 0] * d0 + R[c, 0, 1] * d1 + R[c, 0, 2] * d2
        x1 = R[c, 1, 0] * d0 + R[c, 1, 1] * d1 + R[c, 1, 2] * d2
        x2 = R[c, 2, 0] * d0 + R[c, 2, 1] * d1 + R[c, 2, 2] * d2
        if not x2 > 1e-9:
            continue
        u0 = fx * x0 / x2 + cx - xy[o, 0]
        u1 = fy * x1 / x2 + cy - xy[o, 1]
        a00, a01, a10, a11 = 1.0, 0.0, 0.0, 1.0
        if use_whiten:
            a00, a01, a10, a11 = whiten[o, 0, 0], whiten[o, 0, 1], whiten[o, 1, 0], whiten[o, 1, 1]
        r[0] = a00 * u0 + a01 * u1
        r[1] = a10 * u0 + a11 * u1
        w = 1.0 / (1.0 + (r[0] * r[0] + r[1] * r[1]) / s2)
        # d pixel / d camera-frame point, whitened
        p00, p02 = fx / x2, -fx * x0 / (x2 * x2)
        p11, p12 = fy / x2, -fy * x1 / (x2 * x2)
        Pj[0, 0], Pj[0, 1], Pj[0, 2] = a00 * p00, a01 * p11, a00 * p02 + a01 * p12
        Pj[1, 0], Pj[1, 1], Pj[1, 2] = a10 * p00, a11 * p11, a10 * p02 + a11 * p12
        for i in range(2):  # d residual / d point = Pj R
            for j in range(3):
                Jp[i, j] = Pj[i, 0] * R[c, 0, j] + Pj[i, 1] * R[c, 1, j] + Pj[i, 2] * R[c, 2, j]
        for a in range(3):
            gp[p, a] += w * (Jp[0, a] * r[0] + Jp[1, a] * r[1])
            for b in range(3):
                V[p, a, b] += w * (Jp[0, a] * Jp[0, b] + Jp[1, a] * Jp[1, b])
        f = fid[c]
        if f < 0:
            continue
        for i in range(2):  # rotation increment: d xc = -[xc]x w (Pj times -skew(xc)); centre: -Jp
            Jc[i, 0] = Pj[i, 2] * x1 - Pj[i, 1] * x2
            Jc[i, 1] = Pj[i, 0] * x2 - Pj[i, 2] * x0
            Jc[i, 2] = Pj[i, 1] * x0 - Pj[i, 0] * x1
            Jc[i, 3], Jc[i, 4], Jc[i, 5] = -Jp[i, 0], -Jp[i, 1], -Jp[i, 2]
        for a in range(6):
            gc[f, a] += w * (Jc[0, a] * r[0] + Jc[1, a] * r[1])
            for b in range(6):
                U[f, a, b] += w * (Jc[0, a] * Jc[0, b] + Jc[1, a] * Jc[1, b])
            for b in range(3):
                Wb[o, a, b] = w * (Jc[0, a] * Jp[0, b] + Jc[1, a] * Jp[1, b])
    return V, gp, U, gc, Wb


@njit(cache=True)
def _inv3(A, out):
    """``out = A^-1`` for a 3x3 matrix (the adjugate over the determinant)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    inv = 1.0 / det
    out[0, 0] = c00 * inv
    out[1, 0] = c01 * inv
    out[2, 0] = c02 * inv
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) * inv
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) * inv
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) * inv
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) * inv
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) * inv
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) * inv


@njit(cache=True)
def reduced_system(V, gp, U, gc, Wb, lam, start, order, obs_fid, nf):
    """The damped camera system after eliminating the points: ``S dc = rhs`` (6 nf unknowns), and
    ``Vi`` (points, 3, 3), the inverses of the damped point blocks.

    Damping: every block's diagonal times ``1 + lam`` (and 1e-12 on the points' diagonal).
    ``order[start[p]:start[p + 1]]`` are the observations of point ``p`` in free cameras,
    ``obs_fid`` their free-camera index."""
    npt = V.shape[0]
    Vi = np.zeros((npt, 3, 3))
    S = np.zeros((6 * nf, 6 * nf))
    rhs = np.zeros(6 * nf)
    for f in range(nf):
        for a in range(6):
            rhs[6 * f + a] = -gc[f, a]
            for b in range(6):
                S[6 * f + a, 6 * f + b] = U[f, a, b]
            S[6 * f + a, 6 * f + a] += lam * U[f, a, a]
    A = np.zeros((3, 3))
    Y = np.zeros((6, 3))
    for p in range(npt):
        for a in range(3):
            for b in range(3):
                A[a, b] = V[p, a, b]
            A[a, a] += lam * V[p, a, a] + 1e-12
        _inv3(A, Vi[p])
        v = Vi[p]
        g0 = v[0, 0] * gp[p, 0] + v[0, 1] * gp[p, 1] + v[0, 2] * gp[p, 2]
        g1 = v[1, 0] * gp[p, 0] + v[1, 1] * gp[p, 1] + v[1, 2] * gp[p, 2]
        g2 = v[2, 0] * gp[p, 0] + v[2, 1] * gp[p, 1] + v[2, 2] * gp[p, 2]
        for ka in range(start[p], start[p + 1]):
            oa = order[ka]
            fa = obs_fid[ka]
            for i in range(6):  # Y = Wb_a Vi
                for j in range(3):
                    Y[i, j] = Wb[oa, i, 0] * v[0, j] + Wb[oa, i, 1] * v[1, j] + Wb[oa, i, 2] * v[2, j]
                rhs[6 * fa + i] += Wb[oa, i, 0] * g0 + Wb[oa, i, 1] * g1 + Wb[oa, i, 2] * g2
            for kb in range(start[p], start[p + 1]):
                ob = order[kb]
                fb = obs_fid[kb]
                for i in range(6):
                    for j in range(6):
                        S[6 * fa + i, 6 * fb + j] -= (Y[i, 0] * Wb[ob, j, 0] + Y[i, 1] * Wb[ob, j, 1]
                                                      + Y[i, 2] * Wb[ob, j, 2])
    return S, rhs, Vi


@njit(cache=True)
def point_step(Vi, gp, Wb, dcf, start, order, obs_fid):
    """The points' step given the cameras' ``dcf`` (nf, 6): ``-Vi (gp + sum_a Wb_a^T dc_a)``."""
    npt = Vi.shape[0]
    dp = np.zeros((npt, 3))
    b = np.zeros(3)
    for p in range(npt):
        b[0], b[1], b[2] = gp[p, 0], gp[p, 1], gp[p, 2]
        for k in range(start[p], start[p + 1]):
            o, f = order[k], obs_fid[k]
            for j in range(3):
                s = 0.0
                for i in range(6):
                    s += Wb[o, i, j] * dcf[f, i]
                b[j] += s
        for j in range(3):
            dp[p, j] = -(Vi[p, j, 0] * b[0] + Vi[p, j, 1] * b[1] + Vi[p, j, 2] * b[2])
    return dp


@njit(cache=True)
def dlt_systems(nrm, R, t, track, frame, obs, n_tracks):
    """Per track the 4x4 DLT normal matrix ``sum r r^T`` over its observations ``obs`` (each gives
    two rows ``r``, the normalised coordinates' cross product with the projection matrix ``[R | t]``,
    scaled to unit length), and the count of observations."""
    M = np.zeros((n_tracks, 4, 4))
    cnt = np.zeros(n_tracks, np.int64)
    row = np.zeros(4)
    for k in obs:
        f, tr = frame[k], track[k]
        cnt[tr] += 1
        for axis in range(2):
            u = nrm[k, axis]
            s = 0.0
            for j in range(3):
                row[j] = u * R[f, 2, j] - R[f, axis, j]
                s += row[j] * row[j]
            row[3] = u * t[f, 2] - t[f, axis]
            s += row[3] * row[3]
            s = np.sqrt(s)
            for j in range(4):
                row[j] /= s
            for a in range(4):
                for b in range(4):
                    M[tr, a, b] += row[a] * row[b]
    return M, cnt


@njit(cache=True)
def segment_max(index, values, n, initial):
    """``out[i] = max(initial, values[k] for index[k] == i)``."""
    out = np.full(n, initial)
    for k in range(index.shape[0]):
        if values[k] > out[index[k]]:
            out[index[k]] = values[k]
    return out


@njit(cache=True)
def segment_sum_rows(index, values, n):
    """``out[i] = sum of values[k] (rows) for index[k] == i``, in the order of ``k``."""
    out = np.zeros((n, values.shape[1]))
    for k in range(index.shape[0]):
        for j in range(values.shape[1]):
            out[index[k], j] += values[k, j]
    return out
