"""Corner tracks for an ordered orbit: Shi-Tomasi corners matched by pyramidal Lucas-Kanade flow.

A satellite on black space at inspection resolution offers SIFT ~100 keypoints an image (black
paint, foil and cells are nearly textureless); corners tracked by optical flow between the
frames of an ordered orbit give two to three times as many matches, at sub-pixel precision.
For each image pair in ``pairs`` (an orbit's neighbours, see :func:`orbit_pairs`) the corners
of the first image are flowed into the second and back; a match is kept when the round trip
returns within ``fb_px`` and the flowed point lands within ``snap_px`` of a corner of the second
image (so tracks chain through shared corners), each corner matched once. Keypoints are in
COLMAP's pixel convention (the top-left pixel's centre is at 0.5, 0.5).
"""

from __future__ import annotations

import numpy as np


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
