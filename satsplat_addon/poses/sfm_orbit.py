"""An incremental mapper for an ordered orbit with a known, fixed camera (``mapper="orbit"``).

COLMAP's incremental mapper splits an inspection orbit where a few frames see little (the dark
side of the target) and cannot merge the pieces; it also never closes the loop explicitly. This
mapper uses the order of the frames:

1. **Seed**: of the frame pairs 2-4 apart in the richest stretch of the orbit, the one whose
   calibrated two-view geometry (essential matrix, RANSAC at 1 px) triangulates most points.
2. **Growth** along the orbit, forward first: the next frame (or one of the next ``skip``, the
   skipped ones filled in later) registered by PnP against the triangulated tracks (pycolmap's
   LO-RANSAC P3P with the camera fixed, ``min_inliers`` within 2 px). When none has enough
   2D-3D matches, the frame is placed from its relative pose to a registered neighbour (essential
   matrix on their shared tracks) with only the length of the step taken from the 2D-3D matches it
   has. When the forward front is stuck, growth continues backwards from the seed. New tracks are
   triangulated after each frame, the last ``local`` frames and their points are bundle-adjusted,
   and the whole model every time it has grown by a fifth.
3. **Loop closure** (closed orbits registered all round): the first and the last ``closure_frames``
   frames of the chain triangulate the tracks they share separately; the similarity between the two
   point sets (pycolmap's robust Sim3) is the drift accumulated around the loop, and it is spread
   along the chain (rotation by slerp, scale and translation linearly in the chain position).
4. **Refinement**: every observation re-admitted, re-triangulated and bundle-adjusted at 2 and
   then 1 px (Cauchy loss, 1 px scale); frames left with fewer than ``min_inliers`` inliers are
   dropped (listed as unregistered rather than placed badly).
5. **Other seeds**: when frames stay unregistered or a closed orbit stays open, up to
   ``attempts`` seeds in other stretches of the orbit are tried and the model with the most
   registered frames (then inlier observations) kept. Growth across weak frames is sensitive to
   where it starts (and to rounding: measured on the known-family orbit, the same 59 frames came
   out at 3 % or at 17 % centre error); a model whose loop stayed open is said so in the report.
6. **Forward mode** (closed orbits whose loop no seed closed): the best seed grows once more,
   forward only, all round: tracks cut before the seed (:func:`cut_tracks`) so that the chain's
   last frames are placed by the chain itself, frames PnP cannot place predicted by constant
   motion (:meth:`_State.predicted`), the loop closed in the seed's stretch with the drift spread
   by the weakness of the links; kept when it registers more frames.

Every bundle adjustment, while the chain grows and in the refinement, also holds the camera path
smooth (``smooth``, :mod:`.sfm_smooth`: the path's fifth differences over six consecutive frames,
none across the open end of a chain whose loop is not closed), so that where few tracks link two
frames the step between them follows its neighbours' instead of leaving a kink.

The bundle adjustment and triangulation are :mod:`.sfm_geometry`'s. Pixels in the COLMAP convention.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SatSplatError
from .sfm_geometry import bundle_adjust, centres, reprojection_errors, triangulate
from .sfm_smooth import orbit_windows, path_sigmas

GROW_PX = 2.0  # inlier threshold while the model grows (px at the input size)
FINAL_PX = (2.0, 1.0)  # refinement schedule
GLOBAL_EVERY = 5  # bundle-adjust the whole model after this many new frames (or a fifth of the model)
PRIOR_DEG, PRIOR_STEP = 1.5, 0.4  # a predicted frame's prior while it is refined alone (rotation; centre in steps)
WEIGHT_FLOOR = 10.0  # forward mode: the loop's drift spread by 1 / (shared tracks + this) per step


@dataclass
class OrbitModel:
    R: np.ndarray  # (n, 3, 3) world-to-camera, valid where registered
    t: np.ndarray  # (n, 3)
    registered: np.ndarray  # (n,) bool
    X: np.ndarray  # (T, 3) track points, valid where triangulated
    triangulated: np.ndarray  # (T,) bool
    inlier: np.ndarray  # (N,) bool: observations the final points were fitted to
    log: dict = field(default_factory=dict)


class _State:
    def __init__(self, K, n, track, frame, xy, width, height, whiten=None, smooth: float = 0.0, closed: bool = True):
        import pycolmap

        self.K, self.n = np.asarray(K, np.float64), int(n)
        self.track, self.frame, self.xy, self.W = track, frame, xy, whiten
        self.T = int(track.max()) + 1 if len(track) else 0
        self.R = np.tile(np.eye(3), (self.n, 1, 1))
        self.t = np.zeros((self.n, 3))
        self.reg = np.zeros(self.n, bool)
        self.X = np.zeros((self.T, 3))
        self.tri = np.zeros(self.T, bool)
        self.inl = np.zeros(len(track), bool)
        self.cam = pycolmap.Camera.create_from_model_name(1, "PINHOLE", float(K[0, 0]), int(width), int(height))
        self.cam.params = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]], np.float64)
        self.by_frame = [np.nonzero(frame == f)[0] for f in range(self.n)]
        self.smooth, self.closed = float(smooth), bool(closed)
        self.seam: int | None = None  # a closed orbit's chain end while its loop is not closed (no prior across)
        self.path_prior: dict = {}

    def copy(self) -> "_State":
        import copy

        c = copy.copy(self)
        for k in ("R", "t", "reg", "X", "tri", "inl"):
            setattr(c, k, getattr(self, k).copy())
        return c

    # -- points
    def triangulate(self, thr: float, min_angle: float = 1.5) -> None:
        X, ok, kept = triangulate(self.K, self.R, self.t, self.track, self.frame, self.xy, self.reg[self.frame],
                                  self.T, thr_px=thr, min_angle_deg=min_angle, whiten=self.W)
        self.X, self.tri, self.inl = X, ok, kept

    def filter(self, thr: float) -> None:
        idx = np.nonzero(self.reg[self.frame] & self.tri[self.track])[0]
        e, z = reprojection_errors(self.K, self.R, self.t, self.X[self.track[idx]], self.frame[idx], self.xy[idx],
                                   None if self.W is None else self.W[idx])
        self.inl[:] = False
        self.inl[idx] = (e < thr) & (z > 0)
        cnt = np.bincount(self.track[self.inl], minlength=self.T)
        self.tri &= cnt >= 2

    def counts_2d3d(self) -> np.ndarray:
        c = np.bincount(self.frame[self.tri[self.track]], minlength=self.n)
        c[self.reg] = -1
        return c

    # -- bundle adjustment
    def adjust(self, frames=None, iterations: int = 20, prior=None) -> None:
        use = self.reg[self.frame] & self.tri[self.track] & self.inl
        fixed: list[int]
        if frames is not None:
            var = np.zeros(self.n, bool)
            var[list(frames)] = True
            seen = np.zeros(self.T, bool)
            seen[self.track[use & var[self.frame]]] = True
            use &= seen[self.track]
            fixed = np.nonzero(~var)[0].tolist()
        else:
            fixed = [int(np.nonzero(self.reg)[0][0])]
        sm = None
        if self.smooth > 0:
            w, times = orbit_windows(self.reg, self.closed, seam=self.seam)
            if len(w):
                sm = (w, times, *path_sigmas(self.R, w, times, self.smooth))
                self.path_prior = {"strength": self.smooth, "windows": int(len(w)), "sigma_step": round(sm[2], 4),
                                   "sigma_deg": round(float(np.degrees(sm[3])), 4)}
        idx = np.nonzero(use)[0]
        cnt = np.bincount(self.track[idx], minlength=self.T)
        idx = idx[cnt[self.track[idx]] >= 2]
        if len(idx) == 0:
            return
        ut, pt = np.unique(self.track[idx], return_inverse=True)
        R, C, X, _ = bundle_adjust(self.K, self.R, centres(self.R, self.t), self.X[ut], self.frame[idx], pt,
                                   self.xy[idx], iterations=iterations, fixed=fixed,
                                   whiten=None if self.W is None else self.W[idx], prior=prior, smooth=sm)
        self.R, self.t = R, -np.einsum("nij,nj->ni", R, C)
        self.X[ut] = X

    # -- registration
    def pnp(self, f: int, max_err: float, min_inliers: int):
        import pycolmap

        idx = self.by_frame[f][self.tri[self.track[self.by_frame[f]]]]
        if len(idx) < min_inliers:
            return None
        eo = pycolmap.AbsolutePoseEstimationOptions()
        eo.ransac.max_error = max_err
        eo.ransac.random_seed = 0
        ro = pycolmap.AbsolutePoseRefinementOptions()
        ro.refine_focal_length = False
        ro.refine_extra_params = False
        r = pycolmap.estimate_and_refine_absolute_pose(self.xy[idx], self.X[self.track[idx]], self.cam, eo, ro)
        if r is None or r["num_inliers"] < min_inliers:
            return None
        M = r["cam_from_world"].matrix()
        self.R[f], self.t[f], self.reg[f] = M[:, :3], M[:, 3], True
        return int(r["num_inliers"])

    def shared(self, f: int, g: int) -> tuple[np.ndarray, np.ndarray]:
        """Observation indices (in f, in g) of the tracks both frames see."""
        a, b = self.by_frame[f], self.by_frame[g]
        _, ia, ib = np.intersect1d(self.track[a], self.track[b], assume_unique=True, return_indices=True)
        return a[ia], b[ib]

    def relative(self, f: int, g: int, step: float, min_matches: int = 15, min_scale: int = 5):
        """Place f from its essential matrix with registered g; the step length from f's 2D-3D matches."""
        import cv2

        of, og = self.shared(f, g)
        if len(of) < min_matches:
            return None
        E, mask = cv2.findEssentialMat(self.xy[og], self.xy[of], self.K, cv2.RANSAC, 0.9999, 1.0)
        if E is None or E.shape != (3, 3):
            return None
        ninl, Rr, tr, _ = cv2.recoverPose(E, self.xy[og], self.xy[of], self.K, mask=mask)
        if ninl < min_matches:
            return None
        Rf = Rr @ self.R[g]
        cg = -self.R[g].T @ self.t[g]
        d = -Rf.T @ tr.ravel()
        o3 = self.by_frame[f][self.tri[self.track[self.by_frame[f]]]]
        if len(o3) < min_scale:
            return None
        X = self.X[self.track[o3]]
        gap = min((f - g) % self.n, (g - f) % self.n)
        best = None
        for lam in step * gap * np.geomspace(0.05, 20.0, 400):
            c = cg + lam * d
            Xc = (X - c) @ Rf.T
            z = Xc[:, 2]
            uv = Xc[:, :2] / np.where(z > 1e-9, z, 1e-9)[:, None] * (self.K[0, 0], self.K[1, 1]) \
                + (self.K[0, 2], self.K[1, 2])
            e = np.linalg.norm(uv - self.xy[o3], axis=1)
            inl = int(((e < GROW_PX) & (z > 0)).sum())
            score = inl - 0.01 * np.minimum(e, GROW_PX).sum() / GROW_PX
            if best is None or score > best[0]:
                best = (score, lam, inl)
        if best[2] < min_scale:
            return None
        self.R[f], self.t[f], self.reg[f] = Rf, -Rf @ (cg + best[1] * d), True
        return best[2]

    def set_tracks(self, track: np.ndarray) -> None:
        """Use other track ids for the same observations (points triangulated again)."""
        self.track = track
        self.T = int(track.max()) + 1 if len(track) else 0
        self.X, self.tri = np.zeros((self.T, 3)), np.zeros(self.T, bool)
        self.triangulate(GROW_PX)

    def restore(self, other: "_State") -> None:
        for k in ("R", "t", "reg", "X", "tri", "inl"):
            setattr(self, k, getattr(other, k))

    def predicted(self, f: int, back: bool, closed: bool, step: float, min_inliers: int,
                  max_turn_deg: float = 6.0, max_shift: float = 1.0):
        """Place f by constant motion from its two registered neighbours on the side the growth comes from
        (``back``: f+1, f+2; else f-1, f-2), then refine f alone against the tracks it shares with the
        model at 8, 4 and ``GROW_PX`` px. For frames with too few 2D-3D matches for PnP (too few
        three-view tracks) and a noisy essential matrix (a small target: rotation and translation
        mix). Kept with ``min_inliers`` inliers and within ``max_turn_deg`` and ``max_shift`` steps of
        the prediction; otherwise the state is left as it was."""
        from scipy.spatial.transform import Rotation

        d = 1 if back else -1
        p1, p2 = f + d, f + 2 * d
        if not closed and not (0 <= p1 < self.n and 0 <= p2 < self.n):
            return None
        p1, p2 = p1 % self.n, p2 % self.n
        if not (self.reg[p1] and self.reg[p2]):
            return None
        Rm = self.R[p1] @ self.R[p2].T  # the motion from p2 to p1, applied once more
        Rf = Rm @ self.R[p1]
        tf = Rm @ self.t[p1] + self.t[p1] - Rm @ self.t[p2]
        save = self.copy()
        self.R[f], self.t[f], self.reg[f] = Rf, tf, True
        prior = ([f], Rf[None], (-Rf.T @ tf)[None], np.radians(PRIOR_DEG), PRIOR_STEP * step)
        for thr in (8.0, 4.0, GROW_PX):
            self.triangulate(thr)
            self.adjust(frames=[f], iterations=10, prior=prior)
        self.triangulate(GROW_PX)
        self.filter(GROW_PX)
        inliers = int((self.inl & (self.frame == f)).sum())
        turn = np.degrees(np.linalg.norm(Rotation.from_matrix(self.R[f] @ Rf.T).as_rotvec()))
        shift = np.linalg.norm(-self.R[f].T @ self.t[f] + Rf.T @ tf)
        if inliers < min_inliers or turn > max_turn_deg or shift > max_shift * step:
            self.restore(save)
            return None
        return inliers


