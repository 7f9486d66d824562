"""The grouping and fusion options of issue 12 (average linkage, real-seeded groups, fusion confidence,
class-aware classes, untouched real classes), each on a hand-built frame whose answer is computed by
hand, and the staged search that tunes them on validation frames only."""

import numpy as np
import pytest

from satsplat_addon.boxes import box_iou
from satsplat_addon.detections import CLASS_ID, Detections
from satsplat_addon.ensemble import OPTION_AXES, SatSplatParams, Split, satsplat_yolo, staged_search
from satsplat_addon.ensemble.grouping import RenderPool, group_renders
from satsplat_addon.errors import SatSplatError

ANT, BODY, SOLAR, THR = (CLASS_ID[k] for k in ("antenna", "body", "solar_panel", "thruster"))


def det(boxes, classes, scores):
    return Detections(np.asarray(boxes, float).reshape(-1, 4), classes, scores)


def by_origin(res):
    d = res.detections
    return sorted((o, int(c), tuple(np.round(b, 9)), round(float(s), 9))
                  for o, c, b, s in zip(res.origin, d.classes, d.boxes, d.scores))


# ------------------------------------------------------------------------------------------ grouping
def test_average_linkage_takes_a_box_that_misses_one_member():
    """a-b and a-c overlap by 0.6, b-c by 1/3: complete linkage (0.45) keeps c out of {a, b}; its mean
    IoU with them, (0.6 + 1/3) / 2 = 0.467, lets it in with average linkage."""
    a, b, c = [0, 0, 10, 10], [2.5, 0, 12.5, 10], [-2.5, 0, 7.5, 10]
    iou = box_iou(np.array([a, b, c], float), np.array([a, b, c], float))
    assert iou[0, 1] == pytest.approx(0.6) and iou[0, 2] == pytest.approx(0.6) and iou[1, 2] == pytest.approx(1 / 3)
    pool = RenderPool.from_renders([det([a], [ANT], [0.9]), det([b], [ANT], [0.8]), det([c], [ANT], [0.7])])
    sizes = lambda linkage: sorted(len(g) for g in group_renders(pool, 0.45, linkage))  # noqa: E731
    assert sizes("complete") == [1, 2]
    assert sizes("average") == [3]
    assert sizes("seed") == [3]
    assert sorted(len(g) for g in group_renders(pool, 0.47, "average")) == [1, 2]  # 0.467 < 0.47


R = np.array([100.0, 100, 120, 120])  # a small real antenna box
SCATTER = [R + [4, 0, 4, 0], R + [-4, 0, -4, 0], R + [0, 4, 0, 4], R + [0, -4, 0, -4]]


def test_real_seeded_groups_gather_render_boxes_that_scatter_around_a_small_part():
    """Four renders box the antenna 4 px off in four directions: each overlaps the real box by 16/24 =
    0.67, but no two of them overlap by 0.5 (opposite: 12/28 = 0.43, adjacent: 256/544 = 0.47)."""
    iou = box_iou(np.array(SCATTER), np.array(SCATTER))
    assert iou[~np.eye(4, dtype=bool)].max() < 0.5
    assert box_iou(R, np.array(SCATTER)).min() == pytest.approx(2 / 3)
    real = det([R], [ANT], [0.6])
    renders = [det([b], [ANT], [0.7]) for b in SCATTER]
    plain = satsplat_yolo(real, renders, SatSplatParams(group_iou=0.5))
    assert plain.origin == ("kept_downweighted",) and plain.detections.scores[0] == pytest.approx(0.3)
    # seeded, with 'seed' linkage: a box joins when it overlaps the real box
    seeded = satsplat_yolo(real, renders, SatSplatParams(group_iou=0.5, real_seeds=True, linkage="seed"))
    assert seeded.origin == ("fused",)
    (g,) = seeded.info["groups"]
    assert g["n_members"] == 4 and g["purity"] == 1.0
    np.testing.assert_allclose(g["box"], R)  # the mean of the four scattered boxes
    np.testing.assert_allclose(seeded.detections.boxes[0], R)  # (0.6 R + 1.0 R) / 1.6
    assert seeded.detections.scores[0] == 1.0
    # with complete linkage the real box is one more member every box must overlap: no gain here
    strict = satsplat_yolo(real, renders, SatSplatParams(group_iou=0.5, real_seeds=True))
    assert strict.origin == ("kept_downweighted",)
    # average linkage: the 2nd box's mean IoU with {real, 1st} is (0.67 + 0.43) / 2 = 0.55: all four join
    avg = satsplat_yolo(real, renders, SatSplatParams(group_iou=0.5, real_seeds=True, linkage="average"))
    assert avg.origin == ("fused",) and avg.info["groups"][0]["n_members"] == 4
    # real boxes below real_seed_min_conf seed nothing
    low = satsplat_yolo(real, renders, SatSplatParams(group_iou=0.5, real_seeds=True, linkage="seed",
                                                      real_seed_min_conf=0.7))
    assert low.origin == ("kept_downweighted",)


