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

The bundle adjustment and triangulation are :mod:`.sfm_geometry`'s. Pixels in the COLMAP convention.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SatSplatError
from .sfm_geometry import bundle_adjust, centres, reprojection_errors, triangulate

GROW_PX = 2.0  # inlier threshold while the model grows (px at the input size)
FINAL_PX = (2.0, 1.0)  # refinement schedule
GLOBAL_EVERY = 5  # bundle-adjust the whole model after this many new frames (or a fifth of the model)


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
    def __init__(self, K, n, track, frame, xy, width, height, whiten=None):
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
    def adjust(self, frames=None, iterations: int = 20) -> None:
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
        idx = np.nonzero(use)[0]
        cnt = np.bincount(self.track[idx], minlength=self.T)
        idx = idx[cnt[self.track[idx]] >= 2]
        if len(idx) == 0:
            return
        ut, pt = np.unique(self.track[idx], return_inverse=True)
        R, C, X, _ = bundle_adjust(self.K, self.R, centres(self.R, self.t), self.X[ut], self.frame[idx], pt,
                                   self.xy[idx], iterations=iterations, fixed=fixed,
                                   whiten=None if self.W is None else self.W[idx])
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


def _steps(n: int, a: int, b: int) -> int:
    return (b - a) % n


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


def _close_loop(st: _State, chain: list[int], k: int, passes: int = 4) -> dict:
    """Spread the drift between the chain's two ends (a similarity) along the chain, until it is gone."""
    from scipy.spatial.transform import Rotation

    pos = {f: i / max(1, len(chain) - 1) for i, f in enumerate(chain)}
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
              window: int = 8, attempts: int = 3, whiten: np.ndarray | None = None) -> OrbitModel:
    """Register the ``n`` frames of an ordered orbit from track observations (module docstring).

    When the first seed leaves frames unregistered or a closed orbit unclosed, up to ``attempts``
    seeds in other stretches of the orbit are tried and the model with the most registered frames
    (then the most inlier observations) is kept: where the growth has to cross weak frames, where
    it starts decides how far it bends."""
    import time

    t0 = time.time()
    seeds = _seeds(_State(K, n, track, frame, xy, width, height, whiten), closed)
    tried, best = [], None
    for nseed, a, b, st in seeds:
        if len(tried) >= attempts:
            break
        if any(min(_steps(n, a, x), _steps(n, x, a)) <= window for x in tried):
            continue  # another stretch of the orbit, not the same one again
        tried.append(a)
        model = _grow(st, a, b, nseed, n, closed=closed, min_inliers=min_inliers, skip=skip, local=local,
                      closure_frames=closure_frames, window=window)
        key = (int(model.registered.sum()), int((model.inlier & model.registered[frame]).sum()))
        model.log["attempt"] = len(tried)
        if best is None or key > best[0]:
            best = (key, model)
        if model.registered.all() and (model.log["loop_closure"].get("closed") or not closed):
            break
    model = best[1]
    model.log.update(seeds_tried=tried, seconds=round(time.time() - t0, 1))
    return model


def _grow(st: _State, a: int, b: int, nseed: int, n: int, *, closed: bool, min_inliers: int, skip: int, local: int,
          closure_frames: int, window: int) -> OrbitModel:
    import time

    t0 = time.time()
    st.adjust()
    st.triangulate(GROW_PX)
    order = [a, b]
    lo, hi = a, b
    forward, last_global = True, 2
    fallbacks = []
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
        got = None
        for g in groups:
            for f in sorted(g, key=lambda f: -c[f]):
                if c[f] >= min_inliers and st.pnp(f, GROW_PX, min_inliers) is not None:
                    got = f
                    break
            if got is not None:
                break
        if got is None:  # too few 2D-3D matches: the relative pose to a neighbour, the step from what there is
            C = centres(st.R, st.t)
            steps = [np.linalg.norm(C[(k + 1) % n] - C[k]) for k in np.nonzero(st.reg)[0] if st.reg[(k + 1) % n]]
            step = float(np.median(steps)) if steps else 1.0
            for g in groups:
                for f in sorted(g, key=lambda f: -c[f]):
                    for nb in (f - 1, f + 1, f - 2, f + 2, f - 3, f + 3):
                        if (closed or 0 <= nb < n) and st.reg[nb % n] and st.relative(f, nb % n, step) is not None:
                            got = f
                            fallbacks.append(int(f))
                            break
                    if got is not None:
                        break
                if got is not None:
                    break
        if got is None:
            if forward and behind:
                forward = False
                continue
            break
        f = got
        if f in ahead:
            hi = f
        elif f in behind:
            lo, forward = f, False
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
    chain = [f for f in ((lo + i) % n for i in range(_steps(n, lo, hi) + 1)) if st.reg[f]]
    closure = {"closed": False, "reason": "open orbit" if not closed else "not registered all round"}
    if closed and len(chain) >= 2 * closure_frames and _steps(n, chain[-1], chain[0]) <= window:
        closure = _close_loop(st, chain, closure_frames)
    dropped = _refine(st, min_inliers)
    log = {"seed": [a, b], "seed_points": nseed, "order": [int(f) for f in order], "relative_registrations": fallbacks,
           "dropped": dropped, "loop_closure": closure, "grow_seconds": round(grown_s, 1),
           "seconds": round(time.time() - t0, 1)}
    return OrbitModel(st.R, st.t, st.reg.copy(), st.X, st.tri.copy(), st.inl.copy(), log)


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
                 width: int, height: int, *, min_inliers: int = 10, whiten: np.ndarray | None = None) -> OrbitModel:
    """The mapper's final schedule again, from ``model``'s poses, on new observations ``xy`` of the same
    tracks (COLMAP pixels; e.g. re-located by :func:`.sfm_tracks.reference_patch_positions`)."""
    st = _State(K, n, track, frame, xy, width, height, whiten)
    st.R, st.t, st.reg = model.R.copy(), model.t.copy(), model.registered.copy()
    dropped = _refine(st, min_inliers)
    log = dict(model.log)
    log["dropped"] = sorted(set(log.get("dropped", [])) | set(dropped))
    return OrbitModel(st.R, st.t, st.reg.copy(), st.X, st.tri.copy(), st.inl.copy(), log)
