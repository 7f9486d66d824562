"""A scene of a detector dataset's design (``satsplat synth scene --design-index K``): the very design
the dataset rendered, byte for byte, on an orbit of its own; and the experiment's known satellite
seen in training. Core only: a stand-in renderer draws a square (no Blender)."""

import hashlib
import json

import numpy as np
import pytest

from satsplat_addon.errors import SatSplatError
from satsplat_addon.poses import load_poses
from satsplat_addon.synth.dataset import DatasetSpec, build_dataset, dataset_target, design_splits
from satsplat_addon.synth.options import scene_spec_from_options
from satsplat_addon.synth.render_api import FrameRender, design_instances
from satsplat_addon.synth.render_settings import RenderSettings
from satsplat_addon.synth.scene_builder import build_scene

W, H = 32, 24


class Square:
    """Renders every part as one square in the middle (enough for labels, points and poses)."""

    def __init__(self, target, design, settings):
        self.instances = design_instances(design)

    def triangles(self):
        return {}

    def render(self, camera, lighting, motion_to=None):
        index = np.zeros((H, W), np.int32)
        index[8:16, 10:22] = 1
        pos = np.zeros((H, W, 3), np.float32)
        pos[..., 0] = np.linspace(-1, 1, W)[None, :]
        return FrameRender(np.zeros((H, W, 3), np.uint8), index, pos)

    def close(self):
        pass


def canonical(design_json) -> bytes:
    return json.dumps(design_json, sort_keys=True).encode()


def test_a_scene_of_design_k_is_the_design_the_dataset_rendered(tmp_path):
    settings = RenderSettings(width=W, height=H, samples=1, denoise=False)
    spec = DatasetSpec(family="known", designs=4, views_per_design=1, seed=3, val_fraction=0.25, render=settings)
    build_dataset(spec, tmp_path / "ds", Square)
    meta = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    for k in range(4):
        record = json.loads((tmp_path / "ds" / "designs" / f"d{k:05d}.json").read_text())
        scene_spec = scene_spec_from_options(design_index=k, dataset_seed=3, dataset_designs=4,
                                             dataset_val_fraction=0.25, frames=2, width=W, height=H, samples=1)
        out = tmp_path / f"scene{k}"
        build_scene(scene_spec, out, Square)
        target = json.loads((out / "scene.json").read_text())["target"]
        assert canonical(target["design"]) == canonical(record["design"])
        assert hashlib.sha256(canonical(target["design"])).hexdigest() == \
            hashlib.sha256(canonical(record["design"])).hexdigest()
        assert target["seed"] == record["seed"] == 3_000_000 + k
        # the scene says which design of which dataset it is, and the split the dataset put it in
        assert target["dataset"] == {"seed": 3, "index": k, "designs": 4, "val_fraction": 0.25,
                                     "split": record["split"]}
        assert record["seed"] in meta["splits"][record["split"]]
        # its orbit is its own: none of the scene's cameras is one of the dataset's views
        views = [np.asarray(v["camera"]["R"]) for v in record["views"]]
        cams = load_poses(out).cameras
        assert len(cams) == 2 and not any(np.allclose(c.R, R, atol=1e-6) for c in cams for R in views)


def test_the_shipped_detectors_training_design_0():
    """Design 0 of `synth dataset --family known --designs 100 --seed 0` is in its train split and is
    the frozen design known/0 (tests/test_synth_library.py), sampled before any later change."""
    target = dataset_target()
    assert (target.family, target.seed, target.dataset.split) == ("known", 0, "train")
    spec = DatasetSpec(family="known", designs=100, seed=0)
    assert design_splits(spec).count("train") == 80
    from satsplat_addon.synth.sampler import sample_design

    frozen = hashlib.sha256(json.dumps(sample_design("known", 0).to_json(), sort_keys=True).encode()).hexdigest()
    assert frozen[:16] == "21a24b9d8e196f70"


def test_the_experiment_has_the_known_satellite_seen_in_training_beside_design_777():
    from satsplat_addon.pipeline.experiment import KNOWN_TRAIN_DESIGN, SATELLITES

    seen = scene_spec_from_options(**SATELLITES["known-train"].synth).target
    assert seen.dataset.index == KNOWN_TRAIN_DESIGN and seen.dataset.split == "train"
    unseen = scene_spec_from_options(**SATELLITES["known"].synth).target
    assert unseen.seed == 777 and unseen.dataset is None
    assert unseen.seed not in range(100)  # the detector's designs are seeds 0..99


@pytest.mark.parametrize("kwargs,match", [
    (dict(design_index=100), "not in the dataset's 0..99"),
    (dict(design_index=1, seed=4), "not both"),
    (dict(dataset_seed=1), "--design-index"),
    (dict(design_index=0, family="unknown"), "test-only"),
    (dict(design_index=0, cad="x.glb", labels="y.json"), "give one target"),
])
def test_bad_dataset_design_options(kwargs, match):
    with pytest.raises(SatSplatError, match=match):
        scene_spec_from_options(**kwargs)


def test_the_dataset_record_round_trips_through_scene_json(tmp_path):
    from satsplat_addon.synth.scene_spec import read_scene_spec

    spec = scene_spec_from_options(design_index=2, frames=1, width=W, height=H, samples=1)
    build_scene(spec, tmp_path / "s", Square)
    again = read_scene_spec(tmp_path / "s" / "scene.json")
    assert again.target == spec.target and again.target.dataset.split == "train"
    # other scenes' records keep their keys (their resume fingerprints do not change)
    assert "dataset" not in scene_spec_from_options(family="known", seed=2).target.to_json()
