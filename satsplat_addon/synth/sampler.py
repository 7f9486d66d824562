"""Sample a spacecraft design from a family and a seed (same family + seed -> same design).

The random stream is ``np.random.default_rng([seed, crc32(family)])`` so two families never
share designs for the same seed. Parts are laid out on the bus faces (``layout.Face``) without
overlapping footprints; booms and masts are unlabelled (``cls=None``).
"""

from __future__ import annotations

import zlib

import numpy as np

from ..errors import SatSplatError
from .design import Part, SpacecraftDesign
from .families import FamilySettings, get_family
from .layout import Face, bus_faces, rotation_about
from .materials import MaterialSpec, make_material


def design_rng(family: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), zlib.crc32(family.encode("utf-8"))])


def _choice(rng: np.random.Generator, weights: dict) -> str:
    keys = [k for k, w in weights.items() if w > 0]
    if not keys:
        raise SatSplatError("a family setting has no option with a positive weight")
    w = np.array([weights[k] for k in keys], dtype=np.float64)
    return keys[int(rng.choice(len(keys), p=w / w.sum()))]


def _u(rng, lo_hi) -> float:
    return float(rng.uniform(*lo_hi))


def _i(rng, lo_hi) -> int:
    return int(rng.integers(lo_hi[0], lo_hi[1] + 1))


class _Builder:
    """Collects parts with unique names."""

    def __init__(self):
        self.parts: list[Part] = []
        self._count: dict[str, int] = {}

    def add(self, stem: str, cls, shape: str, params: dict, location, rotation, materials) -> Part:
        k = self._count.get(stem, 0)
        self._count[stem] = k + 1
        part = Part(f"{stem}_{k}", cls, shape, params, tuple(np.asarray(location, float)),
                    tuple(map(tuple, np.asarray(rotation, float))), tuple(materials))
        self.parts.append(part)
        return part


# ------------------------------------------------------------------------------------ bus
def _bus(b: _Builder, fam: FamilySettings, rng) -> tuple[Part, dict[str, Face], float]:
    shape = _choice(rng, fam.bus_shapes)
    width = _u(rng, fam.bus_width)
    height = width * _u(rng, fam.bus_aspect)
    finish = make_material(_choice(rng, fam.bus_finish), rng)
    cap = make_material(str(rng.choice(["white_paint", "black_paint", finish.kind])), rng)
    radiator = make_material("radiator", rng)
    materials = [finish, cap, radiator]
    if shape == "box":
        params = {"sx": width * _u(rng, (0.8, 1.25)), "sy": width, "sz": height}
        lateral = ["side0", "side180"]  # the +-Y faces carry the wings
        face_slots = {"side0": 0, "side180": 0, "side90": 0, "side270": 0, "top": 1, "bottom": 1}
        order = ["side0", "side180", "side90", "side270", "top", "bottom"]
    elif shape == "hex_prism":
        params = {"radius": width / 2, "height": height}
        order = [f"side{30 + 60 * k}" for k in range(6)] + ["top", "bottom"]
        lateral = ["side30", "side150", "side210", "side330"]
        face_slots = {name: (1 if name in ("top", "bottom") else 0) for name in order}
    elif shape == "oct_prism":
        params = {"radius": width / 2, "height": height}
        order = [f"side{45 * k}" for k in range(8)] + ["top", "bottom"]
        lateral = [n for n in order[:8] if n not in ("side90", "side270")]
        face_slots = {name: (1 if name in ("top", "bottom") else 0) for name in order}
    else:
        params = {"radius": width / 2, "height": height, "segments": 32}
        order, lateral, face_slots = ["side", "top", "bottom"], [], {"side": 0, "top": 1, "bottom": 1}
    for name in rng.permutation(lateral)[: _i(rng, fam.radiator_faces)]:
        face_slots[str(name)] = 2
    params["face_materials"] = [face_slots[name] for name in order]
    rings = []
    radius = width / 2 if shape != "box" else min(params["sx"], params["sy"]) / 2
    if rng.random() < fam.adapter_ring:
        rh = _u(rng, (0.08, 0.2))
        rings.append([-height / 2 - rh / 2, radius * _u(rng, (0.45, 0.7)), rh])
    if rng.random() < fam.stacked_module:
        mh = height * _u(rng, (0.2, 0.4))
        rings.append([height / 2 + mh / 2, radius * _u(rng, (0.6, 0.85)), mh])
    if rings:
        params["rings"] = rings
        params["ring_material"] = 1
    bus = b.add("bus", "body", shape, params, (0, 0, 0), np.eye(3), materials)
    faces = bus_faces(shape, params)
    # parts for the top go on a stacked module's top; the adapter ring leaves the bottom free
    # (a main engine sits inside it, as on real buses)
    for z_c, r_ring, h_ring in rings:
        if z_c > 0:
            top = faces["top"]
            faces["top"] = Face("top", np.array([0.0, 0.0, z_c + h_ring / 2]), top.normal, top.u, top.v,
                                r_ring, r_ring, True)
    return bus, faces, radius


