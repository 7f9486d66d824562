"""Registration through depth (issue 12): render boxes mapped into the real frame, against textbook
parallax (a camera moved by b sees a plane at depth Z shifted by f b / Z, and scaled by Z / (Z - d)
when it moves d closer), and the ensemble's use of it: depth on every box, the 2D-offset fallback
for boxes on empty pixels, and the errors when there is no depth."""

import numpy as np
import pytest

from satsplat_addon.cameras import Camera
from satsplat_addon.detections import CLASS_ID, Detections
from satsplat_addon.ensemble import SatSplatParams, satsplat_yolo
from satsplat_addon.ensemble.registration import (FrameGeometry, RenderView, box_pixels, check_geometry, map_box,
                                                  map_boxes, weighted_quantile)
from satsplat_addon.errors import SatSplatError

ANT, BODY = CLASS_ID["antenna"], CLASS_ID["body"]
W, H, F = 320, 240, 200.0
ZB, ZA = 10.0, 5.0  # body and antenna depths: a baseline of 0.25 shifts them by 5 and 10 px
B = np.array([100.0, 80, 220, 180])
A = np.array([140.0, 60, 170, 90])


def cam(centre=(0.0, 0.0, 0.0), name="c.png") -> Camera:
    """Camera looking down +z from ``centre`` (R = I, so t = -centre)."""
    return Camera(F, F, W / 2, H / 2, W, H, np.eye(3), -np.asarray(centre, float), name)


def paint(planes) -> tuple[np.ndarray, np.ndarray]:
    """Depth and alpha maps of axis-aligned rectangles (render pixel boxes with integer edges) at their
    depths, painted back to front."""
    depth, alpha = np.zeros((H, W)), np.zeros((H, W))
    for box, z in sorted(planes, key=lambda p: -p[1]):
        x1, y1, x2, y2 = (int(v) for v in box)
        depth[y1:y2, x1:x2], alpha[y1:y2, x1:x2] = z, 1.0
    return depth, alpha


def shifted(box, b, z):
    """The real-frame ``box`` of a plane at depth ``z`` seen from a camera moved by ``b`` along x."""
    s = -F * b / z
    return np.asarray(box, float) + [s, 0, s, 0]


def render_of(b, planes_real):
    """A render from a camera moved by ``b`` along x: its view, its boxes of the real-frame planes."""
    boxes = [shifted(box, b, z) for box, z in planes_real]
    depth, alpha = paint(list(zip(boxes, [z for _, z in planes_real])))
    return RenderView(cam((b, 0, 0), f"r{b:g}.png"), depth, alpha), boxes


@pytest.mark.parametrize("extent", ["points", "centre"])
def test_a_plane_seen_from_a_moved_camera_maps_back_by_its_parallax(extent):
    view, (box,) = render_of(0.5, [(B, ZB)])
    mapped = map_box(box, view, cam(), extent=extent)
    np.testing.assert_allclose(box - B, [-10, 0, -10, 0])  # f b / Z = 200 * 0.5 / 10
    np.testing.assert_allclose(mapped, B, atol=1e-9)


@pytest.mark.parametrize("extent", ["points", "centre"])
def test_a_closer_camera_scales_the_box_by_the_depth_ratio(extent):
    """The render camera 2 units behind the real one: the real one sees the plane 10/8 larger about
    the principal point (u' - cx = (u - cx) Z / (Z - d))."""
    box = np.array([140.0, 100, 180, 140])  # pixel-aligned, around the principal point (160, 120)
    depth, alpha = paint([(box, ZB)])
    view = RenderView(cam((0, 0, -2.0)), depth, alpha)
    z_real = ZB - 2.0  # the plane is at view depth 10 from the render camera, 8 from the real one
    expected = np.array([160 + (140 - 160) * ZB / z_real, 120 + (100 - 120) * ZB / z_real,
                         160 + (180 - 160) * ZB / z_real, 120 + (140 - 120) * ZB / z_real])
    np.testing.assert_allclose(map_box(box, view, cam((0, 0, 0.0)), extent=extent), expected, atol=1e-9)


def test_the_part_in_front_follows_its_own_parallax_not_the_background_in_its_box():
    """An L-shaped antenna (depth 5) whose box also holds the body behind it (depth 10): only the
    antenna's pixels count, so the box moves by the antenna's parallax (10 px), not the body's (5 px)."""
    b = -0.25
    body, ant = shifted(B, b, ZB), shifted(A, b, ZA)
    depth, alpha = paint([(body, ZB)])
    x1, y1, x2, y2 = (int(v) for v in ant)
    for sl in (np.s_[y1:y1 + 8, x1:x2], np.s_[y1:y2, x1:x1 + 8]):  # the L: top strip and left strip
        depth[sl], alpha[sl] = ZA, 1.0
    assert (depth[y1:y2, x1:x2] == ZB).sum() > 100  # the body shows in the antenna's box
    view = RenderView(cam((b, 0, 0)), depth, alpha)
    np.testing.assert_allclose(map_box(ant, view, cam()), A, atol=1e-9)
    np.testing.assert_allclose(map_box(ant, view, cam(), extent="centre"), A, atol=1e-9)
    # with a band so wide that the body's pixels join in, the box reaches out by the parallax difference
    wide = map_box(ant, view, cam(), band=10.0)
    np.testing.assert_allclose(wide, A + [0, 0, 5, 0], atol=1e-9)


