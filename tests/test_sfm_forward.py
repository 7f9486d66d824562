"""The orbit mapper's forward mode (a closed orbit grown forward all round from the seed, frames that
PnP cannot place predicted by constant motion) checked against the truth of synthetic orbits, and
its pieces: the pose prior of the bundle adjustment, the tracks cut before the seed."""

import numpy as np
import pytest

from test_sfm_parts import pose_errors, synthetic_orbit


def _rot_deg(Ra, Rb):
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1.0) / 2.0, -1.0, 1.0))))


def test_bundle_adjustment_prior_pulls_only_where_the_observations_allow():
    from satsplat_addon.poses.sfm_geometry import bundle_adjust, so3_exp

    cams, K, X, track, frame, xy = synthetic_orbit(12, points=200, noise=0.0, seed=8)
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    fixed = [k for k in range(12) if k != 5]
    Rp, Cp = R0.copy(), C0.copy()
    Rp[5] = so3_exp(np.radians([1.0, -0.5, 0.8])) @ R0[5]
    Cp[5] = C0[5] + [0.3, -0.2, 0.1]
    # a prior at the truth, loose: the noise-free observations alone decide, the camera goes back
    R, C, _, _ = bundle_adjust(K, Rp, Cp, X, frame, track, xy, iterations=40, fixed=fixed,
                               prior=([5], R0[5:6], C0[5:6], np.radians(10.0), 10.0))
    assert np.linalg.norm(C[5] - C0[5]) < 1e-3 and _rot_deg(R[5], R0[5]) < 1e-3
    # a prior far tighter than a pixel, at the perturbed pose: it holds the camera there
    R, C, _, _ = bundle_adjust(K, Rp, Cp, X, frame, track, xy, iterations=40, fixed=fixed,
                               prior=([5], Rp[5:6], Cp[5:6], 1e-7, 1e-7))
    assert np.linalg.norm(C[5] - Cp[5]) < 1e-4 and _rot_deg(R[5], Rp[5]) < 1e-4
    # a prior on a fixed camera changes nothing
    R, C, _, _ = bundle_adjust(K, Rp, Cp, X, frame, track, xy, iterations=40, fixed=fixed,
                               prior=([3], Rp[5:6], Cp[5:6], 1e-7, 1e-7))
    np.testing.assert_array_equal(C[3], Cp[3])
    assert np.linalg.norm(C[5] - C0[5]) < 1e-3


def test_cut_tracks_splits_only_the_tracks_across_the_cut():
    from satsplat_addon.poses.sfm_orbit import cut_tracks

    n, a = 20, 5  # the cut before frame 5: frames 5.. are the chain's start, ..4 its end
    track = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3])
    frame = np.array([3, 4, 5, 6, 10, 11, 12, 13, 14, 15, 1, 2])
    got = cut_tracks(track, frame, a, n)
    # track 0 runs across the cut: its observations before the cut continue as a new track (4)
    np.testing.assert_array_equal(got, [4, 4, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3])


def test_prediction_places_a_frame_without_three_view_tracks():
    pytest.importorskip("pycolmap")
    from satsplat_addon.poses.sfm_orbit import _State

    n = 36
    cams, K, X, track, frame, xy = synthetic_orbit(n, points=1500, visible=5, noise=0.3, seed=9)
    f = 12
    # every track frame 12 sees starts at frame 11: no point is triangulated before 12 is placed
    seen = np.isin(track, track[frame == f])
    keep = ~(seen & (frame < 11))
    track, frame, xy = track[keep], frame[keep], xy[keep]
    st = _State(K, n, track, frame, xy, 320, 240)
    R0 = np.array([c.R for c in cams])
    t0 = np.array([c.t for c in cams])
    C0 = np.array([c.center for c in cams])
    st.R[:f], st.t[:f], st.reg[:f] = R0[:f], t0[:f], True
    st.triangulate(2.0)
    assert st.pnp(f, 2.0, 10) is None  # PnP has nothing to work with
    step = float(np.linalg.norm(C0[f] - C0[f - 1]))
    # the raw constant-motion guess (the orbit bends out of its plane: not exact)
    Rm = R0[f - 1] @ R0[f - 2].T
    guess_C = -(Rm @ R0[f - 1]).T @ (Rm @ t0[f - 1] + t0[f - 1] - Rm @ t0[f - 2])
    guess_err = np.linalg.norm(guess_C - C0[f])
    got = st.predicted(f, back=False, closed=True, step=step, min_inliers=10)
    assert got is not None and got >= 10 and st.reg[f]
    C = -st.R[f].T @ st.t[f]
    # the two-view tracks with frame 11 fix the rotation and the direction of the step, the prior its
    # length: the guess (0.19 of a step off here) comes about halfway to the truth (0.11)
    assert np.linalg.norm(C - C0[f]) < 0.15 * step and np.linalg.norm(C - C0[f]) < 0.7 * guess_err
    assert _rot_deg(st.R[f], R0[f]) < 0.3
    # a frame that sees nothing is not placed, and the state is left as it was
    st2 = _State(K, n, track[~(frame == f + 1)], frame[~(frame == f + 1)], xy[~(frame == f + 1)], 320, 240)
    st2.R[:f + 1], st2.t[:f + 1], st2.reg[:f + 1] = st.R[:f + 1], st.t[:f + 1], True
    st2.triangulate(2.0)
    X2 = st2.X.copy()
    assert st2.predicted(f + 1, back=False, closed=True, step=step, min_inliers=10) is None
    assert not st2.reg[f + 1] and np.array_equal(st2.X, X2)


