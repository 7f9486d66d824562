"""Corner tracks for an ordered orbit: Shi-Tomasi corners followed by pyramidal Lucas-Kanade flow.

A satellite on black space at inspection resolution offers SIFT ~100 keypoints an image (black
paint, foil and cells are nearly textureless), and detected corners repeat poorly from frame to
frame on its dark side. :func:`track_sequence` carries points from each frame to the next by
forward-backward-consistent flow and adds corners where none are tracked, so a point lives on
through frames where it would not be detected again; a track is cut (continues under a new id)
after ``max_length`` frames, because long tracks of points that slide over the surface
(highlights, limbs) bend the whole model. :func:`flow_matches` joins two frames' points by flow
that lands within ``snap_px`` of a point of the second frame (the wrap-around pairs of a closed
orbit, and the ``corners`` front end). Keypoints are returned in OpenCV pixel coordinates (pixel
centres at integers); the caller adds 0.5 for COLMAP.
"""

from __future__ import annotations

import numpy as np

from ..errors import SatSplatError


def orbit_pairs(n: int, window: int, closed: bool = True) -> list[tuple[int, int]]:
    """Index pairs (i, i+1..i+window), wrapping past the last frame when ``closed``."""
    window = max(1, min(int(window), n - 1))
    pairs = set()
    for i in range(n):
        for d in range(1, window + 1):
            j = i + d
            if j >= n:
                if not closed:
                    break
                j -= n
            if i != j:
                pairs.add((min(i, j), max(i, j)))
    return sorted(pairs)


def detect_corners(gray: np.ndarray, mask: np.ndarray | None, max_corners: int, min_distance: float,
                   quality: float = 2e-4) -> np.ndarray:
    """(N, 2) float32 sub-pixel corners in OpenCV pixel coordinates (pixel centres at integers)."""
    import cv2

    c = cv2.goodFeaturesToTrack(gray, max_corners, quality, min_distance, mask=mask, blockSize=3)
    if c is None:
        return np.zeros((0, 2), np.float32)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)
    c = cv2.cornerSubPix(gray, c.reshape(-1, 1, 2).astype(np.float32), (3, 3), (-1, -1), crit)
    return c.reshape(-1, 2).astype(np.float32)


