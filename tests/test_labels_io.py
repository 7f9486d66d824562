"""YOLO txt and COCO json label files: round trips, formulas, and errors that name the file."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from satsplat_addon.detections import CLASSES, Detections
from satsplat_addon.errors import SatSplatError
from satsplat_addon.labels import (canonical_class_id, class_id_map, parse_yolo, read_coco_gt, read_coco_results,
                                   read_yolo, write_coco_gt, write_coco_results, write_yolo)
from satsplat_addon.labels.coco import ImageRecord, coco_gt_dict


def test_yolo_formula_and_round_trip(tmp_path):
    d = parse_yolo("1 0.5 0.25 0.2 0.1\n\n3 0.1 0.9 0.05 0.2\n", 200, 100)
    np.testing.assert_allclose(d.boxes, [[80, 20, 120, 30], [15, 80, 25, 100]])
    assert d.classes.tolist() == [1, 3] and d.scores is None
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 300, size=(6, 2))
    pred = Detections(np.concatenate([xy, xy + rng.uniform(1, 50, size=(6, 2))], 1), rng.integers(0, 4, 6),
                      rng.random(6))
    write_yolo(tmp_path / "p.txt", pred, 400, 350)
    back = read_yolo(tmp_path / "p.txt", 400, 350)
    np.testing.assert_allclose(back.boxes, pred.boxes, atol=400 * 1e-6)
    np.testing.assert_allclose(back.scores, pred.scores, atol=1e-6)
    assert back.classes.tolist() == pred.classes.tolist()
    write_yolo(tmp_path / "empty.txt", Detections.empty(), 10, 10)
    assert (tmp_path / "empty.txt").read_text() == "" and len(read_yolo(tmp_path / "empty.txt", 10, 10)) == 0


@pytest.mark.parametrize("text,match", [
    ("0 0.5 0.5 0.1\n", "line 1: expected"),
    ("0 0.5 0.5 0.1 0.1\n0 0.5 0.5 0.1 0.1 0.9\n", "line 2: 6 fields"),
    ("a 0.5 0.5 0.1 0.1\n", "not a number"),
    ("1.5 0.5 0.5 0.1 0.1\n", "integer"),
    ("0 0.5 0.5 -0.1 0.1\n", "negative"),
    ("0 nan 0.5 0.1 0.1\n", "NaN"),
])
def test_yolo_errors_name_file_and_line(tmp_path, text, match):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(SatSplatError, match=match) as e:
        read_yolo(f, 100, 100)
    assert "bad.txt" in str(e.value)
    with pytest.raises(SatSplatError, match="not found|cannot read"):
        read_yolo(tmp_path / "missing.txt", 100, 100)


def test_class_name_mapping():
    assert canonical_class_id("Solar") == 2 and canonical_class_id("solar panel") == 2
    assert canonical_class_id("THRUSTER") == 3 and canonical_class_id("wheel") is None
    assert class_id_map({0: "body", 1: "solar"}) == {0: 1, 1: 2}
    assert class_id_map(["body", "wheel"]) is None
    assert class_id_map(["solar", "solar_panel"]) is None  # two names for one class


def test_coco_gt_and_results_round_trip_and_pycocotools_reads_them(tmp_path):
    recs = [ImageRecord("a.png", 320, 240, Detections([[10, 20, 50, 80], [0, 0, 5, 5]], [0, 3])),
            ImageRecord("b.png", 100, 50, Detections.empty(with_scores=False))]
    write_coco_gt(tmp_path / "gt.json", recs)
    gt = read_coco_gt(tmp_path / "gt.json")
    assert gt.names == CLASSES and [r.file_name for r in gt.images] == ["a.png", "b.png"]
    np.testing.assert_allclose(gt.images[0].detections.boxes, recs[0].detections.boxes)
    assert gt.images[0].detections.classes.tolist() == [0, 3]
    data = json.loads((tmp_path / "gt.json").read_text())
    assert data["annotations"][0]["bbox"] == [10, 20, 40, 60] and data["categories"][0] == {"id": 1, "name": "antenna"}
    preds = {"a.png": Detections([[11, 20, 50, 80]], [0], [0.8]), "b.png": Detections([[1, 1, 4, 4]], [2], [0.3])}
    write_coco_results(tmp_path / "res.json", preds, gt.image_ids)
    back = read_coco_results(tmp_path / "res.json", gt)
    np.testing.assert_allclose(back["a.png"].boxes, preds["a.png"].boxes)
    assert back["b.png"].classes.tolist() == [2]
    pycoco = pytest.importorskip("pycocotools.coco", reason="pycocotools reads our files (dev extra)")
    with contextlib.redirect_stdout(io.StringIO()):
        coco = pycoco.COCO(str(tmp_path / "gt.json"))
        dt = coco.loadRes(str(tmp_path / "res.json"))
    assert len(coco.getAnnIds()) == 2 and len(dt.getAnnIds()) == 2


def test_coco_other_names_keep_their_order_and_errors(tmp_path):
    data = {"images": [{"id": 7, "file_name": "x.png", "width": 10, "height": 10}],
            "annotations": [{"id": 1, "image_id": 7, "category_id": 12, "bbox": [1, 1, 2, 2]}],
            "categories": [{"id": 12, "name": "dog"}, {"id": 5, "name": "cat"}]}
    (tmp_path / "g.json").write_text(json.dumps(data))
    gt = read_coco_gt(tmp_path / "g.json")
    assert gt.names == ("cat", "dog") and gt.images[0].detections.classes.tolist() == [1]
    data["annotations"][0]["category_id"] = 99
    (tmp_path / "g.json").write_text(json.dumps(data))
    with pytest.raises(SatSplatError, match="g.json.*unknown category id 99"):
        read_coco_gt(tmp_path / "g.json")
    (tmp_path / "g.json").write_text("{")
    with pytest.raises(SatSplatError, match="not valid JSON"):
        read_coco_gt(tmp_path / "g.json")


def test_coco_areas_given_per_box_and_checked(tmp_path):
    dets = Detections([[10, 20, 50, 80], [0, 0, 5, 5]], [0, 3])
    data = coco_gt_dict([ImageRecord("a.png", 320, 240, dets, areas=[700, 12])])
    assert [a["area"] for a in data["annotations"]] == [700.0, 12.0]
    assert [a["area"] for a in coco_gt_dict([ImageRecord("a.png", 320, 240, dets)])["annotations"]] == [2400.0, 25.0]
    with pytest.raises(SatSplatError, match="1 areas for 2 boxes"):
        coco_gt_dict([ImageRecord("a.png", 320, 240, dets, areas=[700])])
    with pytest.raises(SatSplatError, match="class id 3 has no name"):
        coco_gt_dict([ImageRecord("a.png", 320, 240, dets)], names=("a", "b"))
