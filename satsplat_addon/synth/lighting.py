"""Space lighting as plain data: one hard sun, an optional Earth-albedo fill, a black sky.

The sun is a Blender sun lamp (parallel light, ``sun_angle_deg`` angular diameter; 0.53 deg is
the real Sun seen from Earth orbit, a hard light). Its direction is either fixed in the world
(LVLH / target body frame: azimuth about +Z from +X, elevation above the XY plane) or
relative to each camera (``sun_mode="camera"``: azimuth to the right of, elevation above the
camera's backward axis). ``full_light()`` is the paper's worst case: the sun straight behind
the camera, the whole visible side lit. The Earth fill is on by default (strength 0.4, from
nadir) so that sides turned away from the sun are dim rather than black. The background is black (world colour 0; the paper
chroma-keys to black); ``stars`` adds a sparse star field seen only by camera rays.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..cameras import Camera
from ..errors import SatSplatError

SUN_MODES = ("fixed", "camera")


@dataclass(frozen=True)
class Lighting:
    sun_mode: str = "fixed"
    sun_azimuth_deg: float = 35.0
    sun_elevation_deg: float = 25.0
    sun_strength: float = 4.0
    sun_angle_deg: float = 0.53
    earth_albedo: float = 0.4
    earth_direction: tuple = (0.0, 0.0, -1.0)
    stars: bool = False
    star_seed: int = 0
    earth_visible: bool = False     # the Earth disc in the background (camera rays only)
    earth_radius_deg: float = 60.0  # its apparent radius (68 deg from 500 km, 9 deg from GEO)
    earth_brightness: float = 0.6   # its emission strength

    def __post_init__(self) -> None:
        if self.sun_mode not in SUN_MODES:
            raise SatSplatError(f"sun mode must be one of {SUN_MODES}, got {self.sun_mode!r}")
        if not (np.isfinite(self.sun_strength) and self.sun_strength >= 0):
            raise SatSplatError(f"sun strength must be >= 0, got {self.sun_strength}")
        if self.earth_albedo < 0:
            raise SatSplatError(f"Earth-albedo strength must be >= 0, got {self.earth_albedo}")
        if not (0.0 < self.earth_radius_deg < 90.0) or self.earth_brightness < 0:
            raise SatSplatError(f"Earth disc: radius must be in (0, 90) deg and brightness >= 0, got "
                                f"{self.earth_radius_deg}, {self.earth_brightness}")
        d = np.asarray(self.earth_direction, dtype=np.float64)
        if d.shape != (3,) or np.linalg.norm(d) < 1e-9:
            raise SatSplatError(f"Earth direction must be a non-zero 3-vector, got {self.earth_direction}")
        object.__setattr__(self, "earth_direction", tuple(float(v) for v in d / np.linalg.norm(d)))

    def to_json(self) -> dict:
        d = asdict(self) | {"earth_direction": list(self.earth_direction)}
        if not self.earth_visible:  # records (and fingerprints) of Earth-less lighting stay as they were
            for k in ("earth_visible", "earth_radius_deg", "earth_brightness"):
                d.pop(k)
        return d

    @classmethod
    def from_json(cls, d: dict) -> "Lighting":
        try:
            return cls(**{**d, "earth_direction": tuple(d.get("earth_direction", (0, 0, -1)))})
        except TypeError as e:
            raise SatSplatError(f"malformed lighting record: {e}") from None


def full_light(strength: float = 6.0, **kw) -> Lighting:
    """The paper's worst case: the sun straight behind the camera, everything in view lit."""
    return Lighting(sun_mode="camera", sun_azimuth_deg=0.0, sun_elevation_deg=0.0, sun_strength=strength, **kw)