def _steps(n: int, a: int, b: int) -> int:
    return (b - a) % n


def cut_tracks(track: np.ndarray, frame: np.ndarray, a: int, n: int) -> np.ndarray:
    """Track ids with the closed orbit cut before frame ``a``: a track seen both in the quarter of the orbit
    from ``a`` on and in the quarter before it continues under a new id in the half before ``a``.

    While the chain grows forward from ``a`` all round, its last frames must be placed by the chain
    itself, not by PnP on the points the first frames triangulated: otherwise the drift around the
    loop ends up in one step where the two ends meet, and the two ends agree, so the loop closure
    measures no drift."""
    q = (frame - a) % n
    T = int(track.max()) + 1 if len(track) else 0
    lo = np.zeros(T, bool)
    hi = np.zeros(T, bool)
    lo[track[q < n / 4]] = True
    hi[track[q >= n - n / 4]] = True
    crossing = lo & hi
    new_id = np.full(T, -1)
    new_id[crossing] = T + np.arange(int(crossing.sum()))
    out = track.copy()
    move = crossing[track] & (q >= n / 2)
    out[move] = new_id[track[move]]
    return out


def _seeds(st: _State, closed: bool, gaps=(3, 4, 2), candidates: int = 5) -> list[tuple[int, int, int, _State]]:
    """Starting pairs, best first: (points, a, b, state with the pair registered and its points)."""
    import cv2

    cnt = np.bincount(st.frame, minlength=st.n)
    found = []
    for gap in gaps:
        if gap >= st.n:
            continue
        starts = range(st.n) if closed else range(st.n - gap)
        score = np.full(st.n, -1)
        for a in starts:
            score[a] = cnt[[(a + d) % st.n for d in range(gap + 1)]].sum()
        for a in np.argsort(-score, kind="stable")[:candidates]:
            if score[a] < 0:
                continue
            a, b = int(a), int((a + gap) % st.n)
            oa, ob = st.shared(a, b)
            if len(oa) < 30:
                continue
            E, mask = cv2.findEssentialMat(st.xy[oa], st.xy[ob], st.K, cv2.RANSAC, 0.9999, 1.0)
            if E is None or E.shape != (3, 3):
                continue
            _, Rr, tr, _ = cv2.recoverPose(E, st.xy[oa], st.xy[ob], st.K, mask=mask)
            s = st.copy()
            s.reg[:] = False
            s.reg[[a, b]] = True
            s.R[a], s.t[a] = np.eye(3), np.zeros(3)
            s.R[b], s.t[b] = Rr, tr.ravel()
            s.triangulate(GROW_PX, min_angle=3.0)
            if s.tri.sum() >= 20:
                found.append((int(s.tri.sum()), a, b, s))
    if not found:
        raise SatSplatError("structure from motion found no pair of frames to start from: too few matches between "
                            "neighbouring frames")
    return sorted(found, key=lambda x: -x[0])


