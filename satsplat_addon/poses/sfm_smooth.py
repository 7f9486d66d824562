"""A smoothness prior on an ordered orbit's camera path, for the bundle adjustment.

The frames of an inspection orbit are samples of a smooth relative trajectory (orbital dynamics,
a steady frame rate). Where the tracks between two neighbouring frames are few (the dark side of
the target, a glint), the adjustment leaves a kink in the path: a few degrees of relative rotation
and a step of the wrong length, and every frame after it shifted. The prior penalises the path's
high differences over windows of ``q`` consecutive registered frames (``SIZE``, 6: fifth
differences), the frame index taken as the time (a steady frame rate):

- centres: the ``(q-1)``-th difference ``sum_j c_j C_j / (sigma_step * L)`` (at unit spacing the
  binomial stencil, ``(-1, 3, -3, 1)`` for ``q = 4``), ``L`` the root-mean-square step over the
  windows' first steps, so that the term is unchanged by the scale of the model (whose scale the
  images do not fix: a prior in absolute units would shrink it);
- rotations: the ``(q-2)``-th difference of the relative rotations ``w_ab = log(R_b R_a^T)`` (per
  frame), ``(w_cd - 2 w_bc + w_ab) / sigma_rad`` for ``q = 4``; ``R_b R_a^T`` does not change
  when the world rotates.

Across an unregistered frame the differences are the divided ones (the same stencils for frames
one apart; a window spans at most ``SPAN`` frames). Both terms are unchanged by a similarity of
the whole model, so the prior does not fight the gauge. A path whose centres are a polynomial of
degree ``q - 2`` in time, turning at a constant rate, costs nothing; a kink's differences are
hundreds of times a smooth orbit's (the widths: :func:`path_sigmas`).

Conventions (those of :func:`.sfm_geometry.bundle_adjust`): world-to-camera rotations updated by a
left increment ``R <- exp(dw) R``, centres by ``C <- C + dc``; a camera's 6 unknowns ordered
``(dw, dc)``.
"""

from __future__ import annotations

import numpy as np