def _dir(az_deg: float, el_deg: float) -> np.ndarray:
    az, el = np.radians(az_deg), np.radians(el_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def sun_direction(lighting: Lighting, camera: Camera) -> np.ndarray:
    """Unit vector from the target towards the sun, in the world frame."""
    if lighting.sun_mode == "fixed":
        return _dir(lighting.sun_azimuth_deg, lighting.sun_elevation_deg)
    # camera frame: backward (-forward) is azimuth 0, +right is azimuth 90, up is elevation 90
    local = _dir(lighting.sun_azimuth_deg, lighting.sun_elevation_deg)
    back, right, up = -camera.forward, camera.right, camera.up
    d = local[0] * back + local[1] * right + local[2] * up
    return d / np.linalg.norm(d)


def random_lighting(rng: np.random.Generator, max_angle_from_camera_deg: float = 80.0) -> Lighting:
    """Varied lighting for detector datasets: a camera-relative sun within ``max_angle`` of the
    camera's back direction (so the parts in view are mostly lit: a detector cannot learn from
    black silhouettes on black), strength 2.5-8, an Earth fill of 0.1-0.6 from roughly nadir,
    stars a third of the time."""
    # uniform on the spherical cap around the backward axis
    cos_max = np.cos(np.radians(max_angle_from_camera_deg))
    z = rng.uniform(cos_max, 1.0)
    phi = rng.uniform(0, 2 * np.pi)
    s = np.sqrt(1 - z * z)
    local = np.array([z, s * np.cos(phi), s * np.sin(phi)])  # (back, right, up)
    az = float(np.degrees(np.arctan2(local[1], local[0])))
    el = float(np.degrees(np.arcsin(np.clip(local[2], -1, 1))))
    albedo = float(rng.uniform(0.1, 0.6))
    earth = rng.normal(size=3)
    earth[2] = -abs(earth[2]) - 0.5  # roughly nadir
    return Lighting(sun_mode="camera", sun_azimuth_deg=az, sun_elevation_deg=el,
                    sun_strength=float(rng.uniform(2.5, 8.0)), earth_albedo=albedo,
                    earth_direction=tuple(earth / np.linalg.norm(earth)), stars=bool(rng.random() < 0.33),
                    star_seed=int(rng.integers(1 << 30)))


def _cap_direction(rng: np.random.Generator, axis: np.ndarray, lo_deg: float, hi_deg: float) -> np.ndarray:
    """A direction uniform on the spherical zone between ``lo_deg`` and ``hi_deg`` from ``axis``."""
    z = rng.uniform(np.cos(np.radians(hi_deg)), np.cos(np.radians(lo_deg)))
    phi = rng.uniform(0, 2 * np.pi)
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    s = np.sqrt(max(0.0, 1 - z * z))
    return z * a + s * (np.cos(phi) * u + np.sin(phi) * v)


#: Lighting regimes of ``varied_lighting`` and their probabilities.
REGIMES = {"front": 0.45, "side": 0.27, "back": 0.16, "eclipse": 0.07, "earthshine": 0.05}


def varied_lighting(rng: np.random.Generator, camera: Camera) -> Lighting:
    """Lighting for the part-library datasets: a hard sun from any direction, by regime --
    ``front`` (within 80 deg of the camera's back axis), ``side`` (80-120 deg: terminator edges
    across the parts), ``back`` (120-170 deg: rims and silhouettes), ``eclipse`` (no sun, a
    strong Earth fill only), ``earthshine`` (a weak sun) -- strength 2-10, an Earth fill of
    0.05-0.8 from a random direction below the horizon of the target, stars a third of the
    time, and the Earth disc behind the target in 20 % of views (its direction within the
    camera's view cone, so it fills part of the background)."""
    keys = list(REGIMES)
    regime = keys[int(rng.choice(len(keys), p=np.array([REGIMES[k] for k in keys])))]
    back = -camera.forward
    lo_hi = {"front": (0, 80), "side": (80, 120), "back": (120, 170)}.get(regime, (0, 180))
    sun = _cap_direction(rng, back, *lo_hi)
    strength = float(rng.uniform(2.0, 10.0))
    albedo = float(rng.uniform(0.05, 0.8))
    if regime == "eclipse":
        strength, albedo = 0.0, float(rng.uniform(0.6, 1.6))
    elif regime == "earthshine":
        strength, albedo = float(rng.uniform(0.3, 1.2)), float(rng.uniform(0.4, 1.2))
    earth_visible = bool(rng.random() < 0.2)
    if earth_visible:
        radius = float(rng.uniform(10.0, 70.0))
        earth = _cap_direction(rng, camera.forward, 0.0, radius + 15.0)
    else:
        radius = 60.0
        earth = rng.normal(size=3)
        earth[2] = -abs(earth[2]) - 0.3
    # the sun in the camera's frame (the convention of sun_mode="camera")
    local = np.array([sun @ back, sun @ camera.right, sun @ camera.up])
    az = float(np.degrees(np.arctan2(local[1], local[0])))
    el = float(np.degrees(np.arcsin(np.clip(local[2], -1, 1))))
    return Lighting(sun_mode="camera", sun_azimuth_deg=az, sun_elevation_deg=el, sun_strength=strength,
                    earth_albedo=albedo, earth_direction=tuple(earth / np.linalg.norm(earth)),
                    stars=bool(rng.random() < 0.33), star_seed=int(rng.integers(1 << 30)),
                    earth_visible=earth_visible, earth_radius_deg=radius,
                    earth_brightness=float(rng.uniform(0.2, 0.8)))