def _measure_drift(st: _State, chain: list[int], k: int):
    """The similarity taking the chain's last ``k`` frames' points onto its first ``k`` frames' points."""
    import pycolmap

    def points_of(frames):
        s = st.copy()
        s.reg[:] = False
        s.reg[frames] = True
        s.triangulate(GROW_PX, min_angle=2.0)
        return s

    first, last = points_of(chain[:k]), points_of(chain[-k:])
    both = np.nonzero(first.tri & last.tri)[0]
    if len(both) < 12:
        return None, len(both), 0
    spread = np.median(np.linalg.norm(first.X[both] - np.median(first.X[both], 0), axis=1))
    ro = pycolmap.RANSACOptions()
    ro.max_error = 0.03 * spread
    ro.random_seed = 0
    r = pycolmap.estimate_sim3d_robust(last.X[both], first.X[both], ro)
    if r is None or r["num_inliers"] < 8:
        return None, len(both), 0
    T = r["tgt_from_src"]
    return (float(T.scale), T.rotation.matrix(), np.asarray(T.translation, np.float64), spread), len(both), \
        int(r["num_inliers"])


def _chain_positions(st: _State, chain: list[int], weighted: bool) -> dict:
    """Each frame's position along the chain, 0 to 1: uniform steps, or (``weighted``) steps of
    1 / (shared inlier tracks + ``WEIGHT_FLOOR``), so that the weak links take most of the drift."""
    if not weighted:
        return {f: i / max(1, len(chain) - 1) for i, f in enumerate(chain)}
    w = [0.0]
    for f, g in zip(chain[:-1], chain[1:]):
        a = st.track[st.by_frame[f][st.inl[st.by_frame[f]]]]
        b = st.track[st.by_frame[g][st.inl[st.by_frame[g]]]]
        w.append(1.0 / (len(np.intersect1d(a, b)) + WEIGHT_FLOOR))
    c = np.cumsum(w)
    c /= max(c[-1], 1e-12)
    return {f: float(p) for f, p in zip(chain, c)}