def flow_matches(g1: np.ndarray, g2: np.ndarray, k1: np.ndarray, k2: np.ndarray, fb_px: float, snap_px: float,
                 window: int = 21) -> np.ndarray:
    """(M, 2) index pairs (into k1, k2) of corners joined by forward-backward-consistent flow."""
    import cv2

    if len(k1) == 0 or len(k2) == 0:
        return np.zeros((0, 2), np.int64)
    lk = dict(winSize=(window, window), maxLevel=3,
              criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
    q, st, _ = cv2.calcOpticalFlowPyrLK(g1, g2, k1.reshape(-1, 1, 2), None, **lk)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(g2, g1, q, None, **lk)
    q, back = q.reshape(-1, 2), back.reshape(-1, 2)
    ok = (st.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm(back - k1, axis=1) < fb_px)
    src = np.nonzero(ok)[0]
    if len(src) == 0:
        return np.zeros((0, 2), np.int64)
    d2 = ((q[src][:, None, :] - k2[None, :, :]) ** 2).sum(2)
    nn = d2.argmin(1)
    near = d2[np.arange(len(nn)), nn] < snap_px ** 2
    m = np.stack([src[near], nn[near]], 1)
    if len(m) == 0:
        return m.astype(np.int64)
    # one match per corner of the second image: the closest
    order = np.argsort(d2[np.nonzero(near)[0], m[:, 1]], kind="stable")
    m = m[order]
    _, first = np.unique(m[:, 1], return_index=True)
    return m[np.sort(first)].astype(np.int64)


def track_sequence(grays: list[np.ndarray], masks: list[np.ndarray | None], max_corners: int, min_distance: float,
                   fb_px: float, window: int = 21, max_length: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """KLT tracking through the frames in order: per frame its points (N, 2) and their track ids (N,).

    Points are carried from each frame to the next by forward-backward-consistent flow (so a
    track keeps its sub-pixel position frame after frame, where fresh detections would wander),
    and new corners are added where no tracked point is within ``min_distance``.
    """
    import cv2

    lk = dict(winSize=(window, window), maxLevel=3,
              criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
    pts_all, ids_all = [], []
    pts, ids, born = np.zeros((0, 2), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64)
    next_id = 0
    for f, (g, mask) in enumerate(zip(grays, masks)):
        if f > 0 and len(pts):
            q, st, _ = cv2.calcOpticalFlowPyrLK(grays[f - 1], g, pts.reshape(-1, 1, 2), None, **lk)
            back, st2, _ = cv2.calcOpticalFlowPyrLK(g, grays[f - 1], q, None, **lk)
            q = q.reshape(-1, 2)
            ok = (st.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm(back.reshape(-1, 2) - pts, axis=1) < fb_px)
            h, w = g.shape
            ok &= (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] <= h - 1)
            if mask is not None:
                xi, yi = np.clip(q[:, 0].round().astype(int), 0, w - 1), np.clip(q[:, 1].round().astype(int), 0, h - 1)
                ok &= mask[yi, xi] > 0
            pts, ids, born = q[ok].astype(np.float32), ids[ok], born[ok]
            if max_length > 0:  # a long track continues under a new id (bounds how far a sliding point reaches)
                old = f - born >= max_length
                ids[old] = np.arange(next_id, next_id + old.sum())
                next_id += int(old.sum())
                born[old] = f
        det = detect_corners(g, mask, max_corners, min_distance)
        if len(det):
            if len(pts):
                far = ((det[:, None, :] - pts[None, :, :]) ** 2).sum(2).min(1) >= min_distance ** 2
                det = det[far]
            det = det[:max(0, max_corners - len(pts))]
            pts = np.concatenate([pts, det]).astype(np.float32)
            ids = np.concatenate([ids, np.arange(next_id, next_id + len(det))])
            born = np.concatenate([born, np.full(len(det), f)])
            next_id += len(det)
        pts_all.append(pts.copy())
        ids_all.append(ids.copy())
    return pts_all, ids_all


def common_tracks(ids_i: np.ndarray, ids_j: np.ndarray) -> np.ndarray:
    """(M, 2) keypoint index pairs of the tracks seen in both frames."""
    _, a, b = np.intersect1d(ids_i, ids_j, assume_unique=True, return_indices=True)
    return np.stack([a, b], 1).astype(np.int64)


def flow_tracks(grays: list[np.ndarray], masks: list[np.ndarray | None], window: int = 8, closed: bool = True,
                max_corners: int = 3000, min_distance: float = 2.0, quality: float = 1e-4, lk_window: int = 7,
                fb_px: float = 0.3, snap_px: float = 1.0, levels: int = 3):
    """Tracks through an ordered orbit: corners joined by direct flow from each frame to its neighbours.

    Every frame's corners are flowed *directly* (not chained) to each of the next and previous
    ``window`` frames (the previous frame's result as the starting guess), with a small LK window
    (``lk_window``: less mixing of depths than 21 px) and a strict forward-backward check
    (``fb_px``). A flowed corner that lands within ``snap_px`` of a corner detected in the other
    frame joins the two corners' tracks (connected components over all frames: long tracks); one
    that does not adds its flowed position to its track as that frame's observation (a dark frame
    where the corner is not detected again still sees the track). A track with two detected corners
    in one frame is dropped in that frame; of several flowed positions the one from the nearest
    frame is kept.

    Returns ``(track, frame, xy)``: one row per observation, ``xy`` in OpenCV pixel coordinates
    (pixel centres at integers), tracks numbered 0.. with at least two observations each.
    """
    import cv2
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(grays)
    lk = dict(winSize=(lk_window, lk_window), maxLevel=levels,
              criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
    kps = [detect_corners(g, m, max_corners, min_distance, quality) for g, m in zip(grays, masks)]
    off = np.cumsum([0] + [len(k) for k in kps])
    edges_a, edges_b = [], []
    v_node, v_frame, v_xy, v_dist = [], [], [], []
    window = max(1, min(int(window), n - 1))
    for i in range(n):
        k = kps[i]
        if len(k) == 0:
            continue
        h, w = grays[i].shape
        for sign in (1, -1):
            alive = np.arange(len(k))
            guess = k.copy()
            for d in range(1, window + 1):
                j = i + sign * d
                if not closed and not 0 <= j < n:
                    break
                j %= n
                if j == i or len(alive) == 0:
                    break
                p0 = k[alive].reshape(-1, 1, 2)
                q, st, _ = cv2.calcOpticalFlowPyrLK(grays[i], grays[j], p0, guess[alive].reshape(-1, 1, 2).copy(),
                                                    flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
                b, st2, _ = cv2.calcOpticalFlowPyrLK(grays[j], grays[i], q, p0.copy(),
                                                     flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
                q, b = q.reshape(-1, 2), b.reshape(-1, 2)
                ok = (st.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm(b - k[alive], axis=1) < fb_px)
                ok &= (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] <= h - 1)
                if masks[j] is not None:
                    xi = np.clip(q[:, 0].round().astype(int), 0, w - 1)
                    yi = np.clip(q[:, 1].round().astype(int), 0, h - 1)
                    ok &= masks[j][yi, xi] > 0
                alive, q = alive[ok], q[ok]
                guess[alive] = q
                if len(alive) == 0:
                    break
                kj = kps[j]
                near = np.zeros(len(q), bool)
                if len(kj):
                    d2 = ((q[:, None, :] - kj[None]) ** 2).sum(2)
                    nn = d2.argmin(1)
                    near = d2[np.arange(len(nn)), nn] < snap_px ** 2
                    edges_a.append(off[i] + alive[near])
                    edges_b.append(off[j] + nn[near])
                v_node.append(off[i] + alive[~near])
                v_frame.append(np.full((~near).sum(), j))
                v_xy.append(q[~near])
                v_dist.append(np.full((~near).sum(), d))
    total = int(off[-1])
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
    ea = np.concatenate(edges_a) if edges_a else np.zeros(0, np.int64)
    eb = np.concatenate(edges_b) if edges_b else np.zeros(0, np.int64)
    graph = coo_matrix((np.ones(len(ea)), (ea, eb)), shape=(total, total))
    _, label = connected_components(graph, directed=False)
    det_frame = np.repeat(np.arange(n), [len(k) for k in kps])
    det_xy = np.concatenate([k for k in kps if len(k)]).astype(np.float64)
    # detected observations; a track with two corners in one frame loses that frame
    key = label.astype(np.int64) * n + det_frame
    uk, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    single = cnt[inv] == 1
    conflict = uk[cnt > 1]
    obs_key = [key[single]]
    obs_xy = [det_xy[single]]
    if v_node:
        vn, vf = np.concatenate(v_node), np.concatenate(v_frame)
        vxy, vd = np.concatenate(v_xy), np.concatenate(v_dist)
        vkey = label[vn].astype(np.int64) * n + vf
        keep = ~np.isin(vkey, key[single]) & ~np.isin(vkey, conflict)
        vkey, vxy, vd = vkey[keep], vxy[keep], vd[keep]
        order = np.lexsort((vd, vkey))  # per (track, frame): the flow from the nearest frame
        vkey, vxy = vkey[order], vxy[order]
        _, first = np.unique(vkey, return_index=True)
        obs_key.append(vkey[first])
        obs_xy.append(vxy[first])
    okey = np.concatenate(obs_key)
    oxy = np.concatenate(obs_xy)
    otrack, oframe = okey // n, okey % n
    ut, tr, length = np.unique(otrack, return_inverse=True, return_counts=True)
    two = length[tr] >= 2
    track = np.unique(tr[two], return_inverse=True)[1].astype(np.int64)
    order = np.lexsort((oframe[two], track))
    return track[order], oframe[two][order].astype(np.int64), oxy[two][order]


def edge_whitening(grays: list[np.ndarray], frame: np.ndarray, xy: np.ndarray, window: int = 5,
                   floor: float = 1e-3) -> np.ndarray:
    """(N, 2, 2) whitening matrices of observations ``xy`` (OpenCV pixels) in ``frame``: the image's
    structure tensor over ``window`` px at each observation, normalised by its larger eigenvalue
    (5 px measured best on the default scene: 7 and 9 px, 0.52 and 0.56 % centre error from the
    truth; 3 px 0.57 %; 5 px 0.46 %).

    A corner on an edge (a straight silhouette, a shadow line) is located across the edge but slides
    along it as the view changes (the aperture problem: forward-backward flow checks pass, the
    error is consistent). Row 0 is the unit vector across the edge (weight 1), row 1 the one along it
    scaled by sqrt(lambda_min / lambda_max) (at least sqrt(``floor``)): the residual along an edge
    counts as much as its share of the local texture allows, the residual at a true corner
    (both eigenvalues alike) as an isotropic 1 px error.
    """
    import cv2

    W = np.zeros((len(frame), 2, 2))
    for f in np.unique(frame):
        o = np.nonzero(frame == f)[0]
        g = grays[f]
        ev = cv2.cornerEigenValsAndVecs(g.astype(np.float32) / 255.0, int(window), 3)
        h, w = g.shape
        xi = np.clip(np.round(xy[o, 0]).astype(int), 0, w - 1)
        yi = np.clip(np.round(xy[o, 1]).astype(int), 0, h - 1)
        e = ev[yi, xi].astype(np.float64)  # lambda1, lambda2 (unordered), eigenvector 1, eigenvector 2
        swap = e[:, 1] > e[:, 0]
        big = np.where(swap, e[:, 1], e[:, 0])
        small = np.where(swap, e[:, 0], e[:, 1])
        across = np.where(swap[:, None], e[:, 4:6], e[:, 2:4])
        across /= np.linalg.norm(across, axis=1, keepdims=True) + 1e-12
        flat = big <= 1e-12  # no texture at all: isotropic
        across[flat] = (1.0, 0.0)
        along = np.stack([-across[:, 1], across[:, 0]], 1)
        ratio = np.where(flat, 1.0, small / np.maximum(big, 1e-12))
        W[o, 0] = across
        W[o, 1] = along * np.sqrt(np.clip(ratio, floor, 1.0))[:, None]
    return W


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``img`` (H, W) sampled at OpenCV pixel positions ``x``, ``y`` (any shape), clamped at the border."""
    h, w = img.shape
    x = np.clip(x, 0.0, w - 1.001)
    y = np.clip(y, 0.0, h - 1.001)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = x - x0, y - y0
    f = img.ravel()
    i = y0 * w + x0
    return (f[i] * (1 - fx) * (1 - fy) + f[i + 1] * fx * (1 - fy) + f[i + w] * (1 - fx) * fy
            + f[i + w + 1] * fx * fy)


def reference_patch_positions(grays: list[np.ndarray], K: np.ndarray, R: np.ndarray, t: np.ndarray, X: np.ndarray,
                              track: np.ndarray, frame: np.ndarray, xy: np.ndarray, use: np.ndarray, *,
                              reference: str = "central", radius: int = 4, iterations: int = 12,
                              max_shift: float = 3.0, min_ncc: float = 0.8) -> tuple[np.ndarray, np.ndarray]:
    """Observations re-located by matching each against ONE reference observation of its track, through
    the homography the model induces (an opt-in refinement, ``SfmOptions.patch_rounds``).

    ``R``, ``t`` (n, 3, 3), (n, 3) world-to-camera, ``X`` (T, 3) the tracks' points, ``xy`` (N, 2) in
    COLMAP pixels, ``use`` (N,) the observations to re-locate (registered frames, triangulated tracks).
    Per track the reference is the observation nearest the middle of the track along the orbit
    (``reference="central"``: the smallest view change to the others) or the one with the highest
    minimum eigenvalue of the structure tensor (``"contrast"``). Every other observation is found by
    Gauss-Newton over its position and a gain and bias: the (2 ``radius`` + 1)^2 reference patch
    (Gaussian weights) against the target image sampled through the homography of the plane through
    the point parallel to the reference image (fronto-parallel), starting at the current position. Flow chained or
    repeated over several frames drifts with the view change; a match against one reference cannot
    accumulate it. Kept when the step has converged (< 0.01 px), the position moved less than
    ``max_shift`` px, the normalised cross-correlation exceeds ``min_ncc`` and the gain is within
    0.5-2; the others keep their positions. Returns the new ``xy`` (COLMAP pixels) and the mask
    of observations re-located (the references included).
    """
    import cv2

    if reference not in ("central", "contrast"):
        raise SatSplatError(f"unknown patch reference {reference!r} (central or contrast)")
    xy = np.asarray(xy, np.float64)
    out = xy.copy()
    done = np.zeros(len(track), bool)
    idx = np.nonzero(use)[0]
    if len(idx) == 0:
        return out, done
    n = len(grays)
    cv = xy - 0.5  # OpenCV pixels for sampling
    imgs = [g.astype(np.float64) / 255.0 for g in grays]
    score = np.zeros(len(track))
    tr = track[idx]
    T = int(track.max()) + 1
    if reference == "contrast":
        for f in np.unique(frame[idx]):
            o = idx[frame[idx] == f]
            me = cv2.cornerMinEigenVal(grays[f].astype(np.float32) / 255.0, 5, 3)
            xi = np.clip(np.round(cv[o, 0]).astype(int), 0, me.shape[1] - 1)
            yi = np.clip(np.round(cv[o, 1]).astype(int), 0, me.shape[0] - 1)
            score[o] = me[yi, xi]
    else:  # frames from the track's mean position on the orbit's circle of frame indices, nearest first
        ang = 2.0 * np.pi * frame[idx] / n
        mid = np.arctan2(np.bincount(tr, np.sin(ang), minlength=T), np.bincount(tr, np.cos(ang), minlength=T))[tr]
        score[idx] = -np.abs(np.angle(np.exp(1j * (ang - mid))))
    order = np.lexsort((idx, -score[idx], tr))
    first = np.unique(tr[order], return_index=True)[1]
    ref_of = np.full(T, -1)
    ref_of[tr[order][first]] = idx[order][first]
    ref = ref_of[track]
    done[idx[ref[idx] == idx]] = True
    todo = idx[ref[idx] != idx]
    if len(todo) == 0:
        return out, done
    r = np.arange(-radius, radius + 1, dtype=np.float64)
    uu, vv = (a.ravel() for a in np.meshgrid(r, r))
    gw = np.exp(-(uu ** 2 + vv ** 2) / (2.0 * (radius / 1.5) ** 2))
    ro, fr, fj = ref[todo], frame[ref[todo]], frame[todo]
    Rrel = np.einsum("nij,nkj->nik", R[fj], R[fr])
    trel = t[fj] - np.einsum("nij,nj->ni", Rrel, t[fr])
    Xr = np.einsum("nij,nj->ni", R[fr], X[track[todo]]) + t[fr]
    nr = np.tile([0.0, 0.0, -1.0], (len(todo), 1))  # the plane faces the reference camera (fronto-parallel)
    H = K @ (Rrel + trel[:, :, None] * nr[:, None, :] / (nr * Xr).sum(1)[:, None, None]) @ np.linalg.inv(K)
    xr = xy[ro]
    grid = np.stack([xr[:, :1] + uu, xr[:, 1:] + vv, np.ones((len(ro), len(uu)))], 2)
    q = np.einsum("nij,npj->npi", H, grid)
    c = np.einsum("nij,nj->ni", H, np.concatenate([xr, np.ones((len(ro), 1))], 1))
    offs = q[:, :, :2] / q[:, :, 2:] - (c[:, :2] / c[:, 2:])[:, None, :]  # patch samples around the centre
    refp = np.zeros((len(ro), len(uu)))
    for f in np.unique(fr):
        m = fr == f
        refp[m] = _bilinear(imgs[f], cv[ro[m], :1] + uu, cv[ro[m], 1:] + vv)
    gx = [cv2.Scharr(g, cv2.CV_64F, 1, 0) / 32.0 for g in imgs]
    gy = [cv2.Scharr(g, cv2.CV_64F, 0, 1) / 32.0 for g in imgs]
    p = cv[todo].copy()
    gain, bias = np.ones(len(todo)), np.zeros(len(todo))
    step_px = np.full(len(todo), np.inf)
    frames_j = [(f, np.nonzero(fj == f)[0]) for f in np.unique(fj)]
    for _ in range(int(iterations)):
        S, Gx, Gy = (np.zeros_like(refp) for _ in range(3))
        for f, m in frames_j:
            sx, sy = p[m, :1] + offs[m, :, 0], p[m, 1:] + offs[m, :, 1]
            S[m], Gx[m], Gy[m] = _bilinear(imgs[f], sx, sy), _bilinear(gx[f], sx, sy), _bilinear(gy[f], sx, sy)
        res = gain[:, None] * S + bias[:, None] - refp
        J = np.stack([gain[:, None] * Gx, gain[:, None] * Gy, S, np.ones_like(S)], 2)
        A = np.einsum("p,npi,npj->nij", gw, J, J)
        b = np.einsum("p,npi,np->ni", gw, J, res)
        damp = 1e-3 * (A[:, 0, 0] + A[:, 1, 1]) + 1e-12
        A[:, 0, 0] += damp
        A[:, 1, 1] += damp
        A[:, 2, 2] += 1e-9
        A[:, 3, 3] += 1e-9
        step = -np.linalg.solve(A, b[:, :, None])[:, :, 0]
        step_px = np.linalg.norm(step[:, :2], axis=1)
        step[:, :2] *= np.minimum(1.0, 0.5 / np.maximum(step_px, 1e-12))[:, None]
        p += step[:, :2]
        gain += step[:, 2]
        bias += step[:, 3]

    def centred(a):
        return (a - (a * gw).sum(1, keepdims=True) / gw.sum()) * np.sqrt(gw)

    a, bb = centred(S), centred(refp)
    ncc = (a * bb).sum(1) / np.sqrt((a * a).sum(1) * (bb * bb).sum(1) + 1e-12)
    good = (step_px < 0.01) & (np.linalg.norm(p - cv[todo], axis=1) < max_shift) & (ncc > min_ncc) \
        & (gain > 0.5) & (gain < 2.0)
    out[todo[good]] = p[good] + 0.5
    done[todo[good]] = True
    return out, done
