"""What a detector may be trained on (``detect.train_data``): tiny folders built here."""

import json

import pytest

from satsplat_addon.detect.train_data import check_training_data, label_path
from satsplat_addon.errors import SatSplatError


def _dataset(root, n_train=3, n_val=2, manifest=None):
    for split, n in (("train", n_train), ("val", n_val)):
        (root / "images" / split).mkdir(parents=True)
        (root / "labels" / split).mkdir(parents=True)
        for i in range(n):
            (root / "images" / split / f"x{i}.png").write_bytes(b"png")
            (root / "labels" / split / f"x{i}.txt").write_text("1 0.5 0.5 0.2 0.2\n")
    if manifest is not None:
        (root / "dataset.json").write_text(json.dumps(manifest))
    return {"train": str(root / "images" / "train"), "val": str(root / "images" / "val")}


def test_a_good_dataset_passes(tmp_path):
    data = _dataset(tmp_path, manifest={"spec": {"families": ["known", "relay"], "val_families": ["weather_geo"]}})
    assert check_training_data(data, tmp_path / "data.yaml") == {"train": 3, "val": 2}
    assert label_path(tmp_path / "images" / "val" / "a.jpg") == tmp_path / "labels" / "val" / "a.txt"


def test_images_and_labels_out_of_step(tmp_path):
    data = _dataset(tmp_path)
    (tmp_path / "labels" / "train" / "x1.txt").unlink()
    with pytest.raises(SatSplatError, match="image without its label file") as e:
        check_training_data(data, tmp_path / "data.yaml")
    assert "x1.png" in str(e.value)
    (tmp_path / "labels" / "train" / "x1.txt").write_text("")
    (tmp_path / "labels" / "val" / "extra.txt").write_text("")
    with pytest.raises(SatSplatError, match="label file without its image") as e:
        check_training_data(data, tmp_path / "data.yaml")
    assert "extra.txt" in str(e.value)


@pytest.mark.parametrize("manifest", [{"spec": {"family": "unknown"}},
                                      {"spec": {"families": ["known", "unknown"]}},
                                      {"spec": {"families": ["known"], "val_families": ["unknown"]}}])
def test_a_dataset_holding_the_test_family_is_refused(tmp_path, manifest):
    data = _dataset(tmp_path, manifest=manifest)
    with pytest.raises(SatSplatError, match="test-only family unknown") as e:
        check_training_data(data, tmp_path / "data.yaml")
    assert "dataset.json" in str(e.value)


@pytest.mark.parametrize("target, why", [({"family": None, "cad_path": "/d/Sentinel-6.glb"}, "CAD model"),
                                         ({"family": "unknown", "seed": 6, "cad_path": None}, "test-only family")])
def test_training_on_a_test_scene_is_refused(tmp_path, target, why):
    scene = tmp_path / "scene"
    (scene / "images").mkdir(parents=True)
    (scene / "labels").mkdir()
    (scene / "images" / "frame_00000.png").write_bytes(b"png")
    (scene / "labels" / "frame_00000.txt").write_text("")
    (scene / "scene.json").write_text(json.dumps({"spec": {"target": target}}))
    ok = _dataset(tmp_path / "ds")
    with pytest.raises(SatSplatError, match=why):
        check_training_data({"train": str(scene / "images"), "val": ok["val"]}, tmp_path / "data.yaml")
    # as validation data it is allowed (scoring is not training)
    assert check_training_data({"train": ok["train"], "val": str(scene / "images")}, tmp_path / "d.yaml")["val"] == 1


def test_no_training_images(tmp_path):
    data = _dataset(tmp_path, n_train=0)
    with pytest.raises(SatSplatError, match="no training images"):
        check_training_data(data, tmp_path / "data.yaml")


def test_an_export_with_other_class_names_is_refused(tmp_path):
    from satsplat_addon.detect.train import check_exported_names
    from satsplat_addon.detections import CLASSES

    check_exported_names(list(CLASSES), tmp_path / "m.onnx")
    with pytest.raises(SatSplatError, match="differ from the project's") as e:
        check_exported_names(["antenna", "body", "solar", "thruster"], tmp_path / "m.onnx")
    assert "m.onnx" in str(e.value)
