"""The 3D part map as a method of a run and of the experiment's table (pipeline/partmap_stage.py)."""

import json
from dataclasses import replace

import numpy as np
import pytest

from _tiny_scene import TINY_DETECTOR, build_tiny_scene
from satsplat_addon.cli import main
from satsplat_addon.detect import Detector
from satsplat_addon.detections import Detections
from satsplat_addon.errors import SatSplatError
from satsplat_addon.evaluate.metrics import evaluate_detections
from satsplat_addon.pipeline import RigConfig, RunSettings, load_scene, run_scene
from satsplat_addon.pipeline.partmap_stage import partmap_boxes, partmap_results


@pytest.fixture(scope="module")
def tiny_scene(tmp_path_factory):
    return build_tiny_scene(tmp_path_factory.mktemp("scene"))


def _scored_truth(scene, frames, drop_every=3):
    """The ground-truth boxes as confident detections, missing from every ``drop_every``-th frame
    (a detector that misses the part there)."""
    out = []
    for k, i in enumerate(frames):
        g = scene.ground_truth[scene.cameras[i].name]
        out.append(Detections.empty() if k % drop_every == 0 else Detections(g.boxes, g.classes, np.full(len(g), 0.9)))
    return out


def _iou(a, b):
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[2], b[2]), min(a[3], b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _fuse_brute(real, pm, conf=0.25, iou=0.5, weight=0.5):
    """The fusion rule written out box by box: every real box, then each part-map box that no real
    box of its class with score >= conf overlaps at IoU >= iou, at weight x its score."""
    boxes, classes, scores = list(real.boxes), list(real.classes), list(real.scores)
    for b, c, s in zip(pm.boxes, pm.classes, pm.scores):
        covered = any(rc == c and rs >= conf and _iou(b, rb) >= iou
                      for rb, rc, rs in zip(real.boxes, real.classes, real.scores))
        if not covered:
            boxes.append(b)
            classes.append(c)
            scores.append(weight * s)
    return boxes, classes, scores


def test_the_part_map_reaches_the_frames_the_detector_missed_and_is_stored(tiny_scene, tmp_path, monkeypatch):
    scene = load_scene(tiny_scene)
    frames = list(range(len(scene.cameras)))
    cams = [scene.cameras[i] for i in frames]
    real = _scored_truth(scene, frames)
    from satsplat_addon.gaussians import read_ply

    model = read_ply(scene.model_path)
    boxes = partmap_boxes(model, "m1", cams, real, tmp_path)
    assert len(boxes) == len(frames)
    for k, (cam, b) in enumerate(zip(cams, boxes)):
        truth = scene.ground_truth[cam.name].boxes[0]
        body = [bb for bb, c in zip(b.boxes, b.classes) if c == 1]
        # every frame gets the body back from the orbit, the ones without a detection too
        assert body and max(_iou(bb, truth) for bb in body) > 0.7, (k, b.boxes, truth)
    stored = json.loads((tmp_path / "partmap" / "partmap.json").read_text())
    assert set(stored["detections"]) == {c.name for c in cams} and (tmp_path / "partmap" / "partmap.ply").is_file()

    # stored: the same inputs are not lifted again; other detections, another model or a damaged file are
    def no_lifting(*a, **k):
        raise AssertionError("lifted again")

    import satsplat_addon.partmap.evidence as evidence

    monkeypatch.setattr(evidence, "collect_evidence", no_lifting)
    again = partmap_boxes(model, "m1", cams, real, tmp_path)
    assert all(np.array_equal(a.boxes, b.boxes) and np.array_equal(a.scores, b.scores) for a, b in zip(again, boxes))
    for changed in ((model, "m2", cams, real), (model, "m1", cams, _scored_truth(scene, frames, drop_every=2))):
        with pytest.raises(AssertionError, match="lifted again"):
            partmap_boxes(*changed, tmp_path)
    (tmp_path / "partmap" / "partmap.json").write_text("{not json")
    with pytest.raises(AssertionError, match="lifted again"):
        partmap_boxes(model, "m1", cams, real, tmp_path)


def test_partmap_results_keep_every_real_box_and_add_what_they_miss():
    real = [Detections(np.array([[10, 10, 40, 40], [60, 20, 70, 30]]), np.array([1, 0]), np.array([0.9, 0.1])),
            Detections.empty()]
    pm = [Detections(np.array([[11, 11, 40, 40], [60, 20, 70, 30], [80, 80, 90, 90]]), np.array([1, 0, 3]),
                     np.array([0.8, 0.6, 0.4])),
          Detections(np.array([[5, 5, 15, 15]]), np.array([2]), np.array([0.5]))]
    res = partmap_results(real, pm)
    for r, p, alone, fused in zip(real, pm, res["partmap"], res["partmap-fused"]):
        assert np.array_equal(alone.detections.boxes, p.boxes) and set(alone.origin) <= {"partmap"}
        boxes, classes, scores = _fuse_brute(r, p)
        assert np.allclose(fused.detections.boxes, np.reshape(boxes, (-1, 4)))
        assert fused.detections.classes.tolist() == list(classes) and np.allclose(fused.detections.scores, scores)
        assert fused.origin[:len(r)] == ("real",) * len(r) and fused.real_index[:len(r)].tolist() == list(range(len(r)))
        assert fused.info["added"] == len(fused) - len(r)
    with pytest.raises(SatSplatError, match="2 real frames but part-map boxes for 1"):
        partmap_results(real, pm[:1])


def test_a_run_asked_for_the_part_map_refuses_or_states_why_it_is_left_out(tiny_scene, tmp_path, capsys):
    scene = load_scene(tiny_scene)
    detector = Detector(TINY_DETECTOR, conf=0.01)  # a toy detector whose boxes mostly miss the model
    settings = RunSettings(rigs=(), methods=("real", "partmap"), frames=4)
    with pytest.raises(SatSplatError, match="fall on the model"):
        run_scene(scene, detector, settings, tmp_path / "a", log=lambda *a: None)
    lines = []
    run = run_scene(scene, detector, replace(settings, partmap_optional=True), tmp_path / "b", log=lines.append)
    assert run.partmap is None and "fall on the model" in run.partmap_skipped
    assert set(run.results) == {("-", "real")} and any("part map: left out" in s for s in lines)
    with pytest.raises(SatSplatError, match="unknown ensemble method"):
        RunSettings(rigs=(), methods=("real", "part-map"))
    # the CLI: the same refusal, one line, exit 2
    rc = main(["run", "--scene", str(tiny_scene), "--detector", str(TINY_DETECTOR), "--conf", "0.01", "--frames",
               "4", "--methods", "real", "partmap", "--out", str(tmp_path / "cli")])
    err = capsys.readouterr().err
    assert rc == 2 and "fall on the model" in err and "Traceback" not in err


def test_the_table_adds_the_part_map_to_the_tuned_ensemble(tiny_scene, tmp_path):
    from satsplat_addon.ensemble import make_ensembler
    from satsplat_addon.pipeline.params_io import params_from_json
    from satsplat_addon.pipeline.stages import ground_truth
    from satsplat_addon.pipeline.table import WITH_PARTMAP, score_transferred, tune_and_score

    scene = load_scene(tiny_scene)
    rig = RigConfig("circular-equidistant", 0.05, 2)
    run = run_scene(scene, Detector(TINY_DETECTOR, conf=0.01), RunSettings(rigs=(rig,), frames=8), tmp_path,
                    log=lambda *a: None, render_detector=Detector(TINY_DETECTOR, conf=0.01))
    grid = {"group_iou": (0.5,), "fuse_iou": (0.5,)}
    plain = tune_and_score(run, "tiny", grid=grid, block=4)
    assert all(r.method != WITH_PARTMAP for r in plain.rows)
    # a part map: the truth's boxes, half-scored, in every frame (what a perfect whole-orbit vote reads)
    gts = ground_truth(scene, run.frames)
    pm = [Detections(g.boxes, g.classes, np.full(len(g), 0.6)) for g in gts]
    with_pm = replace(run, partmap=pm)
    table = tune_and_score(with_pm, "tiny", grid=grid, block=4)
    row, tuned = table.row(rig.key, WITH_PARTMAP), table.row(rig.key, "satsplat")
    assert row.params["all"] == tuned.params["all"]
    # independently: the tuned ensemble on the test frames, each fused box by box with the part map
    ens = make_ensembler("satsplat", params_from_json("satsplat", tuned.params["all"]))
    test = list(table.split.test)
    preds = []
    for i in test:
        d = ens(run.real[i], run.renders[rig.key][i]).detections
        b, c, s = _fuse_brute(d, pm[i])
        preds.append(Detections(np.reshape(b, (-1, 4)), np.asarray(c), np.asarray(s)))
    names = [str(i) for i in test]
    direct = evaluate_detections(dict(zip(names, preds)), dict(zip(names, [gts[i] for i in test])))
    assert row.test.map50 == pytest.approx(direct.map50, abs=1e-12)
    assert row.test.map50 >= tuned.test.map50 - 1e-12  # the truth's boxes only add what is missing
    # transferred: the source's parameters, the part map of the scored satellite, every frame
    moved = score_transferred(with_pm, "cad", table, block=4)
    assert moved.row(rig.key, WITH_PARTMAP).params["from"] == "tiny"
    assert all(r.method != WITH_PARTMAP for r in score_transferred(run, "cad", table, block=4).rows)
    skipped = replace(run, partmap_skipped="no frame has a detection")
    stated = tune_and_score(skipped, "tiny", grid=grid, block=4).to_json()
    assert stated["partmap_skipped"] == "no frame has a detection"