# ------------------------------------------------------------------------------------ solar
def _cells(fam: FamilySettings, rng, length: float, width: float) -> MaterialSpec:
    cell = _u(rng, (0.12, 0.22))
    color = fam.cell_colors[int(rng.integers(len(fam.cell_colors)))]
    gap = fam.cell_gap_colors[int(rng.integers(len(fam.cell_gap_colors)))]
    return make_material("solar_cells", rng, color=tuple(color),
                         pattern={"rows": max(2, round(length / cell)), "cols": max(2, round(width / cell)),
                                  "gap": _u(rng, (0.04, 0.1)), "gap_color": tuple(gap)})


def _wing(b: _Builder, fam, rng, face: Face, n_panels: int, length: float, width: float, boom: float, alpha: float):
    R = face.frame @ rotation_about("z", alpha)
    mats = (_cells(fam, rng, length, width), make_material(str(rng.choice(fam.panel_backs)), rng),
            make_material("aluminium", rng))
    b.add("boom", None, "rod", {"radius": _u(rng, (0.025, 0.045)), "length": boom + 0.05},
          face.origin, face.frame, (make_material("aluminium", rng),))
    b.add("wing", "solar_panel", "panel_wing",
          {"n_panels": n_panels, "panel_length": length, "panel_width": width, "thickness": 0.035,
           "gap": _u(rng, (0.03, 0.08)), "start": boom}, face.origin, R, mats)
    face.occupied.append((0.0, 0.0, 0.15))


def _disc(b: _Builder, fam, rng, face: Face, radius: float, boom: float, alpha: float):
    R = face.frame @ rotation_about("z", alpha)
    mats = (_cells(fam, rng, radius, radius), make_material(str(rng.choice(fam.panel_backs)), rng),
            make_material("aluminium", rng))
    b.add("boom", None, "rod", {"radius": _u(rng, (0.03, 0.05)), "length": boom + 0.05},
          face.origin, face.frame, (make_material("aluminium", rng),))
    b.add("disc_array", "solar_panel", "disc_array",
          {"radius": radius, "thickness": 0.03, "gores": _i(rng, (8, 12)), "hub_radius": radius * 0.12,
           "start": boom}, face.origin, R, mats)
    face.occupied.append((0.0, 0.0, 0.15))