def _close_loop(st: _State, chain: list[int], k: int, passes: int = 4, weighted: bool = False) -> dict:
    """Spread the drift between the chain's two ends (a similarity) along the chain, until it is gone."""
    from scipy.spatial.transform import Rotation

    pos = _chain_positions(st, chain, weighted)
    # the two point sets sit near their windows' mean chain positions: the drift over the whole chain is
    # about T^(1 / gap); what that misses (the points are not exactly there) the next pass measures
    gap = float(np.mean([pos[f] for f in chain[-k:]]) - np.mean([pos[f] for f in chain[:k]]))
    e = 1.0 / max(gap, 1e-6)
    info: dict = {"closed": False}
    for it in range(passes):
        drift, common, inliers = _measure_drift(st, chain, k)
        if it == 0:
            info["common_tracks"] = int(common)
        if drift is None:
            break
        s, Q, u, spread = drift
        w = Rotation.from_matrix(Q).as_rotvec()
        if it == 0:
            info.update(closed=True, inliers=inliers, scale=s ** e, rotation_deg=float(np.degrees(np.linalg.norm(w)) * e),
                        translation_rel=float(np.linalg.norm(u) * e / max(spread, 1e-12)))
        info["passes"] = it + 1
        if np.degrees(np.linalg.norm(w)) < 0.01 and abs(s - 1.0) < 1e-4 and np.linalg.norm(u) < 1e-4 * spread:
            break
        for f in np.nonzero(st.reg)[0]:
            p = pos.get(int(f), 1.0) * e
            Qp = Rotation.from_rotvec(w * p).as_matrix()
            R, t = st.R[f].copy(), st.t[f].copy()
            st.R[f] = R @ Qp.T  # x_cam = R X_last, X_last = Qp^T (X_first - p u) / s^p: the camera scaled by s^p
            st.t[f] = s ** p * t - R @ Qp.T @ (p * u)
    return info


