"""What a detector may be trained on: checks on a parsed ultralytics dataset, before training.

``check_training_data(data, yaml_path)`` refuses (``SatSplatError`` naming the file):

* a split folder whose images and YOLO labels are out of step (an image without its label file
  or a label file without its image: the dataset was copied or cleaned halfway);
* training images that belong to a test-only target: a dataset whose manifest
  (``dataset.json`` beside ``images/``) lists a ``test`` family in any split, or a scene folder
  (``scene.json``) whose target is a ``test`` family or a CAD model (the project's CAD target,
  Sentinel-6, is test-only) among the training images.

Images are those ultralytics would read (its image suffixes) under each ``train``/``val`` entry
(a folder, or a .txt list of images); labels follow ultralytics' ``images`` -> ``labels`` rule.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import SatSplatError
from ..synth.families import FAMILIES
from .folder import IMAGE_EXTENSIONS


def _entries(spec) -> list[Path]:
    specs = spec if isinstance(spec, (list, tuple)) else [spec]
    return [Path(s) for s in specs if s]


def _images(entry: Path) -> list[Path]:
    if entry.is_dir():
        return sorted(p for p in entry.rglob("*") if p.suffix.lower() in IMAGE_EXTENSIONS and p.is_file())
    if entry.is_file() and entry.suffix == ".txt":
        lines = [ln.strip() for ln in entry.read_text().splitlines() if ln.strip()]
        return [Path(ln) if Path(ln).is_absolute() else entry.parent / ln for ln in lines]
    return []


def label_path(image: Path) -> Path:
    """ultralytics' rule: the last ``images`` folder of the path becomes ``labels``, suffix .txt."""
    s = str(image)
    i = s.rfind(f"{os.sep}images{os.sep}")
    return Path(s[:i] + f"{os.sep}labels{os.sep}" + s[i + 8:]).with_suffix(".txt") if i >= 0 else image.with_suffix(".txt")


def check_in_step(entry: Path) -> int:
    """Images of one split folder and their labels correspond one to one; returns the image count."""
    images = _images(entry)
    for im in images:
        if not label_path(im).is_file():
            raise SatSplatError(f"image without its label file {label_path(im)} (images and labels are out of "
                                f"step; rebuild or resume the dataset)", im)
    if entry.is_dir():
        labels_dir = label_path(entry / "x.png").parent
        if labels_dir.is_dir():
            stems = {label_path(im) for im in images}
            for lab in sorted(labels_dir.rglob("*.txt")):
                if lab not in stems:
                    raise SatSplatError("label file without its image (images and labels are out of step; "
                                        "rebuild or resume the dataset)", lab)
    return len(images)


def _manifest_for(entry: Path) -> Path | None:
    for parent in [entry, *entry.parents][:4]:
        if (parent / "dataset.json").is_file():
            return parent / "dataset.json"
    return None


def _test_families_in_manifest(path: Path) -> list[str]:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        raise SatSplatError("unreadable dataset manifest", path) from None
    names = set()
    spec = d.get("spec", {}) if isinstance(d, dict) else {}
    names.update([spec.get("family")] if spec.get("family") and not spec.get("families") else [])
    names.update(spec.get("families", []) or [])
    names.update(spec.get("val_families", []) or [])
    names.update((d.get("families") or {}).keys() if isinstance(d.get("families"), dict) else [])
    return sorted(n for n in names if n in FAMILIES and FAMILIES[n].role == "test")


def _test_scene(folder: Path) -> str | None:
    """Why a scene folder is test-only (its target), or None."""
    try:
        d = json.loads((folder / "scene.json").read_text())
    except (OSError, ValueError):
        return None
    target = (d.get("spec", {}) or {}).get("target", d.get("target", {})) or {}
    if target.get("cad_path") or target.get("cad"):
        return f"a CAD model ({target.get('cad_path') or target.get('cad')}): CAD targets such as Sentinel-6 are test-only"
    family = target.get("family") or (target.get("design") or {}).get("family")
    if family in FAMILIES and FAMILIES[family].role == "test":
        return f"the test-only family {family!r}"
    return None


def check_training_data(data: dict, yaml_path) -> dict:
    """Check a parsed dataset (``check_det_dataset``'s dict); returns {split: image count}."""
    yaml_path = Path(yaml_path)
    counts = {}
    for split in ("train", "val"):
        n = 0
        for entry in _entries(data.get(split)):
            n += check_in_step(entry)
            if split != "train":
                continue
            man = _manifest_for(entry)
            if man is not None:
                bad = _test_families_in_manifest(man)
                if bad:
                    raise SatSplatError(f"this dataset holds the test-only famil{'ies' if len(bad) > 1 else 'y'} "
                                        f"{', '.join(bad)}: it must never be trained on", man)
            for scene_json in [p for p in [entry, *entry.parents][:3] if (p / "scene.json").is_file()]:
                why = _test_scene(scene_json)
                if why:
                    raise SatSplatError(f"training images from {why}", scene_json / "scene.json")
        counts[split] = n
    if counts.get("train", 0) == 0:
        raise SatSplatError("the dataset has no training images", yaml_path)
    return counts