def _body_panels(b: _Builder, fam, rng, faces: dict[str, Face], exclude: set[str]) -> int:
    flat = [n for n, f in faces.items() if n.startswith("side") and not f.full and n not in exclude
            and f.half_u > 0.3]
    if not flat:
        return 0
    count = 0
    for name in rng.permutation(flat)[: _i(rng, (1, min(3, len(flat))))]:
        f = faces[str(name)]
        width, length = 2 * f.half_u * _u(rng, (0.8, 0.92)), 2 * f.half_v * _u(rng, (0.75, 0.92))
        t = 0.02
        # panel local: X across (u), Y out of the face (n), Z down the face (-v)
        R = np.stack([f.u, f.normal, -f.v], axis=1)
        loc = f.point(0.0, length / 2, lift=t / 2 + 0.006)
        mats = (_cells(fam, rng, length, width), make_material("panel_back", rng), make_material("aluminium", rng))
        b.add("body_panel", "solar_panel", "panel_wing",
              {"n_panels": 1, "panel_length": length, "panel_width": width, "thickness": t, "gap": 0.0, "start": 0.0},
              loc, R, mats)
        f.full = True
        count += 1
    return count


def _solar(b: _Builder, fam, rng, bus: Part, faces: dict[str, Face]) -> None:
    layout = _choice(rng, fam.solar_layouts)
    fallback = "disc_pair" if fam.solar_layouts.get("disc_pair", 0) > 0 else "two_wings"
    if layout == "body_mounted" and bus.shape == "cylinder":
        layout = fallback
    alpha = _u(rng, (0.0, np.pi))
    if layout == "body_mounted":
        if _body_panels(b, fam, rng, faces, exclude=set()) > 0:
            return
        layout = fallback  # no side face wide enough (a slim bus): the family's deployed arrays instead
    if layout in ("two_wings", "one_wing"):
        n = _i(rng, fam.wing_panels)
        length, width, boom = _u(rng, fam.panel_length), _u(rng, fam.panel_width), _u(rng, fam.boom_length)
        sides = ("side90", "side270") if layout == "two_wings" else (str(rng.choice(["side90", "side270"])),)
        for side in sides:  # -alpha on the -Y side: both wings' cells face the same way (sun tracking)
            _wing(b, fam, rng, faces[side], n, length, width, boom, alpha if side == "side90" else -alpha)
    elif layout == "disc_pair":
        radius, boom = _u(rng, fam.disc_radius), _u(rng, fam.boom_length)
        for side in ("side90", "side270"):
            _disc(b, fam, rng, faces[side], radius, boom, alpha if side == "side90" else -alpha)


# ------------------------------------------------------------------------------------ antennas
def _free_faces(faces: dict[str, Face], exclude: tuple[str, ...] = ()) -> list[Face]:
    return [f for n, f in faces.items() if not f.full and n not in exclude]


def _dish_params(fam, rng, r: float) -> dict:
    """A parabolic reflector of radius ``r``: depth, feed struts, and offset-fed with the family's probability."""
    params = {"radius": r, "depth": r * _u(rng, fam.dish_depth), "thickness": 0.02, "feed": True,
              "struts": int(rng.integers(3, 5)), "base": 0.0}
    if fam.dish_offset > 0 and rng.random() < fam.dish_offset:
        params["offset"] = _u(rng, (0.6, 1.1))
    return params


