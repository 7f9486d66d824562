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
