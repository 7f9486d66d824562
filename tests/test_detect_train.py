"""The training wrapper: offline ultralytics training on a tiny shapes dataset, ONNX export, model card."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from satsplat_addon.errors import SatSplatError

FIXTURES = Path(__file__).parent / "fixtures"
HAS_ULTRALYTICS = importlib.util.find_spec("ultralytics") is not None


def _shapes():
    spec = importlib.util.spec_from_file_location("shapes_dataset", FIXTURES / "shapes_dataset.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.skipif(HAS_ULTRALYTICS, reason="checks the message shown when the train extra is missing")
def test_missing_train_extra_says_how_to_install(tmp_path):
    from satsplat_addon.cli import main

    data = _shapes().make_shapes_dataset(tmp_path / "ds", 2, 1)
    with pytest.raises(SatSplatError, match="make train-env"):
        from satsplat_addon.detect.train import TrainSettings, train_detector

        train_detector(TrainSettings(data=data, epochs=1), tmp_path / "out")
    assert main(["train-detector", "--data", str(data), "--out", str(tmp_path / "o"), "--epochs", "1"]) == 2


def test_bad_requests_are_refused_before_training(tmp_path):
    from satsplat_addon.detect.train import TrainSettings, train_detector

    with pytest.raises(SatSplatError, match="data yaml not found"):
        train_detector(TrainSettings(data=tmp_path / "none.yaml"), tmp_path / "o")
    data = _shapes().make_shapes_dataset(tmp_path / "ds", 2, 1)
    with pytest.raises(SatSplatError, match="architecture yaml"):
        train_detector(TrainSettings(data=data, model="yolov8n.pt"), tmp_path / "o")
    with pytest.raises(SatSplatError, match="no interrupted run"):
        train_detector(TrainSettings(data=data), tmp_path / "o", resume=True)


@pytest.mark.skipif(not HAS_ULTRALYTICS, reason="needs the train extra (ultralytics): run `make train-env`")
def test_a_model_that_does_not_exist_is_refused_before_training(tmp_path):
    from satsplat_addon.detect.train import TrainSettings, train_detector

    data = _shapes().make_shapes_dataset(tmp_path / "ds", 2, 1)
    with pytest.raises(SatSplatError, match="no such architecture"):
        train_detector(TrainSettings(data=data, model="yolo99x.yaml"), tmp_path / "o")
    assert not (tmp_path / "o" / "runs").exists()


@pytest.mark.slow
@pytest.mark.skipif(not HAS_ULTRALYTICS, reason="needs the train extra (ultralytics): run `make train-env`")
def test_train_export_and_detect(tmp_path, capsys):
    from satsplat_addon.cli import main
    from satsplat_addon.detect import Detector, read_rgb8
    from satsplat_addon.detections import CLASSES

    data = _shapes().make_shapes_dataset(tmp_path / "ds", n_train=24, n_val=8, size=(160, 120), seed=1)
    out = tmp_path / "out"
    args = ["train-detector", "--data", str(data), "--model", "yolov8n.yaml", "--imgsz", "160", "--epochs", "2",
            "--batch", "8", "--out", str(out)]
    import sys

    fresh = "ultralytics" not in sys.modules  # its config dir is fixed by its first import in a process
    assert main(args) == 0
    assert "trained 2 epochs" in capsys.readouterr().out
    card = json.loads((out / "model_card.json").read_text())
    assert tuple(card["data"]["names"]) == CLASSES and card["data"]["train_images"] == 24 and card["data"]["val_images"] == 8
    assert card["time"]["epochs_run"] == 2 and len(card["time"]["epoch_s"]) == 2
    assert card["settings"]["model"] == "yolov8n.yaml" and card["onnx"]["layout"] == "ultralytics"
    ours = card["metrics"]["satsplat_onnx"]["overall"]
    assert 0.0 <= ours["map50"] <= 1.0 and card["metrics"]["ultralytics_val"]["map50"] is not None
    assert "mAP@0.5" in (out / "MODEL_CARD.md").read_text()
    # the config (when this call imported ultralytics) and runs stay inside the output folder; no download
    from ultralytics.utils import USER_CONFIG_DIR

    assert (Path(USER_CONFIG_DIR) / "Arial.ttf").is_file()  # the font placed so that none is fetched
    assert (out / ".ultralytics").is_dir() == fresh and (out / "runs").is_dir()
    assert not list(out.rglob("*.pt.download"))
    # the exported ONNX runs in our detector, with a dynamic batch
    det = Detector(out / "detector.onnx", conf=0.01)
    assert det.names == CLASSES and det.info.fixed_batch is None
    imgs = [read_rgb8(p) for p in sorted((tmp_path / "ds" / "images" / "val").glob("*.png"))[:4]]
    got = det.detect(imgs, batch=4)
    assert len(got) == 4 and all(np.all(d.scores > 0.01) for d in got)
    # a second run with the same settings is up to date
    assert main(args) == 0
    assert "up to date" in capsys.readouterr().out


class _Interrupt(Exception):
    pass


@pytest.mark.slow
@pytest.mark.skipif(not HAS_ULTRALYTICS, reason="needs the train extra (ultralytics): run `make train-env`")
def test_interrupted_training_resumes_at_the_next_epoch(tmp_path):
    import csv

    from satsplat_addon.detect.train import TrainSettings, last_weights, train_detector

    data = _shapes().make_shapes_dataset(tmp_path / "ds", n_train=16, n_val=4, size=(160, 120), seed=2)
    settings = TrainSettings(data=data, model="yolov8n.yaml", imgsz=160, epochs=3, batch=8)
    out = tmp_path / "out"

    def stop_after_first(done, total):
        if done == 1:
            raise _Interrupt  # like a kill after the first epoch's checkpoint

    with pytest.raises(_Interrupt):
        train_detector(settings, out, progress=stop_after_first)
    assert last_weights(out).is_file() and not (out / "detector.onnx").exists()
    seen = []
    res = train_detector(settings, out, progress=lambda d, t: seen.append(d), resume=True)
    assert seen == [2, 3]  # only the epochs still to run
    t = res.card_data["time"]
    assert t["resumed_at_epoch"] == 1 and t["epochs_run"] == 3 and len(t["epoch_s"]) == 2
    rows = list(csv.DictReader((out / "runs" / "satsplat-train" / "results.csv").open()))
    assert [int(float(r["epoch"])) for r in rows] == [1, 2, 3]
    assert t["train_s"] >= float(rows[0]["time"])  # the first epoch's time is counted too
    assert (out / "detector.onnx").is_file()