def map_orbit(track: np.ndarray, frame: np.ndarray, xy: np.ndarray, K: np.ndarray, n: int, width: int, height: int,
              *, closed: bool = True, min_inliers: int = 10, skip: int = 3, local: int = 6, closure_frames: int = 10,
              window: int = 8, attempts: int = 3, whiten: np.ndarray | None = None,
              forward: bool = True, smooth: float = 1.0) -> OrbitModel:
    """Register the ``n`` frames of an ordered orbit from track observations (module docstring).

    When the first seed leaves frames unregistered or a closed orbit unclosed, up to ``attempts``
    seeds in other stretches of the orbit are tried and the model with the most registered frames
    (then the most inlier observations) is kept: where the growth has to cross weak frames, where
    it starts decides how far it bends. When none closed the loop of a closed orbit (``forward``),
    the best seed grows once more forward only (:func:`_grow`'s ``forward_only``), and that model is
    kept when it has more registered frames (or as many and more inlier observations).

    ``smooth``: the strength of the smoothness prior on the camera path (:mod:`.sfm_smooth`) in every
    bundle adjustment, while the chain grows and in the refinement (0: none). It assumes the frames
    were taken at a steady rate along a smooth trajectory."""
    import time

    t0 = time.time()
    seeds = _seeds(_State(K, n, track, frame, xy, width, height, whiten, smooth=smooth, closed=closed), closed)
    tried, best = [], None
    for nseed, a, b, st in seeds:
        if len(tried) >= attempts:
            break
        if any(min(_steps(n, a, x), _steps(n, x, a)) <= window for x in tried):
            continue  # another stretch of the orbit, not the same one again
        tried.append(a)
        model = _grow(st.copy(), a, b, nseed, n, closed=closed, min_inliers=min_inliers, skip=skip, local=local,
                      closure_frames=closure_frames, window=window)
        key = (int(model.registered.sum()), int((model.inlier & model.registered[frame]).sum()))
        model.log["attempt"] = len(tried)
        if best is None or key > best[0]:
            best = (key, model)
        if model.registered.all() and (model.log["loop_closure"].get("closed") or not closed):
            break
    if closed and forward and not best[1].log["loop_closure"].get("closed"):
        # the fronts met where the images are weak (or never met): once more from the best seed, forward only
        nseed, a, b, st = seeds[0]
        model = _grow(st.copy(), a, b, nseed, n, closed=closed, min_inliers=min_inliers, skip=skip, local=local,
                      closure_frames=closure_frames, window=window, forward_only=True)
        key = (int(model.registered.sum()), int((model.inlier & model.registered[frame]).sum()))
        model.log["attempt"] = len(tried) + 1
        if key > best[0]:
            best = (key, model)
    model = best[1]
    model.log.update(seeds_tried=tried, seconds=round(time.time() - t0, 1))
    return model