def test_real_seeded_groups_come_first_and_take_no_vote():
    pool = RenderPool.from_renders([det([b], [ANT], [0.7]) for b in SCATTER])
    groups = group_renders(pool, 0.5, "seed", seeds=np.array([R, [300.0, 300, 320, 320]]))
    assert [sorted(g.tolist()) for g in groups] == [[0, 1, 2, 3]]  # the far real box seeds an empty group: dropped


# ------------------------------------------------------------------------------------------ fusion
G = np.array([200.0, 50, 240, 90])  # where the renders box an antenna


def _antenna_renders(n=5, box=G):
    return [det([box], [ANT], [0.8]) for _ in range(n)]


def test_fuse_min_conf_keeps_a_junk_real_box_from_taking_the_group():
    """The renders' antenna group overlaps a low-confidence junk box (IoU 1) better than the real
    antenna (IoU 0.6): by default it fuses with the junk, relabels it and demotes the antenna."""
    antenna = G + [5, 0, 5, 0]  # IoU with G: 35 * 40 / (2 * 1600 - 1400) = 0.778
    junk = G.copy()
    real = det([antenna, junk], [ANT, SOLAR], [0.6, 0.05])
    p = SatSplatParams(translation=False)
    default = satsplat_yolo(real, _antenna_renders(), p)
    assert by_origin(default) == [("fused", ANT, tuple(G), 1.0), ("kept_downweighted", ANT, tuple(antenna), 0.3)]
    gated = satsplat_yolo(real, _antenna_renders(), SatSplatParams(translation=False, fuse_min_conf=0.1))
    fused = (0.6 * antenna + 1.0 * G) / 1.6
    assert by_origin(gated) == [("fused", ANT, tuple(np.round(fused, 9)), 1.0), ("kept_unfused", SOLAR, tuple(G), 0.05)]


def test_class_aware_classes_keep_a_small_part_from_being_relabelled():
    """A real antenna box where the renders see a solar panel: fused and relabelled by default; with
    antenna listed in fuse_class_aware_classes the two stay apart (the antenna demoted, the panel
    added); listing only the thruster changes nothing."""
    real = det([G], [ANT], [0.7])
    renders = [det([G], [SOLAR], [0.8]) for _ in range(5)]
    base = dict(translation=False)
    default = satsplat_yolo(real, renders, SatSplatParams(**base))
    assert by_origin(default) == [("fused", SOLAR, tuple(G), 1.0)]
    other = satsplat_yolo(real, renders, SatSplatParams(**base, fuse_class_aware_classes=(THR,)))
    assert by_origin(other) == by_origin(default)
    aware = satsplat_yolo(real, renders, SatSplatParams(**base, fuse_class_aware_classes=(ANT,)))
    assert by_origin(aware) == [("added", SOLAR, tuple(G), 0.8), ("kept_downweighted", ANT, tuple(G), 0.35)]
    # the listed class on the group's side counts as well
    aware_g = satsplat_yolo(real, renders, SatSplatParams(**base, fuse_class_aware_classes=(SOLAR,)))
    assert by_origin(aware_g) == by_origin(aware)


B = np.array([100.0, 100, 300, 250])


def test_untouched_real_classes_leave_the_body_as_it_came():
    shift = np.array([6.0, 0, 6, 0])
    real = det([B], [BODY], [0.9])
    renders = [det([B + shift], [BODY], [0.8]) for _ in range(5)]
    default = satsplat_yolo(real, renders, SatSplatParams())
    assert by_origin(default) == [("fused", BODY, tuple(np.round((0.9 * B + 1.0 * (B + shift)) / 1.9, 9)), 1.0)]
    kept = satsplat_yolo(real, renders, SatSplatParams(untouched_real_classes=(BODY,)))
    assert by_origin(kept) == [("confirmed", BODY, tuple(B), 0.9)]
    assert kept.info["groups"][0]["fate"] == "fused"  # used up: not added beside it
    # without a group it is not demoted either
    alone = satsplat_yolo(det([B], [BODY], [0.5]), [det([G], [ANT], [0.8]) for _ in range(5)],
                          SatSplatParams(untouched_real_classes=(BODY,), translation=False))
    assert ("untouched", BODY, tuple(B), 0.5) in by_origin(alone)
    demoted = satsplat_yolo(det([B], [BODY], [0.5]), [det([G], [ANT], [0.8]) for _ in range(5)],
                            SatSplatParams(translation=False))
    assert ("kept_downweighted", BODY, tuple(B), 0.25) in by_origin(demoted)