def test_a_box_on_empty_pixels_cannot_be_mapped_and_keeps_its_coordinates():
    view, (box,) = render_of(0.5, [(B, ZB)])
    empty = np.array([5.0, 5, 25, 25])
    assert map_box(empty, view, cam()) is None
    out, ok = map_boxes(np.stack([box, empty]), view, cam())
    assert ok.tolist() == [True, False]
    np.testing.assert_allclose(out[1], empty)
    # alpha below the threshold is no depth
    faint = RenderView(view.camera, view.depth, view.alpha * 0.4)
    assert map_box(box, faint, cam(), min_alpha=0.5) is None
    assert map_box(box, faint, cam(), min_alpha=0.3) is not None


def test_points_behind_the_real_camera_are_not_mapped():
    view, (box,) = render_of(0.5, [(B, ZB)])
    behind = Camera(F, F, W / 2, H / 2, W, H, np.diag([-1.0, 1.0, -1.0]), np.zeros(3), "back.png")
    assert map_box(box, view, behind) is None


def test_box_pixels_take_the_centres_inside_the_box():
    cols, rows = box_pixels(np.array([10.0, 20, 13, 22]), W, H)
    assert cols.tolist() == [10, 11, 12] and rows.tolist() == [20, 21]
    cols, _ = box_pixels(np.array([10.6, 0, 12.4, 1]), W, H)  # centres 11.5 only
    assert cols.tolist() == [11]
    cols, rows = box_pixels(np.array([-5.0, -5, 2, 1]), W, H)  # clipped to the image
    assert cols.tolist() == [0, 1] and rows.tolist() == [0]


def test_weighted_quantile_against_sorting_repeated_values():
    rng = np.random.default_rng(0)
    v = rng.normal(size=30)
    k = rng.integers(1, 5, size=30)
    for q in (0.0, 0.1, 0.25, 0.5, 0.9, 1.0):
        expanded = np.sort(np.repeat(v, k))
        ref = expanded[max(0, int(np.ceil(q * len(expanded))) - 1)]
        assert weighted_quantile(v, k.astype(float), q) == ref


def test_render_view_and_geometry_are_checked():
    with pytest.raises(SatSplatError, match="depth map is"):
        RenderView(cam(), np.zeros((10, 10)), np.zeros((H, W)))
    with pytest.raises(SatSplatError, match="NaN"):
        RenderView(cam(), np.full((H, W), np.nan), np.zeros((H, W)))
    with pytest.raises(SatSplatError, match="RenderView"):
        FrameGeometry(cam(), ["not a view"])
    view, _ = render_of(0.5, [(B, ZB)])
    blank = RenderView(cam(), np.zeros((H, W)), np.zeros((H, W)))
    with pytest.raises(SatSplatError, match="needs each frame's geometry"):
        check_geometry(None, 2, 0.5)
    with pytest.raises(SatSplatError, match="1 render views for 2 renders"):
        check_geometry(FrameGeometry(cam(), [view]), 2, 0.5)
    with pytest.raises(SatSplatError, match="none of the frame's 2 renders has depth"):
        check_geometry(FrameGeometry(cam(), [blank, blank]), 2, 0.5)
    assert check_geometry(FrameGeometry(cam(), [blank, view]), 2, 0.5) is not None


# ------------------------------------------------------------------------------------------ the ensemble
BASELINES = (0.25, -0.25, 0.5, -0.5, 0.75)


def frame(extra_empty: bool = False):
    """A real frame (body, antenna) and five renders from cameras moved along x by BASELINES: the body
    (depth 10) moves 5-15 px between renders, the antenna (depth 5) twice as much."""
    real = Detections(np.stack([B, A]), [BODY, ANT], [0.9, 0.6])
    renders, views = [], []
    for k, b in enumerate(BASELINES):
        view, (body, ant) = render_of(b, [(B, ZB), (A, ZA)])
        boxes, classes, scores = [body, ant], [BODY, ANT], [0.8, 0.7]
        if extra_empty and k == 0:  # a detection on empty space in render 0
            boxes.append(np.array([10.0, 200, 30, 220]))
            classes.append(ANT)
            scores.append(0.5)
        renders.append(Detections(np.stack(boxes), classes, scores))
        views.append(view)
    return real, renders, FrameGeometry(cam(), views)


def rows(res):
    return {int(c): (b, o) for b, c, o in zip(res.detections.boxes, res.detections.classes, res.origin)}


