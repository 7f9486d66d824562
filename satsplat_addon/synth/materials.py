"""Spacecraft surface materials as plain data (the Blender layer turns them into shader nodes).

A ``MaterialSpec`` names a *kind* (what the surface is) and the few numbers its shader needs.
Colours are linear RGB. ``bump`` is the crinkle strength of multi-layer insulation (MLI);
``pattern`` holds the cell / tile grid of solar cells and radiators (``rows``, ``cols``,
``gap`` as a fraction of a cell, ``gap_color``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import SatSplatError

#: Surface kinds the Blender layer knows how to shade.
MATERIAL_KINDS: tuple[str, ...] = (
    "mli_gold", "mli_silver", "white_paint", "black_paint", "radiator", "aluminium",
    "solar_cells", "panel_back", "dish_reflector", "nozzle_metal", "black_plastic",
    "mli_black", "kapton_amber", "osr_mirror", "ion_grid",
)


@dataclass(frozen=True)
class MaterialSpec:
    kind: str
    color: tuple[float, float, float]
    roughness: float
    metallic: float
    bump: float = 0.0
    pattern: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in MATERIAL_KINDS:
            raise SatSplatError(f"unknown material kind {self.kind!r} (known: {', '.join(MATERIAL_KINDS)})")
        object.__setattr__(self, "color", tuple(float(c) for c in self.color))
        if len(self.color) != 3:
            raise SatSplatError(f"material {self.kind}: colour needs 3 components, got {self.color}")

    def to_json(self) -> dict:
        pattern = {k: (list(v) if isinstance(v, (tuple, list)) else v) for k, v in self.pattern.items()}
        return asdict(self) | {"color": list(self.color), "pattern": pattern}

    @classmethod
    def from_json(cls, d: dict) -> "MaterialSpec":
        try:
            return cls(d["kind"], tuple(d["color"]), float(d["roughness"]), float(d["metallic"]),
                       float(d.get("bump", 0.0)), dict(d.get("pattern", {})))
        except (KeyError, TypeError, ValueError) as e:
            raise SatSplatError(f"malformed material record {d!r}: {e}") from None


# Base appearance of each kind: colour, roughness, metallic, bump.
_BASE = {
    "mli_gold": ((0.80, 0.45, 0.12), 0.30, 1.0, 0.6),
    "mli_silver": ((0.85, 0.85, 0.87), 0.25, 1.0, 0.6),
    "white_paint": ((0.80, 0.80, 0.78), 0.55, 0.0, 0.0),
    "black_paint": ((0.03, 0.03, 0.03), 0.45, 0.0, 0.0),
    "radiator": ((0.85, 0.86, 0.88), 0.15, 0.3, 0.0),
    "aluminium": ((0.75, 0.75, 0.76), 0.35, 1.0, 0.0),
    "solar_cells": ((0.02, 0.03, 0.09), 0.12, 0.0, 0.0),
    "panel_back": ((0.45, 0.45, 0.45), 0.6, 0.0, 0.0),
    "dish_reflector": ((0.85, 0.85, 0.82), 0.5, 0.0, 0.0),
    "nozzle_metal": ((0.25, 0.24, 0.23), 0.35, 1.0, 0.0),
    "black_plastic": ((0.05, 0.05, 0.05), 0.6, 0.0, 0.0),
    "mli_black": ((0.04, 0.04, 0.045), 0.35, 0.6, 0.6),      # black Kapton blanket, crinkled
    "kapton_amber": ((0.55, 0.22, 0.05), 0.3, 0.4, 0.5),      # amber Kapton, crinkled
    "osr_mirror": ((0.9, 0.9, 0.92), 0.05, 1.0, 0.0),         # optical solar reflector tiles
    "ion_grid": ((0.3, 0.3, 0.32), 0.45, 1.0, 0.0),           # molybdenum / carbon grid
}


def make_material(kind: str, rng: np.random.Generator | None = None, jitter: float = 0.06, **overrides) -> MaterialSpec:
    """A material of ``kind`` with its base look, colour/roughness jittered by ``rng`` when given."""
    if kind not in _BASE:
        raise SatSplatError(f"unknown material kind {kind!r} (known: {', '.join(MATERIAL_KINDS)})")
    color, rough, metal, bump = _BASE[kind]
    color = np.asarray(color, dtype=np.float64)
    if rng is not None and jitter > 0:
        color = np.clip(color * (1.0 + rng.uniform(-jitter, jitter, 3)), 0.0, 1.0)
        rough = float(np.clip(rough + rng.uniform(-jitter, jitter), 0.05, 0.95))
    pattern = {}
    if kind == "solar_cells":
        pattern = {"rows": 8, "cols": 6, "gap": 0.06, "gap_color": (0.6, 0.6, 0.62)}
    elif kind == "radiator":
        pattern = {"rows": 10, "cols": 6, "gap": 0.04, "gap_color": (0.3, 0.3, 0.32)}
    elif kind == "osr_mirror":
        pattern = {"rows": 16, "cols": 12, "gap": 0.06, "gap_color": (0.2, 0.2, 0.22)}
    args = dict(kind=kind, color=tuple(float(c) for c in color), roughness=float(rough), metallic=float(metal),
                bump=float(bump), pattern=pattern)
    pat = overrides.pop("pattern", None)
    args.update(overrides)
    if pat:
        args["pattern"] = {**pattern, **pat}
    return MaterialSpec(**args)