def test_a_group_of_another_class_cannot_take_an_untouched_body():
    """Renders see a panel where the real frame has its body box (IoU 1): by default the panel group
    relabels the body; with the body untouched the panel is added beside it."""
    real = det([B], [BODY], [0.9])
    renders = [det([B], [SOLAR], [0.8]) for _ in range(5)]
    default = satsplat_yolo(real, renders, SatSplatParams(translation=False))
    assert by_origin(default) == [("fused", SOLAR, tuple(B), 1.0)]
    kept = satsplat_yolo(real, renders, SatSplatParams(translation=False, untouched_real_classes=(BODY,)))
    assert by_origin(kept) == [("added", SOLAR, tuple(B), 0.8), ("untouched", BODY, tuple(B), 0.9)]


def test_the_new_options_are_checked():
    for bad in (dict(linkage="single"), dict(real_seeds="yes"), dict(real_seed_min_conf=2.0),
                dict(fuse_min_conf=-0.1), dict(fuse_class_aware_classes=(-1,)), dict(untouched_real_classes="body")):
        with pytest.raises(SatSplatError):
            SatSplatParams(**bad)
    with pytest.raises(SatSplatError, match="linkage"):
        group_renders(RenderPool.from_renders([]), 0.5, "single")


def test_the_defaults_are_todays_behaviour():
    p = SatSplatParams()
    assert (p.registration, p.linkage, p.real_seeds, p.fuse_min_conf, p.fuse_class_aware_classes,
            p.untouched_real_classes) == ("offset", "complete", False, 0.0, (), ())
    # every option is in the search space, with today's value first
    for name, values in OPTION_AXES.items():
        assert values[0] == getattr(p, name), name


# ------------------------------------------------------------------------------------------ staged search
def _scattered_frames(n=8):
    """Frames where only real-seeded 'seed' groups keep the antenna: the renders scatter around it."""
    reals, renders, gts = [], [], []
    for k in range(n):
        d = np.array([3.0 * k, 0, 3.0 * k, 0])
        reals.append(det([R + d, B + d], [ANT, BODY], [0.6, 0.9]))
        renders.append([det([b + d, B + d], [ANT, BODY], [0.7, 0.8]) for b in SCATTER])
        gts.append(Detections(np.stack([R + d, B + d]), [ANT, BODY]))
    return reals, renders, gts


def test_staged_search_adopts_an_option_only_when_validation_improves_and_looks_at_test_once():
    reals, renders, gts = _scattered_frames()
    split = Split((0, 1, 2, 3), (4, 5, 6, 7))
    calls = []

    def score(preds, gt):
        """A stand-in metric: the antenna's fused score (real-seeded groups raise it to 1.0)."""
        calls.append(tuple(id(g) for g in gt))
        return float(np.mean([p.scores[p.classes == ANT].max() for p in preds]))

    res = staged_search(reals, renders, gts, score, split, grid={"group_iou": (0.5,)},
                        axes={"linkage": ("complete", "seed"), "real_seeds": (False, True)})
    # one axis at a time: 'seed' linkage alone does not help (no two render boxes overlap by 0.5), nor
    # do real seeds with the 'complete' linkage kept: nothing is adopted, in either order
    rows = [(r["stage"], {k: v for k, v in r.items() if k not in ("stage", "val_score")}, r["val_score"])
            for r in res.table]
    assert [r[0] for r in rows] == ["grid", "linkage", "linkage", "real_seeds", "real_seeds"]
    assert rows[0][2] == pytest.approx(0.3)  # demoted antennas
    assert res.best == {"group_iou": 0.5}
    res2 = staged_search(reals, renders, gts, score, split, grid={"group_iou": (0.5,)},
                         axes={"real_seeds": (False, True), "linkage": ("complete", "seed")})
    assert res2.best == {"group_iou": 0.5}
    # with 'seed' linkage fixed in the base, real seeds are adopted
    res3 = staged_search(reals, renders, gts, score, split, grid={"group_iou": (0.5,)},
                         axes={"real_seeds": (False, True)}, base=SatSplatParams(linkage="seed"))
    assert res3.best == {"group_iou": 0.5, "real_seeds": True} and res3.params.real_seeds
    assert res3.val_score == 1.0 and res3.test_score == 1.0 and res3.baseline_test == pytest.approx(0.6)
    test_ids = {id(gts[i]) for i in split.test}
    # each search looked at the test frames twice (its choice, the real frames), nothing else did
    assert sum(bool(test_ids & set(c)) for c in calls) == 3 * 2