def _antenna(b: _Builder, fam, rng, kind: str, faces: dict[str, Face], bus_width: float) -> bool:
    candidates = _free_faces(faces, exclude=("side90", "side270"))
    rng.shuffle(candidates)
    for face in candidates:
        tilt = rotation_about("x", _u(rng, (-0.35, 0.35))) @ rotation_about("y", _u(rng, (-0.35, 0.35)))
        if kind == "boom_dish":
            if face.name in ("top", "bottom"):
                continue
            spot = face.place(rng, 0.1)
            if spot is None:
                continue
            p = face.point(*spot)
            boom = _u(rng, fam.boom_dish_length)
            b.add("dish_boom", None, "rod", {"radius": _u(rng, (0.03, 0.05)), "length": boom + 0.02}, p, face.frame,
                  (make_material("aluminium", rng),))
            params = _dish_params(fam, rng, _u(rng, fam.dish_radius))
            aim = face.frame @ rotation_about("x", _u(rng, (-1.3, 1.3))) @ rotation_about("y", _u(rng, (-0.4, 0.4)))
            b.add("dish", "antenna", "dish", params, p + (boom + 0.02) * face.normal, aim,
                  (make_material("dish_reflector", rng), make_material(str(rng.choice(["mli_gold", "black_paint",
                                                                                         "white_paint"])), rng)))
            return True
        if kind == "helix":
            R = _u(rng, (0.04, 0.12))
            ground = R * _u(rng, (1.6, 2.6))
            spot = face.place(rng, ground + 0.01)
            if spot is None:
                continue
            b.add("helix", "antenna", "helix",
                  {"radius": R, "pitch": R * _u(rng, (1.2, 2.0)), "turns": _i(rng, fam.helix_turns),
                   "wire_radius": _u(rng, (0.006, 0.014)), "ground_radius": ground},
                  face.point(*spot), face.frame @ tilt,
                  (make_material(str(rng.choice(["aluminium", "mli_gold", "white_paint"])), rng),
                   make_material(str(rng.choice(["aluminium", "white_paint", "black_paint"])), rng)))
            return True
        if kind == "phased_array":
            side = _u(rng, fam.array_size)
            sx, sy = side * _u(rng, (0.7, 1.3)), side * _u(rng, (0.7, 1.3))
            lim = 1.2 if face.round else 1.7
            sx, sy = min(sx, lim * face.half_u), min(sy, lim * (face.half_u if face.round else face.half_v))
            spot = face.place(rng, 0.5 * np.hypot(sx, sy))
            if spot is None:
                continue
            b.add("phased_array", "antenna", "patch_array",
                  {"sx": sx, "sy": sy, "thickness": _u(rng, (0.03, 0.08)), "rows": _i(rng, fam.array_elements),
                   "cols": _i(rng, fam.array_elements)},
                  face.point(*spot), face.frame,
                  (make_material(str(rng.choice(["white_paint", "black_paint", "panel_back"])), rng),
                   make_material(str(rng.choice(["mli_gold", "aluminium", "black_plastic"])), rng)))
            return True
        if kind == "dish":
            r = min(_u(rng, fam.dish_radius), 0.9 * bus_width)
            mast = _u(rng, fam.mast_length)
            foot = 0.12 if mast > 0.05 else r
            spot = face.place(rng, foot)
            if spot is None:
                continue
            p = face.point(*spot)
            if mast > 0.05:
                b.add("mast", None, "rod", {"radius": _u(rng, (0.03, 0.05)), "length": mast + 0.02}, p, face.frame,
                      (make_material("aluminium", rng),))
                p = p + mast * face.normal
            b.add("dish", "antenna", "dish", _dish_params(fam, rng, r),
                  p, face.frame @ tilt, (make_material("dish_reflector", rng),
                                         make_material(str(rng.choice(["mli_gold", "black_paint"])), rng)))
            return True
        if kind == "horn":
            ax, ay = _u(rng, (0.18, 0.4)), _u(rng, (0.15, 0.35))
            spot = face.place(rng, max(ax, ay) / 2 + 0.02)
            if spot is None:
                continue
            params = {"throat": _u(rng, (0.06, 0.1)), "aperture_x": ax, "aperture_y": ay, "length": _u(rng, (0.2, 0.5))}
            if fam.horn_conical > 0 and rng.random() < fam.horn_conical:
                params["conical"] = True
            b.add("horn", "antenna", "horn", params,
                  face.point(*spot), face.frame @ tilt,
                  (make_material(str(rng.choice(["aluminium", "white_paint", "mli_gold"])), rng),
                   make_material("black_paint", rng)))
            return True
        if kind == "rod":
            spot = face.place(rng, 0.06)
            if spot is None:
                continue
            lean = rotation_about("x", _u(rng, (-0.8, 0.8)))
            b.add("whip", "antenna", "rod", {"radius": _u(rng, (0.025, 0.045)), "length": _u(rng, fam.whip_length)},
                  face.point(*spot), face.frame @ lean,
                  (make_material(str(rng.choice(["aluminium", "white_paint", "black_paint"])), rng),))
            return True
        # patch array
        sx, sy = _u(rng, (0.35, 0.9)), _u(rng, (0.3, 0.8))
        if face.round:
            sx, sy = min(sx, 1.2 * face.half_u), min(sy, 1.2 * face.half_u)
        else:
            sx, sy = min(sx, 1.7 * face.half_u), min(sy, 1.7 * face.half_v)
        spot = face.place(rng, 0.5 * np.hypot(sx, sy))
        if spot is None:
            continue
        b.add("patch_array", "antenna", "patch_array",
              {"sx": sx, "sy": sy, "thickness": 0.04, "rows": _i(rng, (2, 4)), "cols": _i(rng, (2, 4))},
              face.point(*spot), face.frame,
              (make_material(str(rng.choice(["white_paint", "black_paint"])), rng), make_material("mli_gold", rng)))
        return True
    return False


