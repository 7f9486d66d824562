"""Polygon meshes of the design shapes, in each part's local frame (pure numpy).

``part_mesh(part)`` returns a ``MeshData``: vertices, convex polygons (counter-clockwise seen
from outside), a material slot and a smooth flag per polygon, and per-corner UVs (cells and
tiles are mapped 0..1 across each panel so the shader's grid lines up with the panel edges).
The Blender layer only copies these arrays into a mesh. Shape conventions: ``design.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .design import BUS_SHAPES, Part

_UV0 = (0.0, 0.0)


def _planar_uvs(pts: np.ndarray) -> tuple:
    """Metric UVs of a flat polygon: metres along its first edge and across it (tiles, MLI)."""
    e1 = pts[1] - pts[0]
    n1 = np.linalg.norm(e1)
    if n1 < 1e-12:
        return tuple([_UV0] * len(pts))
    e1 = e1 / n1
    normal = np.cross(pts[1] - pts[0], pts[-1] - pts[0])
    e2 = np.cross(normal, e1)
    n2 = np.linalg.norm(e2)
    e2 = e2 / n2 if n2 > 1e-12 else np.zeros(3)
    d = pts - pts[0]
    return tuple((float(a), float(b)) for a, b in zip(d @ e1, d @ e2))


@dataclass
class MeshData:
    vertices: list = field(default_factory=list)   # (x, y, z)
    polygons: list = field(default_factory=list)   # tuples of vertex indices
    materials: list = field(default_factory=list)  # slot per polygon
    smooth: list = field(default_factory=list)     # bool per polygon
    uvs: list = field(default_factory=list)        # per polygon: tuple of (u, v) per corner

    # -------------------------------------------------------------- primitives
    def add_vertices(self, pts) -> int:
        start = len(self.vertices)
        self.vertices.extend(tuple(map(float, p)) for p in np.asarray(pts, dtype=np.float64).reshape(-1, 3))
        return start

    def add_polygon(self, pts, material: int, smooth: bool = False, uvs=None) -> None:
        """A polygon with its own vertices (flat faces do not share vertices)."""
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        start = self.add_vertices(pts)
        self.polygons.append(tuple(range(start, start + len(pts))))
        self.materials.append(int(material))
        self.smooth.append(bool(smooth))
        self.uvs.append(tuple(uvs) if uvs is not None else _planar_uvs(pts))

    def add_grid(self, grid: np.ndarray, material: int, smooth: bool = True, wrap: bool = True,
                 uv_grid: np.ndarray | None = None) -> None:
        """Quads over an (rows, cols, 3) vertex grid sharing vertices (smooth surfaces of revolution)."""
        rows, cols = grid.shape[:2]
        start = self.add_vertices(grid.reshape(-1, 3))
        idx = lambda i, j: start + i * cols + (j % cols)  # noqa: E731
        jmax = cols if wrap else cols - 1
        for i in range(rows - 1):
            for j in range(jmax):
                self.polygons.append((idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)))
                self.materials.append(int(material))
                self.smooth.append(bool(smooth))
                if uv_grid is None:
                    self.uvs.append((_UV0,) * 4)
                else:
                    g = lambda a, b: tuple(map(float, uv_grid[a, b % cols]))  # noqa: E731
                    self.uvs.append((g(i, j), g(i, j + 1), g(i + 1, j + 1), g(i + 1, j)))

    def add_box(self, center, size, mats=(0, 0, 0, 0, 0, 0), R=None, uv_faces: tuple = ()) -> None:
        """An oriented box; ``mats`` for faces +X -X +Y -Y +Z -Z; faces in ``uv_faces`` get 0..1 UVs."""
        c = np.asarray(center, dtype=np.float64)
        h = np.asarray(size, dtype=np.float64) / 2
        R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
        ax = [R[:, 0] * h[0], R[:, 1] * h[1], R[:, 2] * h[2]]
        for k, (a, s) in enumerate(((0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1))):
            n = ax[a] * s
            e1, e2 = ax[(a + 1) % 3], ax[(a + 2) % 3]
            if s < 0:
                e1, e2 = e2, e1
            quad = [c + n - e1 - e2, c + n + e1 - e2, c + n + e1 + e2, c + n - e1 + e2]
            uvs = ((0, 0), (1, 0), (1, 1), (0, 1)) if k in uv_faces else None
            self.add_polygon(quad, mats[k], uvs=uvs)

    def add_tube(self, radius: float, z0: float, z1: float, segments: int, material: int,
                 caps: tuple[bool, bool] = (True, True), cap_material: int | None = None, center=(0.0, 0.0)) -> None:
        """A closed cylinder along Z (smooth side, flat caps with their own vertices)."""
        ang = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        ring = np.stack([center[0] + radius * np.cos(ang), center[1] + radius * np.sin(ang), np.zeros(segments)], 1)
        grid = np.stack([ring + [0, 0, z0], ring + [0, 0, z1]])
        self.add_grid(grid, material, smooth=True)
        cm = material if cap_material is None else cap_material
        if caps[1]:
            self.add_polygon(ring + [0, 0, z1], cm)
        if caps[0]:
            self.add_polygon((ring + [0, 0, z0])[::-1], cm)

    def add_revolve(self, profile, segments: int, material: int, smooth: bool = True) -> None:
        """Revolve an (N, 2) profile of (r, z) about Z into a smooth surface."""
        prof = np.asarray(profile, dtype=np.float64)
        ang = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        grid = np.stack([np.stack([r * np.cos(ang), r * np.sin(ang), np.full(segments, z)], 1) for r, z in prof])
        self.add_grid(grid, material, smooth=smooth)

    def extend(self, other: "MeshData") -> None:
        off = len(self.vertices)
        self.vertices.extend(other.vertices)
        self.polygons.extend(tuple(i + off for i in p) for p in other.polygons)
        self.materials.extend(other.materials)
        self.smooth.extend(other.smooth)
        self.uvs.extend(other.uvs)

    def transformed(self, M: np.ndarray) -> "MeshData":
        V = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        V = V @ M[:3, :3].T + M[:3, 3]
        return MeshData([tuple(v) for v in V], list(self.polygons), list(self.materials), list(self.smooth),
                        list(self.uvs))

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """(V,3) vertices and (T,3) fan triangles of the (convex) polygons."""
        tris = [(p[0], p[k], p[k + 1]) for p in self.polygons for k in range(1, len(p) - 1)]
        return np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3), np.asarray(tris, dtype=np.int64).reshape(-1, 3)


# ------------------------------------------------------------------------------------ shapes
def _ring(radius: float, n: int, phase: float = 0.0) -> np.ndarray:
    ang = phase + np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n)], 1)


def _bus(m: MeshData, p: dict, shape: str) -> None:
    fm = list(p.get("face_materials", []))
    if shape == "box":
        fm = (fm + [0] * 6)[:6]
        m.add_box((0, 0, 0), (p["sx"], p["sy"], p["sz"]), mats=fm)
    elif shape in ("hex_prism", "oct_prism"):
        n = 6 if shape == "hex_prism" else 8
        fm = (fm + [0] * (n + 2))[:n + 2]
        r, h = p["radius"], p["height"] / 2
        # side k lies between vertices k and k+1: normals at 30 + 60k deg (hex), 45k deg (oct)
        ring = _ring(r, n, 0.0 if n == 6 else -np.pi / 8)
        for k in range(n):
            a, b = ring[k], ring[(k + 1) % n]
            m.add_polygon([a + [0, 0, -h], b + [0, 0, -h], b + [0, 0, h], a + [0, 0, h]], fm[k])
        m.add_polygon(ring + [0, 0, h], fm[n])
        m.add_polygon((ring + [0, 0, -h])[::-1], fm[n + 1])
    else:
        fm = (fm + [0] * 3)[:3]
        r, h, seg = p["radius"], p["height"] / 2, int(p.get("segments", 32))
        ang = np.linspace(0, 2 * np.pi, seg, endpoint=False)
        ring = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros(seg)], 1)
        m.add_grid(np.stack([ring + [0, 0, -h], ring + [0, 0, h]]), fm[0], smooth=True)
        m.add_polygon(ring + [0, 0, h], fm[1])
        m.add_polygon((ring + [0, 0, -h])[::-1], fm[2])
    rm = int(p.get("ring_material", 0))
    for z_c, radius, height in p.get("rings", []):
        m.add_tube(radius, z_c - height / 2, z_c + height / 2, 32, rm)


def _panel(m: MeshData, z0: float, length: float, width: float, t: float, frame_w: float = 0.03) -> None:
    """One panel: cells (slot 0) on +Y with 0..1 UVs, back (1) on -Y, edges and a rim frame (2)."""
    w, zc = width / 2, z0 + length / 2
    # cells face +Y: corners ordered so the polygon is CCW seen from +Y
    front = [(-w, t / 2, z0), (-w, t / 2, z0 + length), (w, t / 2, z0 + length), (w, t / 2, z0)]
    m.add_polygon(front, 0, uvs=((0, 0), (0, 1), (1, 1), (1, 0)))
    m.add_polygon([(-w, -t / 2, z0), (w, -t / 2, z0), (w, -t / 2, z0 + length), (-w, -t / 2, z0 + length)], 1)
    for quad in (
        [(-w, -t / 2, z0), (-w, -t / 2, z0 + length), (-w, t / 2, z0 + length), (-w, t / 2, z0)],
        [(w, -t / 2, z0), (w, t / 2, z0), (w, t / 2, z0 + length), (w, -t / 2, z0 + length)],
        [(-w, -t / 2, z0), (-w, t / 2, z0), (w, t / 2, z0), (w, -t / 2, z0)],
        [(-w, -t / 2, z0 + length), (w, -t / 2, z0 + length), (w, t / 2, z0 + length), (-w, t / 2, z0 + length)],
    ):
        m.add_polygon(quad, 2)
    # rim frame: four bars standing slightly proud of both faces
    ft = t * 1.4
    m.add_box((-w + frame_w / 2, 0, zc), (frame_w, ft, length), mats=(2,) * 6)
    m.add_box((w - frame_w / 2, 0, zc), (frame_w, ft, length), mats=(2,) * 6)
    m.add_box((0, 0, z0 + frame_w / 2), (width, ft, frame_w), mats=(2,) * 6)
    m.add_box((0, 0, z0 + length - frame_w / 2), (width, ft, frame_w), mats=(2,) * 6)


def _panel_wing(m: MeshData, p: dict) -> None:
    n, L, W, t, gap, z = int(p["n_panels"]), p["panel_length"], p["panel_width"], p["thickness"], p["gap"], p["start"]
    for k in range(n):
        _panel(m, z, L, W, t)
        if k < n - 1 and gap > 0:  # hinges across the gap
            for x in (-W / 3, W / 3):
                m.add_box((x, 0, z + L + gap / 2), (0.06, t, gap + 0.02), mats=(2,) * 6)
        z += L + gap
    if p["start"] > 0:  # yoke: a cross bar where the boom meets the first panel
        m.add_box((0, 0, p["start"] - 0.02), (W * 0.6, 0.05, 0.05), mats=(2,) * 6)


def _disc_array(m: MeshData, p: dict) -> None:
    r, t, gores, hub, start = p["radius"], p["thickness"], int(p["gores"]), p["hub_radius"], p["start"]
    zc = start + r
    gap = 0.03
    for k in range(gores):
        a0, a1 = 2 * np.pi * k / gores, 2 * np.pi * (k + 1) / gores
        da = gap / max(r, 1e-6)
        corners = []
        for rad, a in ((hub, a0 + da * r / hub / 4), (r, a0 + da), (r, a1 - da), (hub, a1 - da * r / hub / 4)):
            corners.append((rad * np.cos(a), rad * np.sin(a)))
        front = [(x, t / 2, zc + z) for x, z in corners][::-1]  # CCW seen from +Y
        back = [(x, -t / 2, zc + z) for x, z in corners]
        m.add_polygon(front, 0, uvs=((0, 0), (0, 1), (1, 1), (1, 0)))
        m.add_polygon(back, 1)
        for i in range(4):  # edges
            (x0, z0), (x1, z1) = corners[i], corners[(i + 1) % 4]
            m.add_polygon([(x0, -t / 2, zc + z0), (x1, -t / 2, zc + z1), (x1, t / 2, zc + z1), (x0, t / 2, zc + z0)], 2)
    # hub: a short cylinder along Y, and a rim spar along the boom direction
    hub_mesh = MeshData()
    hub_mesh.add_tube(hub, -t, t, 16, 2)
    rot = np.eye(4)
    rot[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # local Z -> Y
    rot[:3, 3] = (0, 0, zc)
    m.extend(hub_mesh.transformed(rot))
    m.add_box((0, 0, zc - r / 2), (0.05, 0.05, r), mats=(2,) * 6)


def _offset_dish(m: MeshData, p: dict) -> None:
    """An offset-fed reflector: the paraboloid over a disc whose centre is off its axis."""
    r, d = p["radius"], p["depth"]
    t = float(p.get("thickness", 0.02))
    base = float(p.get("base", 0.0))
    off = float(p["offset"]) * r
    f = r * r / (4 * d)
    rho = np.linspace(0.0, r, 9)[1:]
    phi = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    x = off + rho[:, None] * np.cos(phi)[None, :]
    y = rho[:, None] * np.sin(phi)[None, :]
    z = base + (x * x + y * y) / (4 * f)
    for dz, rows in ((t / 2, slice(None)), (-t / 2, slice(None, None, -1))):
        grid = np.stack([x, y, z + dz], -1)[rows]
        m.add_grid(grid, 0)
    z0 = base + off * off / (4 * f)
    centre = np.stack([off + rho[0] * np.cos(phi), rho[0] * np.sin(phi)], 1)
    m.add_polygon([(a, b, z0 + t / 2) for a, b in centre[::-1]], 0)
    m.add_polygon([(a, b, z0 - t / 2) for a, b in centre], 0)
    rim = np.stack([np.stack([x[-1], y[-1], z[-1] + dz], 1) for dz in (-t / 2, t / 2)])
    m.add_grid(rim, 0)
    m.add_tube(min(0.08, r * 0.2), z0 - 0.04, z0 + 0.01, 16, 1, center=(off, 0.0))
    if p.get("feed", False):  # the feed at the focus, on one arm from the low rim point
        fr = max(0.03, 0.08 * r)
        m.add_tube(fr, base + f - 2 * fr, base + f, 16, 1)
        x_low = off - r
        _strut(m, (x_low, 0.0, base + x_low * x_low / (4 * f)), (0.0, 0.0, base + f - fr), max(0.01, 0.015 * r), 1)


def _dish(m: MeshData, p: dict) -> None:
    if float(p.get("offset", 0.0)) > 0:
        _offset_dish(m, p)
        return
    r, d = p["radius"], p["depth"]
    t = float(p.get("thickness", 0.02))
    base = float(p.get("base", 0.0))
    f = r * r / (4 * d)
    rho = np.linspace(0.0, r, 9)[1:]
    z = base + rho ** 2 / (4 * f)
    inner = np.stack([rho, z + t / 2], 1)
    outer = np.stack([rho, z - t / 2], 1)[::-1]
    seg = 40
    m.add_revolve(inner, seg, 0)  # reflector surface (inside)
    m.add_revolve(outer, seg, 0)  # back of the reflector
    ring_in, ring_out = _ring(rho[0], seg), _ring(rho[0], seg)
    m.add_polygon(ring_in[::-1] + [0, 0, z[0] + t / 2], 0)  # close the centre
    m.add_polygon(ring_out + [0, 0, z[0] - t / 2], 0)
    # rim band
    rim = np.stack([np.stack([_ring(r, seg)[:, 0], _ring(r, seg)[:, 1], np.full(seg, z[-1] + dz)], 1)
                    for dz in (-t / 2, t / 2)])
    m.add_grid(rim, 0)
    # back hub (mount) and, optionally, a feed at the focus on struts
    m.add_tube(min(0.08, r * 0.2), base - 0.04, base + 0.01, 16, 1)
    if p.get("feed", False):
        fz = base + f
        fr = max(0.03, 0.08 * r)
        m.add_tube(fr, fz - 2 * fr, fz, 16, 1)
        n_struts = int(p.get("struts", 3))
        for k in range(n_struts):
            a = 2 * np.pi * k / n_struts
            p0 = np.array([0.9 * r * np.cos(a), 0.9 * r * np.sin(a), base + (0.9 * r) ** 2 / (4 * f)])
            p1 = np.array([fr * np.cos(a), fr * np.sin(a), fz - fr])
            _strut(m, p0, p1, max(0.008, 0.012 * r), 1)


def _strut(m: MeshData, p0, p1, radius: float, material: int, segments: int = 8) -> None:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = np.linalg.norm(axis)
    z = axis / length
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    M = np.eye(4)
    M[:3, :3] = np.stack([x, y, z], 1)
    M[:3, 3] = p0
    tube = MeshData()
    tube.add_tube(radius, 0.0, length, segments, material)
    m.extend(tube.transformed(M))


def _conical_horn(m: MeshData, p: dict) -> None:
    rt, ra, L = p["throat"] / 2, p["aperture_x"] / 2, p["length"]
    wall = 0.012
    m.add_revolve(np.array([[rt, 0.0], [ra, L]]), 32, 0)             # outside
    m.add_revolve(np.array([[ra, L], [ra - wall, L]]), 32, 0)        # lip
    m.add_revolve(np.array([[ra - wall, L], [max(rt - wall, 0.005), 0.0]]), 32, 1)  # inside
    m.add_polygon(_ring(rt, 32)[::-1], 0)
    m.add_tube(rt + 0.02, -0.05, 0.0, 16, 0)                          # waveguide flange


def _helix(m: MeshData, p: dict) -> None:
    R, pitch, turns, a, g = p["radius"], p["pitch"], float(p["turns"]), p["wire_radius"], p["ground_radius"]
    m.add_tube(g, -0.02, 0.0, 32, 1)  # ground plane
    n = max(16, int(24 * turns))
    s = np.linspace(0.0, 2 * np.pi * turns, n)
    path = np.stack([R * np.cos(s), R * np.sin(s), 0.02 + pitch * s / (2 * np.pi)], 1)
    tangent = np.stack([-R * np.sin(s), R * np.cos(s), np.full_like(s, pitch / (2 * np.pi))], 1)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    radial = np.stack([np.cos(s), np.sin(s), np.zeros_like(s)], 1)
    binormal = np.cross(tangent, radial)
    ang = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    grid = path[:, None, :] + a * (np.cos(ang)[None, :, None] * radial[:, None, :]
                                   + np.sin(ang)[None, :, None] * binormal[:, None, :])
    m.add_grid(grid, 0)
    m.add_tube(a * 1.5, 0.0, 0.03, 8, 0, center=(R, 0.0))  # feed post


def _hall_thruster(m: MeshData, p: dict) -> None:
    r, L, ch = p["radius"], p["length"], p["channel"]
    r_in, r_out = r * (0.85 - ch), r * 0.85
    m.add_tube(r, 0.0, L, 32, 0, caps=(True, False))
    # top face: outer rim, the recessed annular channel (dark), the central pole
    m.add_revolve(np.array([[r, L], [r_out, L]]), 32, 0)
    m.add_revolve(np.array([[r_out, L], [r_out, L - 0.3 * r * ch], [r_in, L - 0.3 * r * ch], [r_in, L]]), 32, 1)
    m.add_revolve(np.array([[r_in, L], [0.35 * r_in, L + 0.05 * r]]), 32, 0)
    m.add_polygon(_ring(0.35 * r_in, 32) + [0, 0, L + 0.05 * r], 0)


def _ion_thruster(m: MeshData, p: dict) -> None:
    r, L, dome = p["radius"], p["length"], p["dome"]
    m.add_tube(r, 0.0, L, 32, 0, caps=(True, False))
    rho = np.linspace(r, 0.0, 6)
    z = L + dome * (1 - (rho / r) ** 2)
    m.add_revolve(np.stack([rho[:-1], z[:-1]], 1), 32, 1)
    m.add_polygon(_ring(rho[-2], 32) + [0, 0, z[-2]], 1)


def _star_tracker(m: MeshData, p: dict) -> None:
    a, bl = p["size"], p["baffle_length"]
    m.add_box((0, 0, a / 2), (a, a, a), mats=(0,) * 6)
    m.add_revolve(np.array([[0.3 * a, a], [0.6 * a, a + bl]]), 24, 1)
    m.add_revolve(np.array([[0.55 * a, a + bl], [0.25 * a, a]]), 24, 1)


def _horn(m: MeshData, p: dict) -> None:
    if p.get("conical", False):
        _conical_horn(m, p)
        return
    th, ax, ay, L = p["throat"] / 2, p["aperture_x"] / 2, p["aperture_y"] / 2, p["length"]
    wall = 0.012
    b = [(-th, -th, 0), (th, -th, 0), (th, th, 0), (-th, th, 0)]
    a = [(-ax, -ay, L), (ax, -ay, L), (ax, ay, L), (-ax, ay, L)]
    bi = [(x * (1 - wall / th), y * (1 - wall / th), z) for x, y, z in b]
    ai = [(x - np.sign(x) * wall, y - np.sign(y) * wall, z) for x, y, z in a]
    for i in range(4):
        j = (i + 1) % 4
        m.add_polygon([b[i], b[j], a[j], a[i]], 0)  # outside
        m.add_polygon([bi[j], bi[i], ai[i], ai[j]], 1)  # inside
        m.add_polygon([a[i], a[j], ai[j], ai[i]], 0)  # aperture lip
    m.add_polygon(b[::-1], 0)  # throat plate
    m.add_polygon(bi, 1)
    m.add_box((0, 0, -0.04), (2 * th + 0.04, 2 * th + 0.04, 0.08), mats=(0,) * 6)  # waveguide flange


def _patch_array(m: MeshData, p: dict) -> None:
    sx, sy, t, rows, cols = p["sx"], p["sy"], p["thickness"], int(p["rows"]), int(p["cols"])
    m.add_box((0, 0, t / 2), (sx, sy, t), mats=(0,) * 6)
    px, py = sx / cols, sy / rows
    for i in range(rows):
        for j in range(cols):
            c = (-sx / 2 + (j + 0.5) * px, -sy / 2 + (i + 0.5) * py, t + 0.006)
            m.add_box(c, (0.7 * px, 0.7 * py, 0.012), mats=(1,) * 6)


def _nozzle(m: MeshData, p: dict) -> None:
    re, rt, L, rc, lc = p["exit_radius"], p["throat_radius"], p["length"], p["chamber_radius"], p["chamber_length"]
    wall = max(0.006, 0.04 * re)
    s = np.linspace(0.0, 1.0, 10)
    r = rt + (re - rt) * (1 - (1 - s) ** 2.2)  # bell: flares fast, then turns parallel
    z = lc + 0.25 * rc + L * s
    # outer bell, lip, inner bell (slot 0); chamber and throat neck (slot 1)
    m.add_revolve(np.stack([r + wall, z], 1), 40, 0)
    m.add_revolve(np.stack([[re + wall, z[-1]], [re, z[-1]]]), 40, 0)
    m.add_revolve(np.stack([r, z], 1)[::-1], 40, 0)
    m.add_revolve(np.array([[rc, lc], [rt + wall, lc + 0.25 * rc]]), 40, 1)
    m.add_tube(rc, 0.0, lc, 32, 1, caps=(True, False))
    disk = _ring(rt, 40) + [0, 0, lc + 0.25 * rc + 0.001]
    m.add_polygon(disk, 0)  # closes the throat (seen dark from the exit)


def _rod(m: MeshData, p: dict) -> None:
    m.add_tube(p["radius"], 0.0, p["length"], 12, 0)


_BUILDERS = {"panel_wing": _panel_wing, "disc_array": _disc_array, "dish": _dish, "horn": _horn,
             "patch_array": _patch_array, "nozzle": _nozzle, "helix": _helix, "hall_thruster": _hall_thruster,
             "ion_thruster": _ion_thruster, "star_tracker": _star_tracker, "rod": _rod}


def part_mesh(part: Part) -> MeshData:
    """The part's mesh in its local frame."""
    m = MeshData()
    s, p = part.shape, part.params
    if s in BUS_SHAPES:
        _bus(m, p, s)
    else:
        _BUILDERS.get(s, _rod)(m, p)
    n_mat = len(part.materials)
    m.materials = [min(k, n_mat - 1) for k in m.materials]
    return m
