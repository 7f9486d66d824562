"""A YOLO detector dataset from many designs of one or several families, resumably.

``designs`` spacecraft (design ``i`` has seed ``seed * 1_000_000 + i``), each seen from
``views_per_design`` random views with random lighting. One family (``family``), or several
(``families``: design ``i`` belongs to ``families[i % len(families)]``), every one of role
``train``. The ``train``/``val`` split is BY DESIGN (a design's views all go to one split,
chosen by a seeded permutation); ``val_families`` are held out BY FAMILY: their
``val_family_designs`` designs each (indices after the training designs) all go to the
``valfam`` split. Families of role ``test`` (``unknown``) can go into no dataset. Layout::

    out/
      images/train/<family>_d00012_v03.png   images/val/...   images/valfam/...
      labels/train/<family>_d00012_v03.txt   labels/val/...   labels/valfam/...  (YOLO)
      designs/d00012.json     the design, its family, split, every view's camera, lighting, augmentation, labels
      data.yaml               ultralytics dataset file (val = val + valfam), names in CLASSES order
      dataset.json            the manifest: spec, family settings, the split (seeds per split and family),
                              images and boxes per class per split

Views: ``views="classic"`` (the original): a direction uniform on the sphere; distance = the
auto range (the design's bounding sphere over 90 % of the width) times U(``range_factor``);
lighting ``lighting.random_lighting`` (sun within 80 deg of the camera's back). ``"varied"``:
the distance log-uniform over ``range_factor`` (from close-ups that cut parts at the border to
the whole spacecraft small in frame), lighting ``lighting.varied_lighting`` (any sun
direction, eclipse, the Earth in the background). Both aim within ``aim_jitter`` x the
bounding radius of its centre and roll the image U(+-``roll_deg``). ``augment``
(``synth.augment``) degrades each image after rendering, seeded per image.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..cameras import Camera, look_at_rotation
from ..detections import CLASSES, Detections
from ..errors import SatSplatError
from ..io.atomic import write_json
from ..io.cache import Manifest, fingerprint
from ..io.images import write_image
from ..io.progress import ProgressCallback, track
from .capture import auto_range, intrinsics_for
from .augment import ImageAugment, augment_image
from .families import get_family
from .frame_labels import label_frame
from .label_files import class_counts, write_data_yaml, write_yolo
from .labels import LabelRules, PartLabel, to_detections
from .lighting import Lighting, random_lighting, varied_lighting
from .noise import add_sensor_noise
from .render_api import design_instances
from .render_settings import RenderSettings
from .sampler import sample_design
from .design import SpacecraftDesign
from .scene_spec import DatasetDesign, TargetSpec

DATASET_FORMAT = 1
SPLITS = ("train", "val", "valfam")
VIEW_MODES = ("classic", "varied")


@dataclass(frozen=True)
class DatasetSpec:
    family: str = "known"
    designs: int = 100
    views_per_design: int = 10
    seed: int = 0
    val_fraction: float = 0.2
    render: RenderSettings = field(default_factory=RenderSettings)
    labels: LabelRules = field(default_factory=LabelRules)
    fov_deg: float = 45.0
    range_factor: tuple = (0.7, 1.3)
    aim_jitter: float = 0.25
    roll_deg: float = 20.0
    families: tuple = ()          # several training families (overrides ``family``)
    val_families: tuple = ()      # families held out whole: their designs go to the valfam split
    val_family_designs: int = 0   # designs of each held-out family
    views: str = "classic"
    augment: ImageAugment = field(default_factory=ImageAugment)

    def __post_init__(self) -> None:
        object.__setattr__(self, "families", tuple(self.families))
        object.__setattr__(self, "val_families", tuple(self.val_families))
        for name in self.train_families:
            fam = get_family(name)
            if fam.role == "test":
                raise SatSplatError(f"family {name!r} is test-only (the default scene and the experiment's unknown "
                                    f"satellite belong to it): it can go into no dataset")
            if fam.role != "train":
                raise SatSplatError(f"family {name!r} has role {fam.role!r}: only 'train' families go into the train "
                                    f"split (give a held-out family with --val-families)")
        for name in self.val_families:
            if get_family(name).role == "test":
                raise SatSplatError(f"family {name!r} is test-only (the default scene and the experiment's unknown "
                                    f"satellite belong to it): it cannot go into a dataset, not even as validation")
            if name in self.train_families:
                raise SatSplatError(f"family {name!r} is both a training and a held-out validation family")
        if len(set(self.train_families)) != len(self.train_families):
            raise SatSplatError(f"a family is listed twice: {', '.join(self.train_families)}")
        if int(self.designs) < 1 or int(self.views_per_design) < 1:
            raise SatSplatError(f"a dataset needs >= 1 design and >= 1 view per design, got "
                                f"{self.designs} x {self.views_per_design}")
        if int(self.val_family_designs) < 0 or (self.val_families and int(self.val_family_designs) < 1):
            raise SatSplatError(f"held-out families need >= 1 design each, got {self.val_family_designs}")
        if not (0.0 <= self.val_fraction < 1.0):
            raise SatSplatError(f"val fraction must be in [0, 1), got {self.val_fraction}")
        if self.views not in VIEW_MODES:
            raise SatSplatError(f"views must be one of {VIEW_MODES}, got {self.views!r}")
        lo, hi = self.range_factor
        if not (0 < lo <= hi):
            raise SatSplatError(f"range factor must be 0 < low <= high, got {self.range_factor}")

    @property
    def train_families(self) -> tuple[str, ...]:
        return self.families if self.families else (self.family,)

    @property
    def total_designs(self) -> int:
        return int(self.designs) + len(self.val_families) * int(self.val_family_designs)

    def family_of(self, i: int) -> str:
        """The family of design index ``i`` (training designs first, then each held-out family's)."""
        if i < self.designs:
            return self.train_families[i % len(self.train_families)]
        return self.val_families[(i - self.designs) // int(self.val_family_designs)]

    def to_json(self) -> dict:
        d = asdict(self)
        d["render"], d["labels"] = self.render.to_json(), self.labels.to_json()
        d["range_factor"] = list(self.range_factor)
        # fields added with the part library are recorded only when used (older records stay valid)
        for k, default in (("families", ()), ("val_families", ()), ("val_family_designs", 0), ("views", "classic")):
            if getattr(self, k) == default:
                d.pop(k)
            else:
                d[k] = list(getattr(self, k)) if isinstance(default, tuple) else getattr(self, k)
        if self.augment.active:
            d["augment"] = self.augment.to_json()
        else:
            d.pop("augment")
        return d


def design_seed(spec: DatasetSpec, i: int) -> int:
    return int(spec.seed) * 1_000_000 + int(i)


def dataset_design(spec: DatasetSpec, i: int) -> SpacecraftDesign:
    """Design ``i`` of the dataset, exactly as :func:`build_dataset` renders it."""
    if not 0 <= int(i) < spec.total_designs:
        raise SatSplatError(f"design index {i} is not in the dataset's 0..{spec.total_designs - 1}")
    return sample_design(spec.family_of(int(i)), design_seed(spec, int(i)))


def dataset_target(family: str = "known", seed: int = 0, index: int = 0, designs: int = 100,
                   val_fraction: float = 0.2) -> TargetSpec:
    """A scene target that is design ``index`` of the one-family dataset ``satsplat synth dataset
    --family family --designs designs --seed seed --val-fraction val_fraction`` (the shipped
    detector's: known, 100, 0, 0.2), with the split it went to there (train: the detector saw it)."""
    spec = DatasetSpec(family=family, designs=int(designs), seed=int(seed), val_fraction=float(val_fraction))
    design = dataset_design(spec, index)
    return TargetSpec(design.family, design.seed,
                      dataset=DatasetDesign(int(seed), int(index), int(designs), float(val_fraction),
                                            design_splits(spec)[int(index)]))


def design_splits(spec: DatasetSpec) -> list[str]:
    """Split of each design index: ``round(val_fraction * designs)`` training-family designs (at
    least 1 when there are 2+ designs and the fraction is positive) go to val, by a seeded
    permutation; every design of a held-out family goes to valfam."""
    n = int(spec.designs)
    n_val = int(round(spec.val_fraction * n))
    if spec.val_fraction > 0 and n >= 2:
        n_val = min(max(n_val, 1), n - 1)
    order = np.random.default_rng([int(spec.seed), 11]).permutation(n)
    splits = ["train"] * n
    for i in order[:n_val]:
        splits[int(i)] = "val"
    return splits + ["valfam"] * (spec.total_designs - n)


def random_view(rng: np.random.Generator, spec: DatasetSpec, centre, radius: float, name: str) -> Camera:
    W, H = spec.render.width, spec.render.height
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    if spec.views == "varied":
        factor = float(np.exp(rng.uniform(*np.log(np.asarray(spec.range_factor, dtype=np.float64)))))
    else:
        factor = rng.uniform(*spec.range_factor)
    dist = auto_range(radius, spec.fov_deg, 0.9) * factor
    aim = rng.normal(size=3)
    aim *= spec.aim_jitter * radius * rng.uniform() ** (1 / 3) / np.linalg.norm(aim)
    aim += np.asarray(centre, dtype=np.float64)
    centre = aim + dist * d
    R = look_at_rotation(centre, aim, (0.0, 0.0, 1.0), fallback_right=(0.0, 1.0, 0.0))
    a = np.radians(rng.uniform(-spec.roll_deg, spec.roll_deg))
    roll = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    R = roll @ R
    return Camera(**intrinsics_for(W, H, spec.fov_deg), R=R, t=-R @ centre, name=name)


def view_plan(spec: DatasetSpec, i: int, centre, radius: float) -> list[tuple[Camera, Lighting]]:
    rng = np.random.default_rng([int(spec.seed), int(i), 7])
    family = spec.family_of(i)
    plan = []
    for v in range(spec.views_per_design):
        cam = random_view(rng, spec, centre, radius, f"{family}_d{i:05d}_v{v:02d}.png")
        plan.append((cam, varied_lighting(rng, cam) if spec.views == "varied" else random_lighting(rng)))
    return plan


@dataclass
class DatasetResult:
    out: Path
    images: int
    rendered: int
    reused: int
    seconds: float
    boxes_per_class: dict
    boxes_per_split: dict


def build_dataset(spec: DatasetSpec, out_dir, make_renderer, progress: ProgressCallback | None = None,
                  info: dict | None = None) -> DatasetResult:
    """Render the dataset into ``out_dir`` (resuming per image), write data.yaml and dataset.json."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fams = {name: get_family(name) for name in spec.train_families + spec.val_families}
    splits = design_splits(spec)
    manifest = Manifest(out)
    # per family: what every image of it depends on besides its own camera and lighting
    common = {name: fingerprint(DATASET_FORMAT, fam.to_json(), spec.render.to_json(), spec.labels.to_json())
              for name, fam in fams.items()}
    if spec.augment.active:
        common = {name: fingerprint(c, spec.augment.to_json()) for name, c in common.items()}
    W, H = spec.render.width, spec.render.height
    rendered = reused = 0
    per_split: dict[str, list[Detections]] = {s: [] for s in SPLITS}
    per_family: dict[str, list[Detections]] = {name: [] for name in fams}
    total = spec.total_designs * spec.views_per_design
    jobs = ((i, v) for i in range(spec.total_designs) for v in range(spec.views_per_design))
    state: dict = {"i": None}
    what = spec.family if not spec.families else f"{len(spec.families)} families"

    def save_record() -> None:
        """The design's record with the views done so far (rewritten after every view: a resumed
        job redoes at most the image it was on)."""
        i, design = state["i"], state["design"]
        write_json(out / "designs" / f"d{i:05d}.json", {
            "index": i, "seed": design.seed, "family": design.family, "split": state["split"],
            "design": design.to_json(), "views": state["views"]}, indent=None)

    def close_renderer() -> None:
        if state.get("renderer") is not None:
            state["renderer"].close()
        state["renderer"] = None

    try:
        for i, v in track(jobs, total=total, desc=f"synth dataset ({what})", callback=progress):
            if state["i"] != i:
                close_renderer()
                design = dataset_design(spec, i)
                state.update(i=i, design=design, split=splits[i], views=[], renderer=None,
                             plan=view_plan(spec, i, *design.bounding_sphere()), instances=design_instances(design),
                             done=_recorded_views(out / "designs" / f"d{i:05d}.json"))
            design, split = state["design"], state["split"]
            cam, light = state["plan"][v]
            rel_img = f"images/{split}/{cam.name}"
            label_path = out / "labels" / split / (Path(cam.name).stem + ".txt")
            fp = fingerprint(common[design.family], design.seed, split, cam.K, cam.R, cam.t, light.to_json())
            done = state["done"].get(rel_img)
            if done is not None and manifest.is_fresh(rel_img, fp) and label_path.exists():
                labels, secs = [PartLabel.from_json(d) for d in done["labels"]], float(done["render_seconds"])
                steps = list(done.get("augment", []))
                reused += 1
            else:
                if state["renderer"] is None:
                    state["renderer"] = make_renderer(TargetSpec(design.family, design.seed), design, spec.render)
                    state["tris"] = state["renderer"].triangles()
                    info = {**(info or {}), **getattr(state["renderer"], "info", {})}
                ts = time.perf_counter()
                frame = state["renderer"].render(cam, light)
                secs = time.perf_counter() - ts
                labels = label_frame(frame, cam, state["instances"], state["tris"], spec.labels)
                image = frame.rgb
                if spec.render.noise > 0:
                    image = add_sensor_noise(image, spec.render.noise, np.random.default_rng([spec.seed, i, v, 1]))
                steps = []
                if spec.augment.active:
                    image, steps = augment_image(image, spec.augment, np.random.default_rng([spec.seed, i, v, 2]))
                write_image(out / rel_img, image)
                write_yolo(label_path, to_detections(labels), W, H)
                manifest.record(rel_img, fp)
                rendered += 1
            dets = to_detections(labels)
            per_split[split].append(dets)
            per_family[design.family].append(dets)
            record = {"image": rel_img, "camera": {"K": cam.K.tolist(), "R": cam.R.tolist(), "t": cam.t.tolist()},
                      "lighting": light.to_json(), "render_seconds": secs,
                      "labels": [lab.to_json() for lab in labels]}
            if spec.augment.active:
                record["augment"] = steps
            state["views"].append(record)
            save_record()
    finally:
        close_renderer()
    yaml_splits = {"train": "images/train", "val": "images/val"}
    if spec.val_families:
        yaml_splits["valfam"] = "images/valfam"  # scored apart; not ultralytics' val (it picks best.pt)
    write_data_yaml(out / "data.yaml", out, yaml_splits, CLASSES)
    counts = {s: class_counts(d) for s, d in per_split.items()}
    all_counts = class_counts([d for ds in per_split.values() for d in ds])
    seeds = {s: [design_seed(spec, i) for i in range(spec.total_designs) if splits[i] == s] for s in SPLITS}
    by_family = {s: {name: [design_seed(spec, i) for i in range(spec.total_designs)
                            if splits[i] == s and spec.family_of(i) == name] for name in fams} for s in SPLITS}
    manifest_json = {
        "generator": "satsplat.synth.dataset", "satsplat_version": __version__, "format": DATASET_FORMAT,
        "classes": list(CLASSES), "spec": spec.to_json(), "renderer": info or {},
        "splits": seeds, "images_per_split": {s: len(d) for s, d in per_split.items()},
        "boxes_per_class": all_counts, "boxes_per_split": counts,
    }
    if not spec.families and not spec.val_families:  # the single-family record, as before
        fam = fams[spec.family]
        manifest_json |= {"family_role": fam.role, "family_settings": fam.to_json()}
    else:
        manifest_json |= {
            "families": {name: {"role": fam.role, "held_out": name in spec.val_families, "settings": fam.to_json()}
                         for name, fam in fams.items()},
            "splits_by_family": {s: {k: v for k, v in d.items() if v} for s, d in by_family.items()},
            "boxes_per_family": {name: class_counts(d) for name, d in per_family.items()},
        }
    write_json(out / "dataset.json", manifest_json)
    return DatasetResult(out, total, rendered, reused, time.perf_counter() - t0, all_counts, counts)


def _recorded_views(record_path: Path) -> dict:
    """{image path: view record} of a design record written by an earlier run (empty if none)."""
    try:
        rec = json.loads(record_path.read_text())
        return {view["image"]: view for view in rec.get("views", [])}
    except (OSError, ValueError, KeyError, TypeError):
        return {}