# ------------------------------------------------------------------------------------ thrusters
def _nozzle(b: _Builder, rng, face: Face, a: float, bb: float, exit_r: float, stem: str = "nozzle",
            R: np.ndarray | None = None, length_factor: tuple = (1.4, 2.4)):
    length = exit_r * _u(rng, length_factor)
    b.add(stem, "thruster", "nozzle",
          {"exit_radius": exit_r, "throat_radius": exit_r * _u(rng, (0.25, 0.4)), "length": length,
           "chamber_radius": exit_r * _u(rng, (0.4, 0.6)), "chamber_length": exit_r * _u(rng, (0.4, 0.8))},
          face.point(a, bb), face.frame if R is None else R,
          (make_material("nozzle_metal", rng), make_material(str(rng.choice(["mli_gold", "aluminium"])), rng)))


def _electric(b: _Builder, fam, rng, face: Face, faces: dict[str, Face]) -> None:
    """Hall or gridded ion thrusters on the engine face (or, when it is full, on side faces)."""
    for _ in range(_i(rng, fam.electric_count)):
        kind = _choice(rng, fam.electric_kinds)
        r = _u(rng, fam.electric_radius)
        lateral = [f for n, f in faces.items() if n.startswith("side") and n not in ("side90", "side270")]
        for f in [face] + [lateral[k] for k in rng.permutation(len(lateral))]:
            spot = f.place(rng, r + 0.02)
            if spot is None:
                continue
            tilt = rotation_about("x", _u(rng, (-0.3, 0.3)))
            body = make_material(str(rng.choice(["aluminium", "black_paint", "mli_silver"])), rng)
            if kind == "hall":
                b.add("hall_thruster", "thruster", "hall_thruster",
                      {"radius": r, "length": r * _u(rng, (0.5, 1.0)), "channel": _u(rng, (0.15, 0.3))},
                      f.point(*spot), f.frame @ tilt, (body, make_material("black_plastic", rng)))
            else:
                b.add("ion_thruster", "thruster", "ion_thruster",
                      {"radius": r, "length": r * _u(rng, (0.6, 1.4)), "dome": r * _u(rng, (0.05, 0.2))},
                      f.point(*spot), f.frame @ tilt, (body, make_material("ion_grid", rng)))
            break


