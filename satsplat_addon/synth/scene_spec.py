"""Everything that defines a synthetic scene, as plain data (written to ``scene.json``).

The project's DEFAULT scene (``satsplat synth scene`` with no target arguments) is the
mission's case: a spacecraft of the ``unknown`` family (never trained on), seed
``DEFAULT_SEED``, 84 views of a circumnavigation weaving +-30 deg in elevation, 320x240.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import SatSplatError
from .capture import CaptureSpec
from .design import SpacecraftDesign
from .families import get_family
from .labels import LabelRules
from .lighting import Lighting
from .render_settings import RenderSettings

DEFAULT_FAMILY = "unknown"
DEFAULT_SEED = 6


@dataclass(frozen=True)
class DatasetDesign:
    """Where a procedural design comes from when it is one of a detector dataset's: design ``index``
    of ``satsplat synth dataset --family F --designs designs --seed seed --val-fraction val_fraction``
    (its seed is ``seed * 1_000_000 + index``), and the ``split`` it went to there."""

    seed: int
    index: int
    designs: int
    val_fraction: float
    split: str

    def to_json(self) -> dict:
        return {"seed": self.seed, "index": self.index, "designs": self.designs, "val_fraction": self.val_fraction,
                "split": self.split}

    @classmethod
    def from_json(cls, d: dict) -> "DatasetDesign":
        return cls(int(d["seed"]), int(d["index"]), int(d["designs"]), float(d["val_fraction"]), str(d["split"]))


@dataclass(frozen=True)
class TargetSpec:
    """A procedural design (``family`` + ``seed``; ``dataset`` says which design of a detector
    dataset it is, when it is one), a given design (``design``, e.g. hand-built or read from a
    scene.json) or a CAD model (``cad_path`` + ``labels_path``)."""

    family: str | None = None
    seed: int | None = None
    cad_path: str | None = None
    labels_path: str | None = None
    design: SpacecraftDesign | None = None
    dataset: DatasetDesign | None = None

    def __post_init__(self) -> None:
        sampled = self.family is not None or self.seed is not None
        cad = self.cad_path is not None or self.labels_path is not None
        if sum([sampled, cad, self.design is not None]) > 1:
            raise SatSplatError("a target is one of: a design family + seed, a design, or a CAD model + label map")
        if self.dataset is not None and not sampled:
            raise SatSplatError("a dataset's design is a procedural design: give its family and seed")
        if cad and (self.cad_path is None or self.labels_path is None):
            raise SatSplatError("a CAD target needs both the model file and its label map (object name -> class)")
        if not cad and self.design is None:
            object.__setattr__(self, "family", DEFAULT_FAMILY if self.family is None else self.family)
            object.__setattr__(self, "seed", DEFAULT_SEED if self.seed is None else int(self.seed))
            get_family(self.family)

    @property
    def kind(self) -> str:
        return "cad" if self.cad_path is not None else "design"

    def to_json(self) -> dict:
        d = {"kind": self.kind, "family": self.family, "seed": self.seed,
             "cad_path": self.cad_path, "labels_path": self.labels_path,
             "design": None if self.design is None else self.design.to_json()}
        if self.dataset is not None:  # recorded only when set: other scenes' records are unchanged
            d["dataset"] = self.dataset.to_json()
        return d


@dataclass(frozen=True)
class SceneSpec:
    target: TargetSpec = field(default_factory=TargetSpec)
    capture: CaptureSpec = field(default_factory=CaptureSpec)
    lighting: Lighting = field(default_factory=Lighting)
    render: RenderSettings = field(default_factory=RenderSettings)
    labels: LabelRules = field(default_factory=LabelRules)
    points_per_frame: int = 1500
    max_points: int = 100_000
    seed: int = 0  # camera noise, point sampling

    def to_json(self) -> dict:
        return {"target": self.target.to_json(), "capture": self.capture.to_json(),
                "lighting": self.lighting.to_json(), "render": self.render.to_json(),
                "labels": self.labels.to_json(), "points_per_frame": self.points_per_frame,
                "max_points": self.max_points, "seed": self.seed}

    @classmethod
    def from_json(cls, d: dict) -> "SceneSpec":
        try:
            t = d["target"]
            design = SpacecraftDesign.from_json(t["design"]) if t.get("design") else None
            sampled = design is None
            dataset = DatasetDesign.from_json(t["dataset"]) if t.get("dataset") else None
            return cls(TargetSpec(t.get("family") if sampled else None, t.get("seed") if sampled else None,
                                  t.get("cad_path"), t.get("labels_path"), design, dataset),
                       CaptureSpec.from_json(d["capture"]), Lighting.from_json(d["lighting"]),
                       RenderSettings.from_json(d["render"]), LabelRules(**d["labels"]),
                       int(d.get("points_per_frame", 1500)), int(d.get("max_points", 100_000)), int(d.get("seed", 0)))
        except (KeyError, TypeError, ValueError) as e:
            raise SatSplatError(f"malformed scene spec: {e}") from None


def read_scene_spec(path) -> SceneSpec:
    """The spec recorded in a ``scene.json`` (to rebuild that scene exactly)."""
    from pathlib import Path

    from ..io.atomic import read_json

    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or "spec" not in data:
        raise SatSplatError("not a scene.json (no 'spec')", path)
    try:
        return SceneSpec.from_json(data["spec"])
    except SatSplatError as e:
        raise SatSplatError(str(e), path) from None
