"""Pieces of ``satsplat sfm`` checked against independent references: the similarity alignment
and pose errors (constructed transforms), orbit pairs (enumerated by hand), optical-flow matches
(a known sub-pixel shift), intrinsics and pose-prior files (bad input -> one clear error)."""

import numpy as np
import pytest

from satsplat_addon.cameras import Camera, look_at_rotation
from satsplat_addon.errors import SatSplatError
from satsplat_addon.poses.sfm_inputs import Intrinsics, parse_camera_params, read_intrinsics, read_pose_priors
from satsplat_addon.poses.sfm_report import compare_to_truth, umeyama
from satsplat_addon.poses.sfm_tracks import detect_corners, flow_matches, orbit_pairs
from satsplat_addon.poses.types import PoseSet


def rot(axis, deg):
    a = np.deg2rad(deg)
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def orbit_cams(n=10, r=10.0):
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        c = np.array([r * np.cos(a), r * np.sin(a), 0.3 * r * np.sin(3 * a)])
        R = look_at_rotation(c, np.zeros(3), np.array([0.0, 0.0, 1.0]))
        cams.append(Camera.from_center(R, c, like=Camera(300, 300, 160, 120, 320, 240), name=f"f{i:02d}.png"))
    return cams


def test_umeyama_recovers_a_constructed_similarity():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(20, 3))
    R = rot([1, 2, 3], 40)
    dst = 2.5 * src @ R.T + np.array([1.0, -2.0, 0.5])
    s, R2, t = umeyama(src, dst)
    assert s == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(R2, R, atol=1e-12)
    np.testing.assert_allclose(t, [1.0, -2.0, 0.5], atol=1e-12)


def test_pose_errors_after_a_similarity_are_those_put_in():
    true = orbit_cams()
    truth = PoseSet(true, source="truth")
    # the same cameras in another frame: x' = s Q x + u  (camera rotations R Q^T, centres s Q c + u)
    s, Q, u = 0.2, rot([0, 1, 1], 70), np.array([3.0, 1.0, -4.0])
    moved = [Camera.from_center(c.R @ Q.T, s * Q @ c.center + u, like=c) for c in true]
    e = compare_to_truth(PoseSet(moved, source="got"), truth)
    assert e.compared == 10 and e.centre_max_pct < 1e-9 and e.rotation_max_deg < 1e-5
    # one camera turned by 2 degrees about its optical axis: that camera's error is 2 degrees
    turned = list(moved)
    turned[3] = Camera.from_center(rot([0, 0, 1], 2.0) @ moved[3].R, moved[3].center, like=moved[3])
    e = compare_to_truth(PoseSet(turned, source="got"), truth)
    assert e.per_image["f03.png"][1] == pytest.approx(2.0, abs=1e-4) and e.rotation_median_deg < 1e-5
    # one centre displaced by d: least squares shares it out, the largest error lies in (0.6 d, d]
    d = 0.1  # in the moved frame, i.e. d / s in the true one
    shifted = list(moved)
    shifted[6] = Camera.from_center(moved[6].R, moved[6].center + [0, 0, d], like=moved[6])
    e = compare_to_truth(PoseSet(shifted, source="got"), truth)
    c = np.array([k.center for k in true])
    expect = d / s / np.sqrt(((c - c.mean(0)) ** 2).sum(1).mean()) * 100
    assert 0.6 * expect < e.centre_max_pct <= expect + 1e-9
    assert max(e.per_image, key=lambda k: e.per_image[k][0]) == "f06.png"


def test_orbit_pairs_wrap_around_and_open():
    assert orbit_pairs(5, 2) == [(0, 1), (0, 2), (0, 3), (0, 4), (1, 2), (1, 3), (1, 4), (2, 3), (2, 4), (3, 4)]
    assert orbit_pairs(5, 2, closed=False) == [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3), (2, 4), (3, 4)]
    assert orbit_pairs(3, 10) == [(0, 1), (0, 2), (1, 2)]