def test_depth_registration_lines_up_a_part_the_2d_offset_cannot():
    real, renders, geo = frame()
    p = SatSplatParams(group_iou=0.5)
    offset = satsplat_yolo(real, renders, p, geometry=geo)
    depth = satsplat_yolo(real, renders, SatSplatParams(registration="depth"), geometry=geo)
    # offset: the antenna boxes spread over 10-30 px apart (IoU < 0.5): no group, the real box is demoted
    assert rows(offset)[ANT][1] == "kept_downweighted"
    # depth: every render box lands on the real one; the fused boxes are the real boxes exactly
    assert depth.info["registration"] == {"method": "depth", "mapped": 10, "fallback": [], "fallback_offset": None}
    assert depth.info["offset"]["source"] == "registered"
    for cls, box in ((BODY, B), (ANT, A)):
        got, origin = rows(depth)[cls]
        assert origin == "fused"
        np.testing.assert_allclose(got, box, atol=1e-9)
    assert {g["class"]: g["n_members"] for g in depth.info["groups"]} == {BODY: 5, ANT: 5}


def test_offset_registration_ignores_the_geometry():
    real, renders, geo = frame()
    with_geo = satsplat_yolo(real, renders, SatSplatParams(), geometry=geo)
    without = satsplat_yolo(real, renders, SatSplatParams())
    np.testing.assert_array_equal(with_geo.detections.boxes, without.detections.boxes)
    assert with_geo.info["registration"] == {"method": "offset"}


def test_a_box_without_depth_falls_back_to_the_offset_that_offset_registration_measures():
    real, renders, geo = frame(extra_empty=True)
    p = SatSplatParams(registration="depth", min_members=1, add_min_members=1, add_min_purity=0.0,
                       min_purity=0.0)
    res = satsplat_yolo(real, renders, p, geometry=geo)
    reg = res.info["registration"]
    assert reg["mapped"] == 10 and reg["fallback"] == [[0, 2]]
    # registration 'offset' on the same frame measures its shift on the body groups
    ref = satsplat_yolo(real, renders, SatSplatParams(min_members=1, add_min_members=1, add_min_purity=0.0,
                                                      min_purity=0.0)).info["offset"]
    # by hand: the five render bodies are shifted by -5, 5, -10, 10, -15 px: their group's mean by -3
    assert ref == {"dx": 3.0, "dy": 0.0, "source": "anchor", "pairs": 1}
    assert reg["fallback_offset"] == ref
    moved = [g for g in res.info["groups"] if g["members"] == [(0, 2)]]
    np.testing.assert_allclose(moved[0]["render_box"], [13.0, 200, 33, 220])


def test_depth_registration_without_depth_is_an_error_not_an_empty_result():
    real, renders, geo = frame()
    with pytest.raises(SatSplatError, match="needs each frame's geometry"):
        satsplat_yolo(real, renders, SatSplatParams(registration="depth"))
    blank = FrameGeometry(cam(), [RenderView(v.camera, np.zeros((H, W)), np.zeros((H, W))) for v in geo.views])
    with pytest.raises(SatSplatError, match="has depth"):
        satsplat_yolo(real, renders, SatSplatParams(registration="depth"), geometry=blank)


def test_registration_parameters_are_checked():
    for bad in (dict(registration="homography"), dict(depth_extent="hull"), dict(depth_min_alpha=0.0),
                dict(depth_quantile=1.5), dict(depth_band=-1.0)):
        with pytest.raises(SatSplatError):
            SatSplatParams(**bad)


def test_the_search_chooses_the_registration_on_validation_when_frames_have_geometry():
    from satsplat_addon.ensemble import DEFAULT_GRID, Split, default_grid, grid_search

    assert default_grid(False) == DEFAULT_GRID and default_grid(True)["registration"] == ("offset", "depth")
    real, renders, geo = frame()
    reals, rends, geos = [real] * 4, [renders] * 4, [geo] * 4
    gts = [Detections(np.stack([B, A]), [BODY, ANT])] * 4

    def score(preds, gt):  # the antenna's score: fused (1.0) when registered, demoted (0.3) when not
        return float(np.mean([p.scores[p.classes == ANT].max() for p in preds]))

    split = Split((0, 1), (2, 3))
    res = grid_search(reals, rends, gts, score, split, {"registration": ("offset", "depth")}, geometry=geos)
    assert [r["val_score"] for r in res.table] == [pytest.approx(0.3), 1.0]
    assert res.params.registration == "depth" and res.test_score == 1.0
    full = grid_search(reals, rends, gts, score, split, geometry=geos)
    assert len(full.table) == 2 * len(grid_search(reals, rends, gts, score, split).table)
    with pytest.raises(SatSplatError, match="needs each frame's geometry"):
        grid_search(reals, rends, gts, score, split, {"registration": ("depth",)})
