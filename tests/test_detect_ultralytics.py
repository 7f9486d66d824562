"""Our decoder vs ultralytics' own ONNX predictions, box for box.

The stored fixture (tests/fixtures/ultralytics, made by make_ultralytics_fixture.py in the
training env) runs everywhere; the live test re-exports a fresh model and asks ultralytics
itself, where ultralytics is importable (the training env).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from satsplat_addon.detect import Detector, read_rgb8
from satsplat_addon.detections import CLASSES

FIXTURES = Path(__file__).parent / "fixtures"
FIXTURE = FIXTURES / "ultralytics"


def _fixture_module():
    spec = importlib.util.spec_from_file_location("make_ultralytics_fixture", FIXTURES / "make_ultralytics_fixture.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _assert_same(ours, theirs, where):
    boxes = np.asarray(theirs["boxes"], dtype=np.float64).reshape(-1, 4)
    assert len(ours) == len(boxes), f"{where}: {len(ours)} boxes vs ultralytics {len(boxes)}"
    np.testing.assert_allclose(ours.boxes, boxes, atol=1e-3, rtol=0, err_msg=where)
    # float32 scores: ONNX Runtime picks its kernels by the CPU's instruction set, and the stored
    # predictions were made on another CPU (1.0e-6 apart on an AMD EPYC): 1e-5, about 100 float32 ulps
    np.testing.assert_allclose(ours.scores, theirs["scores"], atol=1e-5, rtol=0, err_msg=where)
    assert ours.classes.tolist() == theirs["classes"], where


@pytest.mark.parametrize("model_name", ["tiny.onnx", "tiny_nms.onnx"])
def test_stored_ultralytics_predictions(model_name):
    ref = json.loads((FIXTURE / "reference.json").read_text())
    images = sorted((FIXTURE / "images").glob("*.png"))
    assert len(images) == 5
    rgb = [read_rgb8(p) for p in images]
    total = 0
    for setting, preds in zip(ref["settings"], ref["predictions"][model_name]):
        det = Detector(FIXTURE / model_name, **setting)
        assert det.names == CLASSES  # 'solar' in the metadata maps onto solar_panel (same id)
        assert det.input_hw == tuple(ref["imgsz"])
        got = det.detect(rgb, batch=64)
        assert all(np.array_equal(a.boxes, b.boxes) for a, b in zip(got, det(rgb)))  # the callable form
        for path, d in zip(images, got):
            _assert_same(d, preds[path.name], f"{model_name} {setting} {path.name}")
            total += len(d)
    assert total > 200  # a meaningful comparison: dozens of boxes per image


@pytest.mark.slow
def test_live_ultralytics_dynamic_export_matches(tmp_path, monkeypatch):
    pytest.importorskip("ultralytics", reason="ultralytics is only in the training env (make train-env)")
    fx = _fixture_module()
    monkeypatch.setenv("YOLO_OFFLINE", "1")
    monkeypatch.setenv("YOLO_CONFIG_DIR", str(tmp_path / "config"))
    images = fx.make_images(tmp_path / "images", seed=11)
    onnx_path = fx.export(fx.build_model(tmp_path, seed=5), tmp_path, dynamic=True)
    det = Detector(onnx_path)
    assert det.info.fixed_batch is None and det.input_hw == fx.IMGSZ
    for setting in fx.SETTINGS:
        det = Detector(onnx_path, **setting)
        theirs = fx.ultralytics_predictions(onnx_path, images, setting)
        ours = det.detect_files(images, batch=3)  # stacked batches of 3 and 2
        for path, d in zip(images, ours):
            _assert_same(d, theirs[path.name], f"live {setting} {path.name}")
        assert sum(len(d) for d in ours) > 10
