"""A spacecraft design as plain data: parts with a shape, a pose, materials and a class.

Every part is one labelled instance (one Blender object, one object index, one box) unless
its class is ``None`` (booms, masts, struts: rendered, never boxed). Shapes are built in
their own local frame, which the part's ``rotation`` (3x3, local -> body) and ``location``
place in the spacecraft body frame. Body frame: +X ram, +Y the wing axis (orbit normal),
+Z zenith; the bus is centred on the origin.

Shape parameters (metres) and material slots, by shape:

* ``box``: ``sx sy sz``; ``face_materials`` 6 ints for the faces +X -X +Y -Y +Z -Z.
* ``hex_prism``: ``radius`` (circumradius) ``height`` along Z; ``face_materials`` 8 ints:
  the 6 sides counter-clockwise from the one facing +X, then the +Z and -Z caps.
* ``oct_prism``: ``radius`` (circumradius) ``height`` along Z; ``face_materials`` 10 ints: the
  8 sides counter-clockwise from the one facing +X (normals at 0, 45, ... deg), then the caps.
* ``cylinder``: ``radius height segments``; ``face_materials`` (side, +Z cap, -Z cap).
  The four bus shapes take ``rings``: extra coaxial cylinders ``[z_centre, radius, height]``
  merged into the same object (launch-adapter rings, stacked modules).
* ``panel_wing``: ``n_panels`` panels of ``panel_length`` (along +Z) x ``panel_width``
  (along X) x ``thickness``, separated by ``gap``, the first starting at ``start``; cells face
  +Y. Materials (cells, back, frame).
* ``disc_array``: a circular fan array in the XZ plane centred at ``(0, 0, radius + start)``,
  ``gores`` segments, ``hub_radius``; cells face +Y. Materials (cells, back, frame).
* ``rod``: ``radius length`` along +Z from the origin. Materials (rod,).
* ``dish``: paraboloid of ``radius`` and ``depth`` opening towards +Z, vertex at
  ``z = base``; a feed on ``struts`` at the focus when ``feed``. Materials (reflector, feed).
  ``offset`` (optional, 0..1.5): an offset-fed reflector, the aperture disc's centre moved
  ``offset x radius`` along +X off the paraboloid's axis, its feed at the focus on one arm.
* ``horn``: pyramidal horn, ``throat`` square at z=0 flaring to ``aperture_x x aperture_y``
  at ``z = length``; ``conical`` (optional): a conical horn of aperture diameter
  ``aperture_x``. Materials (outside, inside).
* ``helix``: an axial-mode helix antenna: ``turns`` turns of ``pitch`` and ``radius`` of a
  wire of ``wire_radius``, above a ground disc of ``ground_radius``. Materials (wire, ground).
* ``patch_array``: a tile ``sx x sy x thickness`` on z in [0, thickness] carrying
  ``rows x cols`` raised patches. Materials (substrate, patches).
* ``nozzle``: a ``chamber_radius x chamber_length`` chamber on z in [0, chamber_length]
  and a bell from ``throat_radius`` to ``exit_radius`` over ``length`` above it (exit at the top).
  Materials (bell, chamber).
* ``hall_thruster``: a Hall-effect thruster: a cylinder of ``radius`` and ``length`` whose
  top face carries the annular discharge channel (``channel`` = its width as a fraction of
  the radius) around a central pole. Materials (body, channel).
* ``ion_thruster``: a gridded ion thruster: a cylinder of ``radius`` and ``length`` closed by
  a slightly domed grid (``dome`` height) at the top. Materials (body, grid).
* ``star_tracker``: a ``size`` cube with a conical sun baffle of ``baffle_length`` along +Z.
  Materials (body, baffle). Unlabelled hardware: it belongs to no class.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..detections import CLASSES
from ..errors import SatSplatError
from .materials import MaterialSpec

SHAPE_PARAMS: dict[str, tuple[str, ...]] = {
    "box": ("sx", "sy", "sz"),
    "hex_prism": ("radius", "height"),
    "oct_prism": ("radius", "height"),
    "cylinder": ("radius", "height"),
    "panel_wing": ("n_panels", "panel_length", "panel_width", "thickness", "gap", "start"),
    "disc_array": ("radius", "thickness", "gores", "hub_radius", "start"),
    "rod": ("radius", "length"),
    "dish": ("radius", "depth"),
    "horn": ("throat", "aperture_x", "aperture_y", "length"),
    "patch_array": ("sx", "sy", "thickness", "rows", "cols"),
    "nozzle": ("exit_radius", "throat_radius", "length", "chamber_radius", "chamber_length"),
    "helix": ("radius", "pitch", "turns", "wire_radius", "ground_radius"),
    "hall_thruster": ("radius", "length", "channel"),
    "ion_thruster": ("radius", "length", "dome"),
    "star_tracker": ("size", "baffle_length"),
}
BUS_SHAPES = ("box", "hex_prism", "oct_prism", "cylinder")
SHAPES = tuple(SHAPE_PARAMS)


@dataclass(frozen=True, eq=False)
class Part:
    name: str
    cls: str | None
    shape: str
    params: dict
    location: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    materials: tuple[MaterialSpec, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        where = f"part {self.name!r}"
        if self.cls is not None and self.cls not in CLASSES:
            raise SatSplatError(f"{where}: class {self.cls!r} is not one of {CLASSES} (or None)")
        if self.shape not in SHAPE_PARAMS:
            raise SatSplatError(f"{where}: unknown shape {self.shape!r} (known: {', '.join(SHAPES)})")
        missing = [k for k in SHAPE_PARAMS[self.shape] if k not in self.params]
        if missing:
            raise SatSplatError(f"{where}: shape {self.shape} needs parameters {missing}")
        R = np.asarray(self.rotation, dtype=np.float64)
        if R.shape != (3, 3) or np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise SatSplatError(f"{where}: rotation must be a 3x3 rotation matrix")
        object.__setattr__(self, "rotation", tuple(tuple(float(v) for v in row) for row in R))
        object.__setattr__(self, "location", tuple(float(v) for v in self.location))
        if not self.materials:
            raise SatSplatError(f"{where}: needs at least one material")
        object.__setattr__(self, "materials", tuple(self.materials))

    @property
    def matrix(self) -> np.ndarray:
        """4x4 local -> body transform."""
        M = np.eye(4)
        M[:3, :3] = self.rotation
        M[:3, 3] = self.location
        return M

    def local_bounds(self) -> np.ndarray:
        """(2,3) min/max corners of the shape in its local frame (conservative)."""
        p = self.params
        s = self.shape
        if s == "box":
            h = np.array([p["sx"], p["sy"], p["sz"]]) / 2
            lo, hi = -h, h
        elif s in ("hex_prism", "oct_prism", "cylinder"):
            r, h = p["radius"], p["height"] / 2
            lo, hi = np.array([-r, -r, -h]), np.array([r, r, h])
        elif s == "panel_wing":
            n = int(p["n_panels"])
            length = p["start"] + n * p["panel_length"] + (n - 1) * p["gap"]
            w, t = p["panel_width"] / 2, p["thickness"]
            lo, hi = np.array([-w, -t, 0.0]), np.array([w, t, length])
        elif s == "disc_array":
            r, t = p["radius"], p["thickness"]
            lo, hi = np.array([-r, -t, 0.0]), np.array([r, t, p["start"] + 2 * r])
        elif s == "rod":
            lo, hi = np.array([-p["radius"], -p["radius"], 0.0]), np.array([p["radius"], p["radius"], p["length"]])
        elif s == "dish":
            r, off = p["radius"], float(p.get("offset", 0.0)) * p["radius"]
            f = r * r / (4 * max(p["depth"], 1e-6))
            rim = ((off + r) ** 2) / (4 * f)  # the highest rim point of an offset section
            top = p.get("base", 0.0) + max(p["depth"], rim, f * 1.05)
            lo, hi = np.array([min(-r, off - r), -r, 0.0]), np.array([off + r, r, top])
            if off > 0:  # the section's low rim, its mount hub and feed arm reach just below the vertex plane
                lo[2] = p.get("base", 0.0) - 0.05
                hi[2] += float(p.get("thickness", 0.02))
        elif s == "horn" and p.get("conical", False):  # with its waveguide flange below the throat
            a = max(p["aperture_x"] / 2, p["throat"] / 2 + 0.02)
            lo, hi = np.array([-a, -a, -0.05]), np.array([a, a, p["length"]])
        elif s == "horn":
            a = max(p["aperture_x"], p["aperture_y"], p["throat"]) / 2
            lo, hi = np.array([-a, -a, 0.0]), np.array([a, a, p["length"]])
        elif s == "helix":
            a = max(p["radius"] + p["wire_radius"], p["ground_radius"])
            lo, hi = np.array([-a, -a, -0.02]), np.array([a, a, p["pitch"] * p["turns"] + 0.05])
        elif s in ("hall_thruster", "ion_thruster"):
            r = p["radius"]
            lo, hi = np.array([-r, -r, 0.0]), np.array([r, r, p["length"] + max(p.get("dome", 0.0), 0.05 * r)])
        elif s == "star_tracker":
            a = max(p["size"] / 2, 0.6 * p["size"])
            lo, hi = np.array([-a, -a, 0.0]), np.array([a, a, p["size"] + p["baffle_length"]])
        elif s == "patch_array":
            lo, hi = np.array([-p["sx"] / 2, -p["sy"] / 2, 0.0]), np.array([p["sx"] / 2, p["sy"] / 2, 2 * p["thickness"]])
        else:  # nozzle
            r = max(p["exit_radius"], p["chamber_radius"])
            lo, hi = np.array([-r, -r, 0.0]), np.array([r, r, p["chamber_length"] + p["length"]])
        for z_c, radius, height in p.get("rings", []) if s in BUS_SHAPES else []:
            lo = np.minimum(lo, [-radius, -radius, z_c - height / 2])
            hi = np.maximum(hi, [radius, radius, z_c + height / 2])
        return np.stack([lo, hi])

    def body_corners(self) -> np.ndarray:
        """The 8 corners of the local bounds in the body frame."""
        lo, hi = self.local_bounds()
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        return corners @ np.asarray(self.rotation).T + np.asarray(self.location)

    def to_json(self) -> dict:
        return {"name": self.name, "class": self.cls, "shape": self.shape, "params": _plain(self.params),
                "location": list(self.location), "rotation": [list(r) for r in self.rotation],
                "materials": [m.to_json() for m in self.materials]}

    @classmethod
    def from_json(cls, d: dict) -> "Part":
        try:
            return cls(d["name"], d["class"], d["shape"], dict(d["params"]), tuple(d["location"]),
                       tuple(tuple(r) for r in d["rotation"]), tuple(MaterialSpec.from_json(m) for m in d["materials"]))
        except (KeyError, TypeError) as e:
            raise SatSplatError(f"malformed part record: {e}") from None


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


@dataclass(frozen=True, eq=False)
class SpacecraftDesign:
    """A whole spacecraft: the family and seed that made it and its parts (names unique)."""

    family: str
    seed: int
    parts: tuple[Part, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "parts", tuple(self.parts))
        if not self.parts:
            raise SatSplatError(f"design {self.family}/{self.seed} has no parts")
        names = [p.name for p in self.parts]
        if len(set(names)) != len(names):
            raise SatSplatError(f"design {self.family}/{self.seed}: part names must be unique")

    def labelled_parts(self) -> list[Part]:
        return [p for p in self.parts if p.cls is not None]

    def class_counts(self) -> dict[str, int]:
        counts = {c: 0 for c in CLASSES}
        for p in self.labelled_parts():
            counts[p.cls] += 1
        return counts

    def bounding_radius(self) -> float:
        """Radius of a sphere about the body origin holding every part (from the local bounds)."""
        return float(max(np.linalg.norm(p.body_corners(), axis=1).max() for p in self.parts))

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre, radius): the centre of the parts' bounding box and the sphere about it holding them."""
        corners = np.concatenate([p.body_corners() for p in self.parts])
        centre = (corners.min(axis=0) + corners.max(axis=0)) / 2.0
        return centre, float(np.linalg.norm(corners - centre, axis=1).max())

    def to_json(self) -> dict:
        return {"family": self.family, "seed": int(self.seed), "parts": [p.to_json() for p in self.parts]}

    @classmethod
    def from_json(cls, d: dict) -> "SpacecraftDesign":
        try:
            return cls(d["family"], int(d["seed"]), tuple(Part.from_json(p) for p in d["parts"]))
        except (KeyError, TypeError) as e:
            raise SatSplatError(f"malformed design record: {e}") from None


def read_design_file(path) -> SpacecraftDesign:
    """A design from a JSON file: a design record, or a ``scene.json`` / dataset design record holding one."""
    from pathlib import Path

    from ..io.atomic import read_json

    path = Path(path)
    data = read_json(path)
    if isinstance(data, dict) and isinstance(data.get("target"), dict) and "design" in data["target"]:
        data = data["target"]["design"]  # scene.json
    elif isinstance(data, dict) and isinstance(data.get("design"), dict):
        data = data["design"]  # dataset designs/dNNNNN.json
    if not isinstance(data, dict) or "parts" not in data:
        raise SatSplatError("no spacecraft design in this file (expected a design, scene.json or design record)", path)
    try:
        return SpacecraftDesign.from_json(data)
    except SatSplatError as e:
        raise SatSplatError(str(e), path) from None
