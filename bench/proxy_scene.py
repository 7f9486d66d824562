"""A stand-in satellite scene for the training benchmark, ray-cast in numpy (no Blender).

Used only when the default scene (/work/data/default_scene, made with Blender by the synthetic
scenes issue) is absent: a box bus with a crinkled gold texture, two solar wings with a cell
grid on booms, a dish on a mast and a nozzle, lit by one sun (Lambert + a faint ambient) on
black space, 2x2 supersampled. Hard edges and textures make it closer to a real render than a
scene rendered from Gaussians. Written in the scene layout of docs/conventions.md: images/ (RGB PNG),
sparse/0 (COLMAP text with points3D sampled on the visible surfaces, with their colours),
transforms.json.

    python bench/proxy_scene.py --out /tmp/proxy_scene [--views 84] [--width 320 --height 240]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from satsplat_addon.cameras import Camera, look_at_rotation
from satsplat_addon.io.images import write_image
from satsplat_addon.poses import write_colmap_text, write_transforms_json


@dataclass
class Part:
    kind: str  # "box" or "cyl" (cylinder along local z)
    centre: np.ndarray
    R: np.ndarray  # local -> world
    half: np.ndarray  # box half sizes, or (radius, radius, half height)
    texture: str


def _rot(axis, deg):
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def satellite() -> list[Part]:
    I = np.eye(3)
    parts = [
        Part("box", np.zeros(3), I, np.array([0.55, 0.5, 0.6]), "gold"),
        Part("box", np.array([0.0, 0.0, 0.66]), I, np.array([0.4, 0.4, 0.06]), "white"),
        Part("box", np.array([0.0, 0.85, 0.0]), I, np.array([0.03, 0.35, 0.03]), "grey"),
        Part("box", np.array([0.0, -0.85, 0.0]), I, np.array([0.03, 0.35, 0.03]), "grey"),
        Part("box", np.array([0.0, 1.95, 0.0]), _rot((0, 1, 0), 20), np.array([0.45, 0.75, 0.015]), "cells"),
        Part("box", np.array([0.0, -1.95, 0.0]), _rot((0, 1, 0), 20), np.array([0.45, 0.75, 0.015]), "cells"),
        Part("cyl", np.array([0.3, 0.0, 0.95]), I, np.array([0.025, 0.025, 0.25]), "grey"),
        Part("cyl", np.array([0.3, 0.0, 1.22]), _rot((0, 1, 0), 25), np.array([0.32, 0.32, 0.03]), "dish"),
        Part("cyl", np.array([0.0, 0.0, -0.75]), I, np.array([0.15, 0.15, 0.15]), "nozzle"),
        Part("box", np.array([0.56, 0.2, -0.2]), I, np.array([0.02, 0.15, 0.2]), "black"),
    ]
    return parts


def _hash_noise(p: np.ndarray, scale: float) -> np.ndarray:
    """Smooth-ish value noise in [0, 1] from 3D points (a few octaves of sines)."""
    q = p * scale
    n = (np.sin(q[..., 0] * 1.7 + np.sin(q[..., 1] * 2.3)) * np.sin(q[..., 1] * 1.3 + q[..., 2] * 0.7)
         + 0.5 * np.sin(q[..., 2] * 3.1 + np.sin(q[..., 0] * 2.9)) * np.sin(q[..., 0] * 4.3 - q[..., 1] * 1.9))
    return np.clip(0.5 + 0.33 * n, 0, 1)


def albedo(texture: str, local: np.ndarray, world: np.ndarray) -> np.ndarray:
    shape = local.shape[:-1]
    if texture == "gold":
        n = _hash_noise(world, 9.0)
        base = np.array([0.85, 0.62, 0.2])
        return base * (0.55 + 0.6 * n[..., None])
    if texture == "cells":
        u = local[..., 0] / 0.09  # 10 x 16 cells
        v = local[..., 1] / 0.094
        gu = np.abs(u - np.round(u)) < 0.08
        gv = np.abs(v - np.round(v)) < 0.08
        cell = np.array([0.08, 0.12, 0.42]) * (0.8 + 0.4 * _hash_noise(world, 40.0)[..., None])
        return np.where((gu | gv)[..., None], np.array([0.75, 0.75, 0.78]), cell)
    colours = {"white": [0.8, 0.8, 0.78], "grey": [0.45, 0.45, 0.47], "dish": [0.85, 0.85, 0.82],
               "nozzle": [0.3, 0.28, 0.26], "black": [0.05, 0.05, 0.06]}
    return np.broadcast_to(np.array(colours[texture]), shape + (3,))


def _intersect(part: Part, o: np.ndarray, d: np.ndarray):
    """(t (N,), local hit point (N,3), local normal (N,3)) for rays o + t d (t = inf: miss)."""
    ld = d @ part.R
    lo = np.broadcast_to((o - part.centre) @ part.R, ld.shape)
    inf = np.full(len(d), np.inf)
    if part.kind == "box":
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-part.half - lo) / ld
            t2 = (part.half - lo) / ld
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmin > 1e-6)
        t = np.where(hit, tmin, inf)
        p = lo + np.where(hit, t, 0)[:, None] * ld
        axis = np.argmax(np.abs(p / part.half), axis=1)
        n = np.zeros_like(p)
        n[np.arange(len(p)), axis] = np.sign(p[np.arange(len(p)), axis])
        return t, p, n
    r, _, h = part.half
    a = ld[:, 0] ** 2 + ld[:, 1] ** 2
    b = 2 * (lo[:, 0] * ld[:, 0] + lo[:, 1] * ld[:, 1])
    c = lo[:, 0] ** 2 + lo[:, 1] ** 2 - r * r
    disc = b * b - 4 * a * c
    best = inf.copy()
    normal = np.zeros_like(lo)
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    z = lo[:, 2] + ts * ld[:, 2]
    side = (disc >= 0) & (ts > 1e-6) & (np.abs(z) <= h)
    best = np.where(side, ts, best)
    for sgn in (-1.0, 1.0):
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (sgn * h - lo[:, 2]) / ld[:, 2]
        pc = lo + np.nan_to_num(tc)[:, None] * ld
        cap = (tc > 1e-6) & (pc[:, 0] ** 2 + pc[:, 1] ** 2 <= r * r) & (tc < best)
        best = np.where(cap, tc, best)
        normal[cap] = [0, 0, sgn]
    p = lo + np.where(np.isfinite(best), best, 0)[:, None] * ld
    sidehit = side & (best == ts)
    normal[sidehit] = np.stack([p[sidehit, 0], p[sidehit, 1], np.zeros(sidehit.sum())], 1) / r
    return best, p, normal


SUN = np.array([0.6, -0.45, 0.66]) / np.linalg.norm([0.6, -0.45, 0.66])


def cast(parts, o, d):
    """Colour (N,3), hit mask (N,), world hit points (N,3) of rays."""
    best = np.full(len(d), np.inf)
    col = np.zeros((len(d), 3))
    pts = np.zeros((len(d), 3))
    for part in parts:
        t, p, n = _intersect(part, o, d)
        closer = t < best
        if not closer.any():
            continue
        best = np.where(closer, t, best)
        world = part.centre + p[closer] @ part.R.T
        nw = n[closer] @ part.R.T
        nw = np.where((np.sum(nw * d[closer], 1) > 0)[:, None], -nw, nw)  # two-sided (thin panels)
        lam = np.clip(nw @ SUN, 0, None)
        shade = 0.04 + 0.96 * lam
        spec = 0.0
        if part.texture in ("gold", "dish"):
            h = SUN - d[closer]
            h /= np.linalg.norm(h, axis=1, keepdims=True)
            spec = 0.35 * np.clip(np.sum(nw * h, 1), 0, 1) ** 40
        a = albedo(part.texture, p[closer], world)
        col[closer] = np.clip(a * shade[:, None] + np.asarray(spec)[..., None], 0, 1)
        pts[closer] = world
    return col, np.isfinite(best), pts


def orbit(n: int, width: int, height: int, radius: float = 7.5, fov_deg: float = 50.0) -> list[Camera]:
    f = 0.5 * width / np.tan(np.deg2rad(fov_deg) / 2)
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        el = np.deg2rad(20) * np.sin(2 * a) + np.deg2rad(10)
        r = radius * (1 + 0.12 * np.cos(a))
        C = r * np.array([np.cos(a) * np.cos(el), np.sin(a) * np.cos(el), np.sin(el)])
        R = look_at_rotation(C, [0, 0, 0.1], up_reference=[0, 0, 1])
        cams.append(Camera(f, f, width / 2, height / 2, width, height, R, -R @ C, f"frame_{i:05d}.png"))
    return cams


def make_scene(out: Path, views: int = 84, width: int = 320, height: int = 240, ss: int = 2,
               points_per_view: int = 300, seed: int = 0, first: int | None = None) -> Path:
    """Write the scene; ``first``: only the first that many frames of the ``views``-frame orbit."""
    rng = np.random.default_rng(seed)
    parts = satellite()
    cams = orbit(views, width, height)[:first]
    (out / "images").mkdir(parents=True, exist_ok=True)
    all_pts, all_rgb = [], []
    offs = (np.arange(ss) + 0.5) / ss
    for cam in cams:
        jj, ii = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
        img = np.zeros((height, width, 3))
        for oy in offs:
            for ox in offs:
                px = np.stack([ii.ravel() + ox, jj.ravel() + oy], 1)
                o, d = cam.ray(px)
                col, hit, pts = cast(parts, o, d)
                img += col.reshape(height, width, 3)
                if ox == offs[0] and oy == offs[0]:
                    idx = np.flatnonzero(hit)
                    pick = rng.choice(idx, size=min(points_per_view, len(idx)), replace=False)
                    all_pts.append(pts[pick])
                    all_rgb.append(col[pick])
        img /= ss * ss
        write_image(out / "images" / cam.name, img)
    xyz = np.concatenate(all_pts)
    rgb = (np.clip(np.concatenate(all_rgb), 0, 1) * 255 + 0.5).astype(np.uint8)
    write_colmap_text(out / "sparse" / "0", cams, xyz, rgb)
    write_transforms_json(out / "transforms.json", cams)
    (out / "scene.json").write_text(json.dumps({"generator": "bench/proxy_scene.py", "views": views,
                                                "width": width, "height": height, "seed": seed}, indent=2))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--views", type=int, default=84)
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    print(make_scene(Path(a.out), a.views, a.width, a.height, seed=a.seed))


if __name__ == "__main__":
    main()
