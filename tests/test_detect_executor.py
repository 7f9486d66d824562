"""Detection through an executor (the seam Ray plugs into): each batch made by a detector rebuilt
from ``Detector.spec()`` in a "worker", finished out of order, gives the in-process folder byte
for byte, and the spec makes the same detector."""

import pickle
from pathlib import Path

import numpy as np
from _tiny_scene import TINY_DETECTOR
from conftest import orbit_cameras

from satsplat_addon.detect import Detector
from satsplat_addon.detect.folder import detect_files
from satsplat_addon.gaussians.synthetic import satellite_model
from satsplat_addon.render import render_rig


class ReversedPickling:
    """Runs the items last to first, on pickled copies of the shared data (as a worker gets them),
    and yields the results in item order, as every executor must."""

    name = "reversed"

    def __init__(self):
        self.calls = 0

    def map(self, fn, shared, items):
        done = {}
        for i in reversed(range(len(items))):
            done[i] = fn(pickle.loads(pickle.dumps(shared)), pickle.loads(pickle.dumps(items[i])))
            self.calls += 1
        for i in range(len(items)):
            yield done[i]


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_an_executor_writes_the_in_process_folder(tmp_path):
    render_rig(satellite_model(2000, seed=3), orbit_cameras(5, radius=9.0, width=64, height=48, f=60.0),
               tmp_path / "renders")
    images = sorted((tmp_path / "renders").glob("*.png"))
    det = Detector(TINY_DETECTOR, conf=0.01)
    local = detect_files(det, images, tmp_path / "local", batch=2)
    ex = ReversedPickling()
    other = detect_files(det, images, tmp_path / "other", batch=2, executor=ex)
    assert ex.calls == 3 and (local.detected, other.detected) == (5, 5)
    tree = _tree(tmp_path / "local")
    assert _tree(tmp_path / "other") == tree and len(tree) == 3 * 5 + 1  # json, txt, drawn png; manifest
    # resume: nothing to do, no task started
    ex2 = ReversedPickling()
    assert detect_files(det, images, tmp_path / "other", batch=2, executor=ex2).detected == 0 and ex2.calls == 0


def test_the_spec_makes_the_same_detector():
    det = Detector(TINY_DETECTOR, conf=0.2, iou=0.5, max_det=7, agnostic=True, threads=1)
    again = Detector(**det.spec())
    assert again.spec() == det.spec() and again.settings() == det.settings() and again.digest == det.digest
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    a, b = det.detect_batch([image])[0], again.detect_batch([image])[0]
    assert a.to_json() == b.to_json()
