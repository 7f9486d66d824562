"""Where parts can sit on a bus: its faces as planar patches, and non-overlapping placement.

A face has a centre on the surface, an outward normal ``n`` and in-plane axes ``u, v`` with
``u x v = n`` (so the rotation with columns ``(u, v, n)`` takes a part's local +Z out of the
face). Lateral faces are named ``side<deg>`` after the azimuth of their normal (``side90``
faces +Y, where the wings go); the caps are ``top`` (+Z) and ``bottom`` (-Z). Cylinder sides
are narrow flat patches at 45 deg steps, set slightly into the curved wall.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_Z = np.array([0.0, 0.0, 1.0])


@dataclass
class Face:
    name: str
    origin: np.ndarray
    normal: np.ndarray
    u: np.ndarray
    v: np.ndarray
    half_u: float
    half_v: float
    round: bool = False  # a disk of radius half_u (caps of round buses)
    occupied: list = field(default_factory=list)  # (a, b, radius) circles already used
    full: bool = False  # covered (e.g. by a body-mounted panel)

    @property
    def frame(self) -> np.ndarray:
        """Rotation with columns (u, v, n): part local axes -> body axes."""
        return np.stack([self.u, self.v, self.normal], axis=1)

    def point(self, a: float, b: float, lift: float = 0.0) -> np.ndarray:
        return self.origin + a * self.u + b * self.v + lift * self.normal

    def fits(self, a: float, b: float, radius: float, margin: float) -> bool:
        if self.full:
            return False
        if self.round:
            if np.hypot(a, b) + radius > self.half_u - margin:
                return False
        elif abs(a) + radius > self.half_u - margin or abs(b) + radius > self.half_v - margin:
            return False
        return all(np.hypot(a - a2, b - b2) >= radius + r2 + margin for a2, b2, r2 in self.occupied)

    def place(self, rng: np.random.Generator, radius: float, margin: float = 0.03, tries: int = 40,
              centre_first: bool = False) -> tuple[float, float] | None:
        """A free spot for a footprint of ``radius`` (and reserve it), or None when there is none."""
        candidates = [(0.0, 0.0)] if centre_first else []
        for _ in range(tries):
            candidates.append((rng.uniform(-self.half_u, self.half_u), rng.uniform(-self.half_v, self.half_v)))
        for a, b in candidates:
            if self.fits(a, b, radius, margin):
                self.occupied.append((a, b, radius))
                return a, b
        return None


def _lateral(name: str, azimuth_deg: float, distance: float, half_u: float, half_v: float, z0: float = 0.0) -> Face:
    az = np.radians(azimuth_deg)
    n = np.array([np.cos(az), np.sin(az), 0.0])
    u = np.cross(_Z, n)
    return Face(name, n * distance + _Z * z0, n, u, _Z.copy(), half_u, half_v)


def bus_faces(shape: str, params: dict) -> dict[str, Face]:
    """The faces of a bus part centred on the origin (``box``, ``hex_prism``, ``oct_prism`` or ``cylinder``)."""
    faces: dict[str, Face] = {}
    if shape == "box":
        sx, sy, sz = params["sx"], params["sy"], params["sz"]
        for az, dist, half_u in ((0, sx / 2, sy / 2), (90, sy / 2, sx / 2), (180, sx / 2, sy / 2), (270, sy / 2, sx / 2)):
            faces[f"side{az}"] = _lateral(f"side{az}", az, dist, half_u, sz / 2)
        cap_u, cap_v, h, rnd = sx / 2, sy / 2, sz / 2, False
    elif shape == "hex_prism":
        r, height = params["radius"], params["height"]
        apothem = r * np.cos(np.pi / 6)
        for k in range(6):
            az = 30 + 60 * k
            faces[f"side{az}"] = _lateral(f"side{az}", az, apothem, r / 2, height / 2)
        cap_u = cap_v = apothem
        h, rnd = height / 2, True
    elif shape == "oct_prism":
        r, height = params["radius"], params["height"]
        apothem = r * np.cos(np.pi / 8)
        for k in range(8):
            az = 45 * k
            faces[f"side{az}"] = _lateral(f"side{az}", az, apothem, r * np.sin(np.pi / 8), height / 2)
        cap_u = cap_v = apothem
        h, rnd = height / 2, True
    elif shape == "cylinder":
        r, height = params["radius"], params["height"]
        half = r * np.sin(np.pi / 8) * 0.8
        inset = r * np.cos(np.arcsin(half / r))  # the chord of the flat patch touches the wall
        for k in range(8):
            az = 45 * k
            faces[f"side{az}"] = _lateral(f"side{az}", az, inset, half, height / 2)
        cap_u = cap_v = r
        h, rnd = height / 2, True
    else:
        raise ValueError(f"not a bus shape: {shape}")
    faces["top"] = Face("top", _Z * h, _Z.copy(), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), cap_u, cap_v, rnd)
    faces["bottom"] = Face("bottom", -_Z * h, -_Z, np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), cap_u, cap_v, rnd)
    return faces


def rotation_about(axis: str, angle: float) -> np.ndarray:
    """Rotation matrix about a local axis ``'x'``, ``'y'`` or ``'z'``."""
    c, s = np.cos(angle), np.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