def test_forward_mode_crosses_a_stretch_without_three_view_tracks_and_closes_the_loop():
    pytest.importorskip("pycolmap")
    from satsplat_addon.poses.sfm_orbit import map_orbit

    n = 36
    cams, K, X, track, frame, xy = synthetic_orbit(n, points=2500, visible=5, noise=0.3, seed=10)
    # frames 20-23 see only points that live for two consecutive frames: no PnP there from either side
    weak = np.isin(frame, [20, 21, 22, 23])
    inweak = np.isin(track, track[weak])
    keep = ~inweak
    rng = np.random.default_rng(11)
    for g in (19, 20, 21, 22, 23):  # two-frame tracks g -> g+1, 40 of them
        both = np.intersect1d(track[frame == g], track[frame == g + 1])
        both = rng.permutation(both)[:40]
        keep |= np.isin(track, both) & np.isin(frame, [g, g + 1])
        keep &= ~(np.isin(track, both) & ~np.isin(frame, [g, g + 1]))
    track, frame, xy = track[keep], frame[keep], xy[keep]
    track = np.unique(track, return_inverse=True)[1]
    m = map_orbit(track, frame, xy, K, n, 320, 240, window=5)
    assert m.log["mode"] == "forward", m.log.get("mode")
    assert m.registered.all(), np.nonzero(~m.registered)[0]
    closure = m.log["loop_closure"]
    assert closure["closed"] and closure["common_tracks"] > 50, closure
    R0 = np.array([c.R for c in cams])
    C0 = np.array([c.center for c in cams])
    centre, rot = pose_errors(m.R, -np.einsum("nji,nj->ni", m.R, m.t), R0, C0)
    assert np.median(centre) < 1.0 and centre.max() < 3.0, (np.median(centre), centre.max())
    # the smooth-path prior (on by default) is what places the weak stretch: without it the worst frame
    # is more than twice as far off (measured 1.40 % against 0.47 %, 0.46 deg against 0.30 deg)
    assert m.log["path_prior"]["strength"] == 1.0 and m.log["path_prior"]["windows"] == n
    m0 = map_orbit(track, frame, xy, K, n, 320, 240, window=5, smooth=0.0)
    assert m0.registered.all() and m0.log["path_prior"] == {}
    centre0, rot0 = pose_errors(m0.R, -np.einsum("nji,nj->ni", m0.R, m0.t), R0, C0)
    assert centre.max() < 0.5 * centre0.max() and rot.max() < 0.8 * rot0.max(), (centre0.max(), rot0.max())
    # without the forward mode the fronts meet in the weak stretch and it stays unregistered
    m2 = map_orbit(track, frame, xy, K, n, 320, 240, window=5, forward=False)
    assert not m2.registered.all() and not m2.log["loop_closure"].get("closed")


def test_report_names_the_predicted_frames():
    from satsplat_addon.poses.sfm_report import SfmReport

    r = SfmReport(images=84, registered=84, unregistered=[], models=[84], points=10, mean_reprojection_error_px=0.5,
                  track_length_mean=3.0, track_length_median=3.0, track_length_max=9, seconds=1.0, settings={},
                  mapping={"mode": "forward", "predicted_registrations": [43, 58],
                           "loop_closure": {"closed": True, "common_tracks": 222, "rotation_deg": 38.0, "scale": 0.94}})
    assert "2 frames placed by constant motion where PnP failed (43, 58" in r.summary()
    r.mapping["predicted_registrations"] = []
    assert "constant motion" not in r.summary()