def test_flow_matches_follow_a_known_subpixel_shift():
    import cv2

    rng = np.random.default_rng(0)
    base = np.zeros((240, 320), np.uint8)  # sharp-cornered panels, like a satellite's
    for _ in range(60):
        x, y = rng.integers(0, 300), rng.integers(0, 220)
        cv2.rectangle(base, (int(x), int(y)), (int(x + rng.integers(8, 40)), int(y + rng.integers(8, 40))),
                      int(rng.integers(40, 255)), -1)
    base = cv2.GaussianBlur(base, (0, 0), 0.8)
    dx, dy = 2.3, -1.4
    M = np.array([[1, 0, dx], [0, 1, dy]], np.float64)
    moved = cv2.warpAffine(base, M, (320, 240), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
    k1 = detect_corners(base, None, 400, 5.0)
    k2 = detect_corners(moved, None, 400, 5.0)
    m = flow_matches(base, moved, k1, k2, fb_px=0.5, snap_px=1.0)
    assert len(m) > 60, len(m)
    d = k2[m[:, 1]] - k1[m[:, 0]]
    inner = (k1[m[:, 0]] > 10).all(1) & (k1[m[:, 0]] < [310, 230]).all(1)
    err = np.linalg.norm(d[inner] - [dx, dy], axis=1)
    assert (err < 1.0).mean() > 0.95 and np.median(err) < 0.3, np.median(err)
    assert len(np.unique(m[:, 1])) == len(m)  # each corner of the second image used once


def test_intrinsics_sources_and_checks(tmp_path):
    import json

    p = tmp_path / "k.json"
    p.write_text(json.dumps({"fx": 300, "fy": 301, "cx": 160, "cy": 120, "width": 320, "height": 240}))
    k = read_intrinsics(p)
    assert (k.fx, k.fy, k.cx, k.cy) == (300, 301, 160, 120)
    assert k.check(320, 240).scaled(2) == (600, 602, 320, 240)
    with pytest.raises(SatSplatError, match="are for 320x240 images but the images are 640x480"):
        k.check(640, 480)
    with pytest.raises(SatSplatError, match="principal point"):
        Intrinsics(300, 300, 500, 120).check(320, 240)
    assert parse_camera_params("300, 300,160,120").fx == 300
    with pytest.raises(SatSplatError, match="four numbers"):
        parse_camera_params("300,300,160")


def test_pose_priors_must_name_the_images(tmp_path):
    names = ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    csv = tmp_path / "p.csv"
    csv.write_text("name,x,y,z,sigma\nframe_00000.png,1,2,3,0.5\nframe_00001.png,4,5,6,0.5\n")
    pr = read_pose_priors(csv, names)
    np.testing.assert_array_equal(pr.positions, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(pr.sigmas, [0.5, 0.5])
    csv.write_text("img_0.png,1,2,3,0.5\n")
    with pytest.raises(SatSplatError, match="not among the images .* make the names match"):
        read_pose_priors(csv, names)
    csv.write_text("frame_00000.png,1,2,3\n")
    with pytest.raises(SatSplatError, match="positive sigma"):
        read_pose_priors(csv, names)
    js = tmp_path / "p.json"
    js.write_text('{"sigma": 2, "frames": [{"name": "frame_00002.png", "position": [0, 0, 1]}]}')
    assert read_pose_priors(js, names).sigmas.tolist() == [2.0]


def test_tracks_follow_a_known_drift_and_are_cut():
    import cv2

    from satsplat_addon.poses.sfm_tracks import common_tracks, track_sequence

    rng = np.random.default_rng(3)
    base = np.zeros((240, 320), np.uint8)
    for _ in range(60):
        x, y = rng.integers(20, 280), rng.integers(20, 200)
        cv2.rectangle(base, (int(x), int(y)), (int(x + rng.integers(8, 30)), int(y + rng.integers(8, 30))),
                      int(rng.integers(40, 255)), -1)
    base = cv2.GaussianBlur(base, (0, 0), 0.8)
    step = np.array([1.3, 0.6])
    frames = [cv2.warpAffine(base, np.array([[1, 0, k * step[0]], [0, 1, k * step[1]]]), (320, 240),
                             flags=cv2.INTER_CUBIC) for k in range(6)]
    pts, ids = track_sequence(frames, [None] * 6, 300, 5.0, fb_px=0.5, max_length=3)
    m = common_tracks(ids[0], ids[2])
    assert len(m) > 40
    err = np.linalg.norm(pts[2][m[:, 1]] - pts[0][m[:, 0]] - 2 * step, axis=1)
    assert np.median(err) < 0.1 and (err < 0.5).mean() > 0.9, np.median(err)
    assert len(common_tracks(ids[0], ids[3])) == 0  # cut after 3 frames: frame 3 starts new ids
    assert len(common_tracks(ids[3], ids[5])) > 40


# ---------------------------------------------------------------- the orbit mapper's geometry

def horn_similarity(src, dst):
    """Similarity (s, R, t) with dst ~ s R src + t by Horn's (1987) closed form with unit quaternions:
    written apart from the project's Umeyama (SVD), so the two cannot share a mistake."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    M = a.T @ b
    (sxx, sxy, sxz), (syx, syy, syz), (szx, szy, szz) = M
    N = np.array([[sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
                  [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
                  [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
                  [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz]])
    w, V = np.linalg.eigh(N)
    q0, qx, qy, qz = V[:, -1]
    R = np.array([[q0 * q0 + qx * qx - qy * qy - qz * qz, 2 * (qx * qy - q0 * qz), 2 * (qx * qz + q0 * qy)],
                  [2 * (qy * qx + q0 * qz), q0 * q0 - qx * qx + qy * qy - qz * qz, 2 * (qy * qz - q0 * qx)],
                  [2 * (qz * qx - q0 * qy), 2 * (qz * qy + q0 * qx), q0 * q0 - qx * qx - qy * qy + qz * qz]])
    s = np.sqrt((b ** 2).sum() / (a ** 2).sum())  # symmetric scale (Horn): exact for noise-free data
    return s, R, mu_d - s * R @ mu_s


def pose_errors(R_got, C_got, R_true, C_true):
    """Centre errors (% of the true centres' spread) and rotation errors (deg) after Horn's alignment."""
    s, Q, u = horn_similarity(C_got, C_true)
    spread = np.sqrt(((C_true - C_true.mean(0)) ** 2).sum(1).mean())
    centre = np.linalg.norm(s * C_got @ Q.T + u - C_true, axis=1) / spread * 100
    rot = [np.degrees(np.arccos(np.clip((np.trace(Rt @ (Rg @ Q.T).T) - 1) / 2, -1, 1)))
           for Rg, Rt in zip(R_got, R_true)]
    return centre, np.array(rot)


def synthetic_orbit(n=24, points=400, visible=5, noise=0.3, seed=0):
    """A closed orbit of n cameras around a cloud of points; each point seen from the `visible`
    frames on either side of the frame it faces (as on a satellite: a face is seen for part of the
    orbit), observations with Gaussian pixel noise."""
    rng = np.random.default_rng(seed)
    cams = orbit_cams(n)
    K = cams[0].K
    X = rng.normal(scale=1.5, size=(points, 3))
    home = rng.integers(0, n, points)
    track, frame, xy = [], [], []
    for p in range(points):
        for d in range(-visible, visible + 1):
            f = (home[p] + d) % n
            uv, z = cams[f].project(X[p:p + 1])
            if z[0] > 0 and 0 <= uv[0, 0] < 320 and 0 <= uv[0, 1] < 240:
                track.append(p)
                frame.append(f)
                xy.append(uv[0] + rng.normal(0, noise, 2))
    return cams, K, X, np.array(track), np.array(frame), np.array(xy)


def test_triangulation_recovers_points_and_drops_a_bad_observation():
    from satsplat_addon.poses.sfm_geometry import triangulate

    cams, K, X, track, frame, xy = synthetic_orbit(12, points=60, noise=0.0)
    R = np.array([c.R for c in cams])
    t = np.array([c.t for c in cams])
    bad = int(np.nonzero(np.bincount(track)[track] >= 5)[0][0])  # an observation of a track seen 5+ times
    xy = xy.copy()
    xy[bad] += [12.0, -7.0]
    got, ok, kept = triangulate(K, R, t, track, frame, xy, np.ones(len(track), bool), len(X), thr_px=1.0)
    assert ok.all()
    np.testing.assert_allclose(got, X, atol=1e-6)  # the bad observation does not pull its point
    assert not kept[bad] and kept.sum() == len(track) - 1
    # rays that meet at less than the minimum angle: no point
    near = [k for k in range(len(track)) if frame[k] in (0, 1)]
    _, ok2, _ = triangulate(K, R, t, track, frame, xy, np.isin(np.arange(len(track)), near), len(X),
                            min_angle_deg=60.0)
    assert not ok2.any()


def test_bundle_adjustment_recovers_a_perturbed_orbit():
    from satsplat_addon.poses.sfm_geometry import bundle_adjust, so3_exp

    cams, K, X, track, frame, xy = synthetic_orbit(24, noise=0.3)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    rng = np.random.default_rng(5)
    Rp = so3_exp(rng.normal(0, np.radians(1.0), (24, 3))) @ R0
    Cp = C0 + rng.normal(0, 0.2, C0.shape)  # 2 % of the orbit radius
    Xp = X + rng.normal(0, 0.05, X.shape)
    before, rot_before = pose_errors(Rp, Cp, R0, C0)
    assert np.median(before) > 1.0 and np.median(rot_before) > 0.5
    R, C, Xo, summary = bundle_adjust(K, Rp, Cp, Xp, frame, track, xy, iterations=50, fixed=[0])
    centre, rot = pose_errors(R, C, R0, C0)
    # 0.3 px noise: a tenth of a percent at most
    assert centre.max() < 0.3 and rot.max() < 0.15, (centre.max(), rot.max())
    assert summary["final_cost"] < 0.05 * summary["initial_cost"]
    # the same minimum as when started at the truth (what the noise alone gives)
    Rt, Ct, _, _ = bundle_adjust(K, R0, C0, X, frame, track, xy, iterations=50, fixed=[0])
    s, Q, u = horn_similarity(C, Ct)
    assert np.abs(s * C @ Q.T + u - Ct).max() < 1e-3 * 10  # 0.01 % of the radius
    np.testing.assert_array_equal(R[0], Rp[0])  # the fixed camera stays
    np.testing.assert_array_equal(C[0], Cp[0])


def test_bundle_adjustment_moves_only_the_free_cameras():
    from satsplat_addon.poses.sfm_geometry import bundle_adjust

    cams, K, X, track, frame, xy = synthetic_orbit(12, points=200, noise=0.2)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    Cp = C0.copy()
    Cp[5] += [0.3, -0.2, 0.1]
    R, C, _, _ = bundle_adjust(K, R0, Cp, X, frame, track, xy, iterations=30, fixed=[k for k in range(12) if k != 5])
    np.testing.assert_array_equal(np.delete(C, 5, 0), np.delete(Cp, 5, 0))
    assert np.linalg.norm(C[5] - C0[5]) < 0.01 < np.linalg.norm(Cp[5] - C0[5])  # the free one went back


def test_orbit_mapper_registers_and_closes_a_synthetic_loop():
    pytest.importorskip("pycolmap")
    from satsplat_addon.poses.sfm_orbit import map_orbit

    cams, K, X, track, frame, xy = synthetic_orbit(36, points=1500, visible=5, noise=0.3, seed=2)
    m = map_orbit(track, frame, xy, K, 36, 320, 240, window=5)
    assert m.registered.all()
    closure = m.log["loop_closure"]
    assert closure["closed"] and closure["common_tracks"] > 50
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    got_C = -np.einsum("nji,nj->ni", m.R, m.t)
    centre, rot = pose_errors(m.R, got_C, R0, C0)
    assert np.median(centre) < 0.1 and centre.max() < 0.3 and rot.max() < 0.1, (centre.max(), rot.max())


def test_orbit_mapper_leaves_out_frames_it_cannot_place():
    pytest.importorskip("pycolmap")
    from satsplat_addon.poses.sfm_orbit import map_orbit

    cams, K, X, track, frame, xy = synthetic_orbit(24, points=800, visible=4, noise=0.3, seed=3)
    lost = 7
    keep = frame != lost  # frame 7 sees nothing at all
    keep &= ~((frame == 8) & (np.arange(len(frame)) % 3 > 0))  # frame 8 sees a third of its points
    m = map_orbit(track[keep], frame[keep], xy[keep], K, 24, 320, 240, window=4)
    assert not m.registered[lost] and m.registered.sum() == 23
    R0 = np.array([c.R for c in cams])[m.registered]
    C0 = np.array([c.center for c in cams])[m.registered]
    centre, _ = pose_errors(m.R[m.registered], -np.einsum("nji,nj->ni", m.R, m.t)[m.registered], R0, C0)
    assert centre.max() < 0.5


def test_flow_tracks_join_corners_into_long_tracks():
    import cv2

    from satsplat_addon.poses.sfm_tracks import flow_tracks

    rng = np.random.default_rng(4)
    base = np.zeros((240, 320), np.uint8)
    for _ in range(60):
        x, y = rng.integers(40, 260), rng.integers(30, 190)
        cv2.rectangle(base, (int(x), int(y)), (int(x + rng.integers(8, 30)), int(y + rng.integers(8, 30))),
                      int(rng.integers(40, 255)), -1)
    base = cv2.GaussianBlur(base, (0, 0), 0.8)
    step = np.array([1.7, -0.9])
    frames = [cv2.warpAffine(base, np.array([[1, 0, k * step[0]], [0, 1, k * step[1]]]), (320, 240),
                             flags=cv2.INTER_CUBIC) for k in range(8)]
    track, frame, xy = flow_tracks(frames, [None] * 8, window=3, closed=False)
    assert len(np.unique(track)) > 40
    # each track's positions follow the known motion: minus it, they stay put
    err = []
    for k in np.unique(track):
        p0 = xy[track == k] - frame[track == k][:, None] * step
        err.append(np.linalg.norm(p0 - np.median(p0, 0), axis=1))
    err = np.concatenate(err)
    # sub-pixel corners re-detected at another sub-pixel phase wander by a few tenths of a pixel
    assert np.median(err) < 0.1 and np.percentile(err, 90) < 0.5 and err.max() < 1.5, np.percentile(err, [50, 90])
    tr, fr = track, frame
    # tracks are joined through shared corners: longer than one corner's reach (window 3 -> 7 frames)
    spans = np.array([fr[tr == k].max() - fr[tr == k].min() for k in np.unique(tr)])
    assert spans.max() == 7
    assert len(np.unique(track * 8 + frame)) == len(track)  # one observation per track and frame


def test_loop_closure_removes_a_drift_spread_along_the_chain():
    pytest.importorskip("pycolmap")
    from satsplat_addon.poses.sfm_orbit import _close_loop, _State

    cams, K, X, track, frame, xy = synthetic_orbit(36, points=1500, visible=5, noise=0.0, seed=6)
    n = 36
    st = _State(K, n, track, frame, xy, 320, 240)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    # drift: frame k placed by the similarity D^(k/35) (8 deg about an oblique axis, scale 1.05, a shift)
    axis = np.array([0.3, 1.0, 0.5]) / np.linalg.norm([0.3, 1.0, 0.5])
    for k in range(n):
        p = k / (n - 1)
        Q = rot(axis, 8.0 * p)
        s, u = 1.05 ** p, p * np.array([0.4, -0.2, 0.3])
        # world points move as x' = s Q x + u: the camera that sees x' as c saw x
        st.R[k] = R0[k] @ Q.T
        st.t[k] = s * (R0[k] @ -C0[k]) - R0[k] @ Q.T @ u
    st.reg[:] = True
    before, _ = pose_errors(st.R, -np.einsum("nji,nj->ni", st.R, st.t), R0, C0)
    info = _close_loop(st, list(range(n)), 10)
    after, rot_after = pose_errors(st.R, -np.einsum("nji,nj->ni", st.R, st.t), R0, C0)
    # the first estimate of the drift (from points near either end) is close; the passes after it finish the job
    assert info["closed"] and 6.5 < info["rotation_deg"] < 9.5 and abs(info["scale"] - 1 / 1.05) < 0.02, info
    assert before.max() > 5.0 and after.max() < 0.3 and rot_after.max() < 0.05, (before.max(), after.max(), info)


def test_edge_whitening_points_across_an_edge_and_keeps_corners_isotropic():
    from satsplat_addon.poses.sfm_tracks import edge_whitening

    # a bright half-plane whose edge runs at 30 degrees through the image centre, and a square corner
    h, w = 120, 160
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    normal = np.array([np.cos(np.radians(120)), np.sin(np.radians(120))])  # across an edge running at 30 deg
    edge = (((xx - 80) * normal[0] + (yy - 60) * normal[1]) > 0) * 200.0 + 20.0
    corner = np.full((h, w), 20.0)
    corner[60:, 80:] = 200.0
    import cv2

    grays = [cv2.GaussianBlur(im, (0, 0), 1.0).astype(np.uint8) for im in (edge, corner)]
    W = edge_whitening(grays, np.array([0, 1]), np.array([[80.0, 60.0], [80.0, 60.0]]))
    assert abs(abs(W[0, 0] @ normal) - 1.0) < 0.02  # row 0: across the edge, unit weight
    assert np.linalg.norm(W[0, 1]) < 0.1  # along the edge: almost no weight
    assert abs(W[0, 1] @ normal) < 0.03 * np.linalg.norm(W[0, 1])  # ... and along it (within 2 deg)
    assert abs(W[0, 0] @ W[0, 1]) < 1e-9  # the two rows are orthogonal
    assert np.linalg.norm(W[1, 1]) > 0.5  # a corner is located both ways
    # an observation sliding along the edge is not an error after whitening; across it, it is
    slide = 3.0 * np.array([normal[1], -normal[0]])
    assert np.linalg.norm(W[0] @ slide) < 0.3 and np.linalg.norm(W[0] @ (3.0 * normal)) > 2.9


def test_whitened_bundle_adjustment_ignores_slides_along_edges():
    """Observations displaced by 2 px along a known direction each (points sliding along edges):
    whitened by that direction, bundle adjustment from the truth stays at the truth; unwhitened it
    moves away (the reference: the constructed scene)."""
    from satsplat_addon.poses.sfm_geometry import bundle_adjust, reprojection_errors

    cams, K, X, track, frame, xy = synthetic_orbit(24, noise=0.05, seed=3)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    t0 = np.array([c.t for c in cams])
    rng = np.random.default_rng(4)
    # each point slides one way in the image (a direction per point), by an amount that grows along the orbit
    ang = rng.uniform(0, np.pi, X.shape[0])[track]
    along = np.stack([np.cos(ang), np.sin(ang)], 1)
    slid = xy + along * (2.0 * np.sin(2 * np.pi * frame / 24.0))[:, None]
    W = np.stack([np.stack([-along[:, 1], along[:, 0]], 1), 1e-3 * along], 1)
    e, _ = reprojection_errors(K, R0, t0, X[track], frame, slid, W)
    assert e.max() < 0.5  # whitened, the slides are (almost) not errors
    R1, C1, _, _ = bundle_adjust(K, R0, C0, X, frame, track, slid, iterations=50, fixed=[0], whiten=W)
    R2, C2, _, _ = bundle_adjust(K, R0, C0, X, frame, track, slid, iterations=50, fixed=[0])
    c1, r1 = pose_errors(R1, C1, R0, C0)
    c2, r2 = pose_errors(R2, C2, R0, C0)
    assert c1.max() < 0.1 and r1.max() < 0.05, (c1.max(), r1.max())
    assert c2.max() > 3 * c1.max() and r2.max() > 3 * r1.max(), (c2.max(), c1.max(), r2.max(), r1.max())


def test_bundle_adjustment_with_every_camera_fixed_refines_the_points_only():
    from satsplat_addon.poses.sfm_geometry import bundle_adjust

    cams, K, X, track, frame, xy = synthetic_orbit(12, points=100, noise=0.0)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    Xp = X + np.random.default_rng(2).normal(0, 0.05, X.shape)
    R, C, Xo, _ = bundle_adjust(K, R0, C0, Xp, frame, track, xy, iterations=30, fixed=range(12))
    np.testing.assert_array_equal(R, R0)
    np.testing.assert_array_equal(C, C0)
    np.testing.assert_allclose(Xo, X, atol=1e-6)


def test_orbit_mapper_with_whitening_is_not_bent_by_points_sliding_along_edges():
    """Half of the points slide along a near-vertical edge direction of their own as the view moves
    (0.5 px a frame), as corners on the straight vertical silhouettes of a bus do: whitened by
    those directions the orbit mapper places the cameras as from clean tracks; unwhitened it bends."""
    pytest.importorskip("pycolmap")
    from satsplat_addon.poses.sfm_orbit import map_orbit

    cams, K, X, track, frame, xy = synthetic_orbit(36, points=1500, visible=5, noise=0.3, seed=2)
    rng = np.random.default_rng(7)
    slides = rng.random(len(X)) < 0.5
    ang = np.pi / 2 + rng.normal(0, 0.2, len(X))
    along = np.stack([np.cos(ang), np.sin(ang)], 1)[track]
    first = np.full(len(X), 10 ** 6)
    np.minimum.at(first, track, np.where(frame > 30, frame - 36, frame))  # the track's first frame, across the wrap
    offset = (np.where(frame - first[track] > 18, frame - 36, frame) - first[track]).astype(float)
    slid = xy + (slides[track] * 0.5 * offset)[:, None] * along
    W = np.tile(np.eye(2), (len(track), 1, 1))
    W[slides[track]] = np.stack([np.stack([-along[:, 1], along[:, 0]], 1), 0.03 * along], 1)[slides[track]]
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])

    def errors(m):
        return pose_errors(m.R, -np.einsum("nji,nj->ni", m.R, m.t), R0, C0)

    white = map_orbit(track, frame, slid, K, 36, 320, 240, window=5, whiten=W)
    plain = map_orbit(track, frame, slid, K, 36, 320, 240, window=5)
    assert white.registered.all()
    cw, rw = errors(white)
    cp, rp = errors(plain) if plain.registered.all() else (np.array([np.inf]), np.array([np.inf]))
    assert np.median(cw) < 0.15 and cw.max() < 0.4 and rw.max() < 0.15, (np.median(cw), cw.max(), rw.max())
    assert np.median(cp) > 2 * np.median(cw), (np.median(cp), np.median(cw))


def _plane_views(angles_deg, n_frames, seed=0):
    """A textured plane z = 0 (Gaussian blobs) seen from cameras 10 units away on an arc around the
    y axis, rendered exactly (each pixel's ray meets the plane); frames past the arc are black."""
    rng = np.random.default_rng(seed)
    cx, cy, amp = rng.uniform(-4, 4, 120), rng.uniform(-3, 3, 120), rng.uniform(40, 200, 120)
    sig = rng.uniform(0.08, 0.25, 120)
    K = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    R, t, grays = [], [], []
    v, u = np.mgrid[0:240, 0:320]
    pix = np.stack([u + 0.5, v + 0.5, np.ones_like(u, float)], -1).reshape(-1, 3)  # COLMAP pixels
    for k in range(n_frames):
        a = np.deg2rad(angles_deg[k]) if k < len(angles_deg) else 0.0
        c = 10.0 * np.array([np.sin(a), 0.0, -np.cos(a)])
        Rk = look_at_rotation(c, np.zeros(3), np.array([0.0, -1.0, 0.0]))
        R.append(Rk)
        t.append(-Rk @ c)
        if k >= len(angles_deg):
            grays.append(np.zeros((240, 320), np.uint8))
            continue
        d = pix @ np.linalg.inv(K).T @ Rk  # rays in the world (rows: R^T K^-1 x)
        s = -c[2] / d[:, 2]
        P = c + s[:, None] * d
        img = np.zeros(len(P))
        for x0, y0, a0, s0 in zip(cx, cy, amp, sig):
            img += a0 * np.exp(-((P[:, 0] - x0) ** 2 + (P[:, 1] - y0) ** 2) / (2 * s0 ** 2))
        grays.append(np.clip(img, 0, 255).reshape(240, 320).round().astype(np.uint8))
    return K, np.array(R), np.array(t), grays


def test_reference_patches_find_the_true_positions_through_a_perspective_change():
    from satsplat_addon.poses.sfm_geometry import project
    from satsplat_addon.poses.sfm_tracks import reference_patch_positions

    angles = [-24.0, -12.0, 0.0, 12.0, 24.0]  # the plane faces the middle camera
    K, R, t, grays = _plane_views(angles, 12)
    rng = np.random.default_rng(1)
    X = np.concatenate([rng.uniform(-2.5, 2.5, (80, 2)), np.zeros((80, 1))], 1)
    track = np.repeat(np.arange(80), 5)
    frame = np.tile(np.arange(5), 80)
    true, _ = project(K, R, t, X[track], frame)
    moved = frame != 2
    xy = true.copy()
    xy[moved] += 0.8 * np.stack([np.cos(a := rng.uniform(0, 2 * np.pi, moved.sum())), np.sin(a)], 1)
    out, done = reference_patch_positions(grays, K, R, t, X, track, frame, xy, np.ones(len(track), bool))
    assert done[~moved].all() and np.allclose(out[~moved], xy[~moved])  # the middle views are the references
    assert np.array_equal(out[~done], xy[~done])  # what did not converge keeps its position
    got = done & moved
    assert got.sum() > 0.7 * moved.sum(), got.sum()
    err = np.linalg.norm(out[got] - true[got], axis=1)
    assert np.median(err) < 0.07 and np.percentile(err, 90) < 0.25, np.percentile(err, [50, 90])
    # without the warp (every view taken as the reference's): the 24 deg views are matched worse
    flat = np.tile(np.eye(3), (12, 1, 1))
    out2, done2 = reference_patch_positions(grays, K, flat, np.tile([0.0, 0.0, 10.0], (12, 1)), X, track, frame, xy,
                                            np.ones(len(track), bool))
    far = got & done2 & (np.abs(frame - 2) == 2)
    assert np.median(np.linalg.norm(out2[far] - true[far], axis=1)) > 2 * np.median(
        np.linalg.norm(out[far] - true[far], axis=1))
    with pytest.raises(SatSplatError, match="patch reference"):
        reference_patch_positions(grays, K, R, t, X, track, frame, xy, np.ones(len(track), bool), reference="x")


def test_patch_rounds_need_the_orbit_mapper():
    from satsplat_addon.poses.sfm import SfmOptions

    with pytest.raises(SatSplatError, match="orbit mapper"):
        SfmOptions(patch_rounds=1).check()  # no intrinsics: pycolmap's mapper
    SfmOptions(patch_rounds=1, intrinsics=Intrinsics(300, 300, 160, 120, 320, 240)).check()


@pytest.mark.parametrize("missing", ["pycolmap", "scipy", "numba"])
def test_sfm_without_its_dependencies_names_the_one_to_install(tmp_path, monkeypatch, missing):
    import sys

    from satsplat_addon.poses.sfm import run_sfm

    monkeypatch.setitem(sys.modules, missing, None)  # `import missing` raises ImportError
    with pytest.raises(SatSplatError, match=f"{missing} is not installed \\(pip install {missing}\\); needed for"):
        run_sfm(tmp_path / "images", tmp_path / "out")
    assert not (tmp_path / "out").exists()