def relative_log(Q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of rotations ``Q`` (..., 3, 3) by the closed form (the angle from
    ``atan2``, exact to rounding from 0 up to near 180 deg, where the antisymmetric part vanishes and
    scipy's conversion is used instead). The path's relative rotations are far below that; a
    batch of them costs a few numpy operations instead of a conversion per call."""
    v = np.stack([Q[..., 2, 1] - Q[..., 1, 2], Q[..., 0, 2] - Q[..., 2, 0], Q[..., 1, 0] - Q[..., 0, 1]], -1)
    s = 0.5 * np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(Q, axis1=-2, axis2=-1) - 1.0)
    th = np.arctan2(s, c)
    safe = np.where(s > 1e-12, s, 1.0)
    w = v * np.where(s > 1e-12, th / (2.0 * safe), 0.5 + th ** 2 / 12.0)[..., None]
    far = th > 3.0
    if np.any(far):
        from .sfm_geometry import so3_log

        w[far] = so3_log(Q[far])
    return w


def so3_left_jacobian_inv(w: np.ndarray) -> np.ndarray:
    """``J_l^{-1}(w)`` (..., 3, 3): ``log(exp(x) exp(w)) = w + J_l^{-1}(w) x + O(|x|^2)``."""
    from .sfm_geometry import _skew

    th = np.linalg.norm(w, axis=-1)[..., None, None]
    W = _skew(w)
    small = th < 1e-6
    ths = np.where(small, 1.0, th)
    coef = np.where(small, 1.0 / 12.0, 1.0 / ths ** 2 - (1.0 + np.cos(ths)) / (2.0 * ths * np.sin(ths)))
    return np.eye(3) - 0.5 * W + coef * W @ W


# The prior's widths at strength 1, for a path that turns delta radians a frame (the median over the
# windows): a centre fifth difference of SIGMA_STEP * delta^4 steps and a rotation one (the fourth
# difference of the relative rotations) of SIGMA_TURN * delta^5 radians, as a smooth path's differences
# scale with its sampling. At the measured orbits' 6.4 deg a frame: 0.022 step and 0.022 deg, 1.6
# times what their true paths (a rate varying by 2x within the orbit) have; a kink where few tracks
# link two frames has 300-3000 times that. Chosen over third, fourth and sixth differences and over 1 and
# 2.5 times the true paths' widths on the four orbits of docs/sfm.md.
SIZE = 6  # frames in a window: fifth differences
SPAN = 7  # a window spans at most this many frames (steps over one unregistered frame)
SIGMA_STEP, SIGMA_TURN = 141.0, 22.0
MIN_TURN = np.radians(0.2)  # delta's floor (a camera that hardly turns)


def path_sigmas(R: np.ndarray, windows: np.ndarray, times: np.ndarray, strength: float) -> tuple[float, float]:
    """``(sigma_step, sigma_rad)`` for the prior of ``strength`` (1: the default; larger is stiffer) on
    windows of ``SIZE`` frames, from the path's own turn per frame (module constants)."""
    if windows.shape[1] != SIZE:
        raise ValueError(f"the widths are for windows of {SIZE} frames, not {windows.shape[1]}")
    a, b = windows[:, 0], windows[:, 1]
    turn = np.linalg.norm(relative_log(R[b] @ np.swapaxes(R[a], 1, 2)), axis=1) / (times[:, 1] - times[:, 0])
    delta = max(float(np.median(turn)), MIN_TURN)
    return SIGMA_STEP * delta ** (SIZE - 2) / strength, SIGMA_TURN * delta ** (SIZE - 1) / strength


def orbit_windows(registered: np.ndarray, closed: bool, max_span: int | None = None, size: int | None = None,
                  seam: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Windows of ``size`` (``SIZE``) consecutive registered frames in the orbit's order, spanning at
    most ``max_span`` (``SPAN``) frames: their frame indices (m, size) and their positions along the
    orbit (m, size), increasing. A window may step over unregistered frames: the differences are then
    the divided ones.

    ``closed``: the windows run on past the last frame to the first (positions past the wrap plus
    the orbit's length), except across ``seam`` (a frame index: no window runs from it to the frame
    after it), the open end of a chain whose loop has not been closed; an open orbit has no wrap."""
    max_span = SPAN if max_span is None else max_span
    size = SIZE if size is None else size
    n = len(registered)
    reg = np.nonzero(np.asarray(registered, bool))[0]
    k = len(reg)
    if k < size:
        return np.zeros((0, size), np.int64), np.zeros((0, size))
    if closed and seam is None:
        idx = (np.arange(k)[:, None] + np.arange(size)) % k
        pos = reg[idx] + n * ((np.arange(k)[:, None] + np.arange(size)) >= k)
    else:
        first = 0 if not closed else (int(seam) + 1) % n  # the chain read from the frame after the seam
        pos_all = np.sort((reg - first) % n) + first
        idx = np.arange(k - size + 1)[:, None] + np.arange(size)
        pos = pos_all[idx]
        keep = pos[:, -1] - pos[:, 0] <= max_span
        return (pos[keep] % n).astype(np.int64), pos[keep].astype(np.float64)
    keep = pos[:, -1] - pos[:, 0] <= max_span
    return reg[idx][keep].astype(np.int64), pos[keep].astype(np.float64)


def _weights(t: np.ndarray) -> np.ndarray:
    """Per row of ``t`` (m, q): the weights of the (q-1)-th divided difference times (q-1)!, which are
    the binomial stencil (-1, 3, -3, 1), (1, -2, 1) at unit spacing."""
    q = t.shape[1]
    w = np.ones_like(t)
    for j in range(q):
        for k in range(q):
            if k != j:
                w[:, j] /= t[:, j] - t[:, k]
    return w * np.prod(np.arange(1, q))


def _scale(C, windows, times):
    a, b = windows[:, 0], windows[:, 1]
    dt = times[:, 1] - times[:, 0]
    return np.sqrt(np.mean(((C[b] - C[a]) ** 2).sum(1) / dt ** 2)), dt


def _rotation_steps(R, windows, times):
    """Per step of the windows: the relative rotation ``Q = R_y R_x^T``, its rotation vector, and the
    weight of the step's velocity in the rotation difference (``wr``, (m, q - 1))."""
    mid = 0.5 * (times[:, 1:] + times[:, :-1])
    wr = _weights(mid) / (times[:, 1:] - times[:, :-1])
    steps = []
    for j in range(windows.shape[1] - 1):
        Q = R[windows[:, j + 1]] @ np.swapaxes(R[windows[:, j]], 1, 2)
        steps.append((Q, relative_log(Q)))
    return steps, wr


def _residuals(C, windows, times, sigma_step, sigma_rad, steps, wr):
    L, _ = _scale(C, windows, times)
    rc = np.einsum("mj,mjk->mk", _weights(times), C[windows]) / (sigma_step * L)
    rr = 0.0
    for j, (_, w) in enumerate(steps):
        rr = rr + wr[:, j:j + 1] * w
    return np.concatenate([rr / sigma_rad, rc], 1)


def smooth_residuals(R: np.ndarray, C: np.ndarray, windows: np.ndarray, times: np.ndarray, sigma_step: float,
                     sigma_rad: float) -> np.ndarray:
    """The prior's residuals ``(m, 6)`` (rotation 3, centre 3 per window) at ``R`` (n, 3, 3), ``C`` (n, 3)."""
    return _residuals(C, windows, times, sigma_step, sigma_rad, *_rotation_steps(R, windows, times))


def smooth_jacobian(R: np.ndarray, C: np.ndarray, windows: np.ndarray, times: np.ndarray, sigma_step: float,
                    sigma_rad: float):
    """The residuals ``r`` (6 m,) and their Jacobian ``J`` (6 m, 6 n) in the cameras' increments
    ``(dw, dc)``; the rotation part to first order through ``J_l^{-1}`` (``R_y R_x^T`` moves by
    ``exp(dw_y) exp(-R_y R_x^T dw_x)``)."""
    n, m = len(R), len(windows)
    steps, wr = _rotation_steps(R, windows, times)
    r = _residuals(C, windows, times, sigma_step, sigma_rad, steps, wr)
    J = np.zeros((m, 6, n, 6))
    rows = np.arange(m)
    for j, (Q, w) in enumerate(steps):  # each relative rotation w_xy depends on dw_y (J_l^-1) and dw_x (-J_l^-1 Q)
        x, y = windows[:, j], windows[:, j + 1]
        Ji = so3_left_jacobian_inv(w) * (wr[:, j] / sigma_rad)[:, None, None]
        J[rows, 0:3, y, 0:3] += Ji  # one (row, frame) pair per row: no repeated index
        J[rows, 0:3, x, 0:3] -= Ji @ Q
    # centres: the stencil over L, and L's own dependence on every step (scale invariance)
    L, dt = _scale(C, windows, times)
    wc = _weights(times)
    for j in range(windows.shape[1]):
        J[rows, 3:6, windows[:, j], 3:6] += (wc[:, j] / (sigma_step * L))[:, None, None] * np.eye(3)
    a, b = windows[:, 0], windows[:, 1]
    dL = np.zeros((n, 3))  # dL / dC
    step = (C[b] - C[a]) / (m * L * dt[:, None] ** 2)
    np.add.at(dL, b, step)
    np.add.at(dL, a, -step)
    J[:, 3:6, :, 3:6] -= (r[:, 3:6] / L)[:, :, None, None] * dL[None, None, :, :]
    return r.reshape(-1), J.reshape(6 * m, 6 * n)


def smoothing_matrix(m: int, sigma_frames: float, closed: bool) -> np.ndarray:
    """(m, m) Gaussian averaging along the orbit, frames in the list's order: row i holds the weights
    ``exp(-k^2 / 2 sigma^2)`` of frame i's neighbours ``i + k``, ``|k| <= 3 sigma`` (``sigma_frames``),
    round the wrap of a ``closed`` orbit (a neighbour met twice counts twice) or cut and renormalised
    at the ends of an open one; every row sums to 1."""
    half = int(np.ceil(3.0 * sigma_frames))
    offsets = np.arange(-half, half + 1)
    g = np.exp(-0.5 * (offsets / sigma_frames) ** 2)
    k = np.arange(m)[:, None] + offsets[None, :]
    K = np.zeros((m, m))
    rows = np.broadcast_to(np.arange(m)[:, None], k.shape)
    if closed:
        np.add.at(K, (rows, k % m), np.broadcast_to(g, k.shape))
    else:
        ok = (k >= 0) & (k < m)
        np.add.at(K, (rows[ok], k[ok]), np.broadcast_to(g, k.shape)[ok])
    return K / K.sum(1, keepdims=True)


def smooth_corrections(before, after, sigma_frames: float, closed: bool) -> list:
    """The cameras ``after`` (a pose refinement's result) with their corrections from ``before`` (the
    same images, in the orbit's order) smoothed along the orbit: each camera's world-frame rotation
    ``q = log(R_before^T R_after)`` and centre shift ``C_after - C_before`` replaced by a Gaussian
    average over its neighbours (``sigma_frames`` frames of the list's order, cut at 3 sigma; round
    the wrap of a ``closed`` orbit, renormalised at the ends of an open one). A correction that
    jumps from one frame to the next is noise of the refinement; the bend it corrects is smooth."""
    from ..cameras import Camera
    from .sfm_geometry import so3_exp

    before, after = list(before), list(after)
    if len(before) != len(after) or any(a.name != b.name for a, b in zip(after, before)):
        raise ValueError("smooth_corrections needs the same images in the same order before and after")
    m = len(before)
    if sigma_frames <= 0 or m < 3:
        return after
    Rb = np.array([c.R for c in before])
    q = relative_log(np.swapaxes(Rb, 1, 2) @ np.array([c.R for c in after]))
    d = np.array([a.center - b.center for a, b in zip(after, before)])
    K = smoothing_matrix(m, sigma_frames, closed)
    qs, ds = K @ q, K @ d
    return [Camera.from_center(b.R @ so3_exp(qs[i]), b.center + ds[i], like=a, name=a.name)
            for i, (a, b) in enumerate(zip(after, before))]