def _thrusters(b: _Builder, fam, rng, faces: dict[str, Face]) -> None:
    layout = _choice(rng, fam.thruster_layouts)
    face = faces[_choice(rng, fam.engine_faces) if fam.engine_faces else fam.engine_face]
    if layout in ("single", "single_rcs"):
        r = min(_u(rng, fam.main_exit_radius), 0.45 * face.half_u)
        spot = face.place(rng, r + 0.02, centre_first=True)
        if spot is not None:
            _nozzle(b, rng, face, *spot, r)
    if layout in ("apogee", "apogee_rcs"):  # a long-extension apogee motor at the centre of the face
        r = min(_u(rng, fam.apogee_exit_radius), 0.45 * face.half_u)
        spot = face.place(rng, r + 0.02, centre_first=True)
        if spot is not None:
            _nozzle(b, rng, face, *spot, r, stem="apogee_motor", length_factor=(2.4, 4.0))
    if layout in ("electric", "electric_rcs"):
        _electric(b, fam, rng, face, faces)
    if layout in ("cluster", "cluster_rcs"):
        n = _i(rng, (2, 4))
        r = min(_u(rng, fam.cluster_exit_radius), 0.3 * face.half_u)
        ring = r * _u(rng, (1.3, 1.7)) if n > 1 else 0.0
        phase = _u(rng, (0, np.pi))
        for k in range(n):
            ang = phase + 2 * np.pi * k / n
            a, bb = ring * np.cos(ang), ring * np.sin(ang)
            if face.fits(a, bb, r, 0.01):
                face.occupied.append((a, bb, r))
                _nozzle(b, rng, face, a, bb, r)
    if layout in ("single_rcs", "rcs_quads", "apogee_rcs", "cluster_rcs", "electric_rcs"):
        r = _u(rng, fam.rcs_exit_radius)
        lateral = [f for n, f in faces.items() if n.startswith("side") and not f.full and n not in ("side90", "side270")]
        rng.shuffle(lateral)
        for f in lateral[: _i(rng, fam.rcs_faces)]:
            b_pos = (f.half_v - 0.2) * (1 if rng.random() < 0.5 else -1)
            if f.fits(0.0, b_pos, 2.5 * r, 0.0):
                f.occupied.append((0.0, b_pos, 2.5 * r))
                for k, ang in enumerate((0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi)):
                    # quad: four small nozzles canted 40 deg outwards from the face normal
                    lean = rotation_about("z", ang) @ rotation_about("x", np.radians(40))
                    _nozzle(b, rng, f, 0.0, b_pos, r, stem="rcs", R=f.frame @ lean)


# ------------------------------------------------------------------------------------ design
def sample_design(family: str | FamilySettings, seed: int) -> SpacecraftDesign:
    """One spacecraft of ``family`` (a name from ``FAMILIES`` or settings) for ``seed``."""
    fam = get_family(family) if isinstance(family, str) else family
    rng = design_rng(fam.name, seed)
    b = _Builder()
    bus, faces, bus_radius = _bus(b, fam, rng)
    _solar(b, fam, rng, bus, faces)
    _thrusters(b, fam, rng, faces)
    want = _i(rng, fam.antennas)
    placed = 0
    for _ in range(want * 3):
        if placed == want:
            break
        placed += _antenna(b, fam, rng, _choice(rng, fam.antenna_kinds), faces, 2 * bus_radius)
    if placed == 0:  # every design has at least one antenna: put a whip on the top cap
        placed += _antenna(b, fam, rng, "rod", faces, 2 * bus_radius)
    if fam.star_trackers[1] > 0:
        _star_trackers(b, fam, rng, faces)
    return SpacecraftDesign(fam.name, int(seed), tuple(b.parts))


def _star_trackers(b: _Builder, fam, rng, faces: dict[str, Face]) -> None:
    """Unlabelled star-tracker heads (a cube and a sun baffle) canted off free bus faces."""
    for _ in range(_i(rng, fam.star_trackers)):
        size = _u(rng, (0.08, 0.16))
        for face in [faces[k] for k in rng.permutation(sorted(faces))]:
            if face.name in ("side90", "side270"):
                continue
            spot = face.place(rng, 0.6 * size + 0.02, tries=10)
            if spot is None:
                continue
            cant = rotation_about("x", _u(rng, (0.3, 0.7))) @ rotation_about("z", _u(rng, (0, 2 * np.pi)))
            b.add("star_tracker", None, "star_tracker", {"size": size, "baffle_length": size * _u(rng, (0.8, 1.6))},
                  face.point(*spot), face.frame @ cant,
                  (make_material(str(rng.choice(["black_paint", "aluminium"])), rng), make_material("black_paint", rng)))
            break