def _grow(st: _State, a: int, b: int, nseed: int, n: int, *, closed: bool, min_inliers: int, skip: int, local: int,
          closure_frames: int, window: int, forward_only: bool = False) -> OrbitModel:
    """Grow a chain from the seed pair (module docstring). ``forward_only`` (closed orbits): the tracks cut
    before the seed (:func:`cut_tracks`) while the chain grows forward, frames PnP cannot place
    predicted (:meth:`_State.predicted`), so that the chain comes back to the seed's stretch all
    round and the loop closes there; the drift spread by the links' weakness (:func:`_chain_positions`)."""
    import time

    t0 = time.time()
    tracks = st.track
    cut = closed and forward_only
    if cut:
        st.set_tracks(cut_tracks(tracks, st.frame, a, n))
    st.adjust()
    st.triangulate(GROW_PX)
    order = [a, b]
    lo, hi = a, b
    st.seam = hi if closed else None
    forward, last_global = True, 2
    fallbacks, predictions = [], []
    while st.reg.sum() < n:
        c = st.counts_2d3d()
        span = _steps(n, lo, hi)
        inside = [f for f in range(n) if not st.reg[f] and _steps(n, lo, f) < span]
        if closed:
            ahead = [(hi + d) % n for d in range(1, skip + 1)]
            behind = [(lo - d) % n for d in range(1, skip + 1)]
        else:
            ahead = [hi + d for d in range(1, skip + 1) if hi + d < n]
            behind = [lo - d for d in range(1, skip + 1) if lo - d >= 0]
        ahead = [f for f in ahead if not st.reg[f] and _steps(n, lo, f) > span]
        behind = [f for f in behind if not st.reg[f] and _steps(n, f, hi) > span]
        groups = ([inside] if inside else []) + ([ahead, behind] if forward else [behind, ahead])
        C = centres(st.R, st.t)
        steps = [np.linalg.norm(C[(k + 1) % n] - C[k]) for k in np.nonzero(st.reg)[0] if st.reg[(k + 1) % n]]
        step = float(np.median(steps)) if steps else 1.0
        got = _register_next(st, groups, c, forward, inside, ahead, behind, closed, step, min_inliers, fallbacks,
                             predictions, predict=forward_only)
        if got is None:
            if forward and behind:
                forward = False
                if cut:  # growing backwards from the seed: the tracks across the cut are needed
                    st.set_tracks(tracks)
                    cut = False
                continue
            break
        f = got
        if f in ahead:
            hi = f
        elif f in behind:
            lo, forward = f, False
        st.seam = hi if closed else None
        order.append(f)
        st.triangulate(GROW_PX)
        st.adjust(frames=order[-local:], iterations=10)
        st.filter(GROW_PX)
        st.triangulate(GROW_PX)
        if st.reg.sum() - last_global >= max(GLOBAL_EVERY, st.reg.sum() // 5):
            st.adjust()
            st.filter(GROW_PX)
            st.triangulate(GROW_PX)
            last_global = st.reg.sum()
    grown_s = time.time() - t0
    if cut:
        st.set_tracks(tracks)
    chain = [f for f in ((lo + i) % n for i in range(_steps(n, lo, hi) + 1)) if st.reg[f]]
    closure = {"closed": False, "reason": "open orbit" if not closed else "not registered all round"}
    if closed and len(chain) >= 2 * closure_frames and _steps(n, chain[-1], chain[0]) <= window:
        closure = _close_loop(st, chain, closure_frames, weighted=forward_only)
        if closure.get("closed"):
            st.seam = None
    dropped = _refine(st, min_inliers)
    log = {"seed": [a, b], "seed_points": nseed, "mode": "forward" if forward_only else "both ways",
           "order": [int(f) for f in order], "relative_registrations": fallbacks,
           "predicted_registrations": predictions,
           "dropped": dropped, "loop_closure": closure, "seam": st.seam, "path_prior": dict(st.path_prior),
           "grow_seconds": round(grown_s, 1),
           "seconds": round(time.time() - t0, 1)}
    return OrbitModel(st.R, st.t, st.reg.copy(), st.X, st.tri.copy(), st.inl.copy(), log)


def _register_next(st: _State, groups, c, forward: bool, inside, ahead, behind, closed: bool, step: float,
                   min_inliers: int, fallbacks: list, predictions: list, predict: bool = False):
    """The next frame to register, registered: PnP on the frames inside the chain and on the front it
    grows at, then (``predict``) constant motion from the front's last two frames, then PnP on the
    other front, then an essential matrix with a registered neighbour, then (``predict``) constant
    motion on the other front; None when nothing works."""
    n = st.n

    def by_pnp(g):
        for f in sorted(g, key=lambda f: -c[f]):
            if c[f] >= min_inliers and st.pnp(f, GROW_PX, min_inliers) is not None:
                return f
        return None

    front, other = (ahead, behind) if forward else (behind, ahead)
    for g in ([inside] if inside else []) + [front]:
        f = by_pnp(g)
        if f is not None:
            return f
    if predict and front:
        f = front[0]
        if st.predicted(f, back=not forward, closed=closed, step=step, min_inliers=min_inliers) is not None:
            predictions.append(int(f))
            return f
    f = by_pnp(other)
    if f is not None:
        return f
    for g in groups:
        for f in sorted(g, key=lambda f: -c[f]):
            for nb in (f - 1, f + 1, f - 2, f + 2, f - 3, f + 3):
                if (closed or 0 <= nb < n) and st.reg[nb % n] and st.relative(f, nb % n, step) is not None:
                    fallbacks.append(int(f))
                    return f
    if predict and other:
        if st.predicted(other[0], back=forward, closed=closed, step=step, min_inliers=min_inliers) is not None:
            predictions.append(int(other[0]))
            return other[0]
    return None


def _refine(st: _State, min_inliers: int) -> list[int]:
    """The final schedule: all observations re-admitted, triangulated and bundle-adjusted at each of
    ``FINAL_PX``; frames left with fewer than ``min_inliers`` inliers are unregistered (returned)."""
    for thr in FINAL_PX:
        st.triangulate(thr)
        st.adjust()
        st.filter(thr)
        st.triangulate(thr)
        st.adjust()
    st.filter(FINAL_PX[-1])
    per_frame = np.bincount(st.frame[st.inl & st.reg[st.frame]], minlength=st.n)
    dropped = [int(f) for f in np.nonzero(st.reg & (per_frame < min_inliers))[0]]
    if dropped:
        st.reg[dropped] = False
        st.triangulate(FINAL_PX[-1])
        st.filter(FINAL_PX[-1])
    return dropped


def refine_orbit(model: OrbitModel, track: np.ndarray, frame: np.ndarray, xy: np.ndarray, K: np.ndarray, n: int,
                 width: int, height: int, *, min_inliers: int = 10, whiten: np.ndarray | None = None,
                 smooth: float = 1.0, closed: bool = True) -> OrbitModel:
    """The mapper's final schedule again, from ``model``'s poses, on new observations ``xy`` of the same
    tracks (COLMAP pixels; e.g. re-located by :func:`.sfm_tracks.reference_patch_positions`)."""
    st = _State(K, n, track, frame, xy, width, height, whiten, smooth=smooth, closed=closed)
    st.R, st.t, st.reg = model.R.copy(), model.t.copy(), model.registered.copy()
    st.seam = model.log.get("seam")
    dropped = _refine(st, min_inliers)
    log = dict(model.log)
    log["dropped"] = sorted(set(log.get("dropped", [])) | set(dropped))
    log["path_prior"] = dict(st.path_prior)
    return OrbitModel(st.R, st.t, st.reg.copy(), st.X, st.tri.copy(), st.inl.copy(), log)
