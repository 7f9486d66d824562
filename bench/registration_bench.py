"""How well render boxes line up with their real frame: the 2D offset against registration through depth.

    OMP_WAIT_POLICY=PASSIVE nice -n 10 .venv/bin/python bench/registration_bench.py \
        [--scene assets/default_scene] [--frames 12] [--m 8] [--radii 0.1 0.25 0.5 1.0] \
        [--json results/registration.json]

Perfect detections, so only the registration is measured: the scene is synthetic, so the rig
cameras' views are labelled exactly as the scene's frames were (the design rebuilt in Blender, the
object-index pass of every rig camera: ``synth.frame_labels.label_views``, the scene's label
rules). Each render's true box of a part is mapped into its real frame, and compared (IoU) with
the real frame's true box of the *same part* (same instance), where both views keep the part:

* ``none``: the render box as it is (no correction);
* ``offset``: moved by the render's own 2D offset, the real body box's centre minus the render
  body box's (perfect boxes, one offset per render: the best case of the paper's one weighted
  median per frame, which pools the renders);
* ``depth``: mapped through the render's 3DGS depth (``ensemble.registration.map_box``, the
  rasterizer's expected depth and alpha from the scene's model, ``gaussians.ply``), with the
  extent rule and depth quantile/band given (default: those of ``SatSplatParams()``).

Rig: ``--rig`` (circular-equidistant) with ``--m`` cameras per frame at each radius (a fraction of
the mean camera range), around ``--frames`` evenly spaced frames (``--frame-shift`` moves the
selection by that many frames, e.g. for a disjoint subset on which to choose the depth settings).
Renders and labels are cached under ``--cache``. Prints a table (class x radius x method: median
IoU, fraction >= 0.5, pairs) and writes it as JSON (with every pair's IoU unless ``--no-pairs``).
The depth defaults were chosen on ``--frame-shift 3`` (``results/registration_tuning.json``) and
reported on the unshifted frames (``results/registration.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CLASS_ORDER = ("antenna", "body", "solar_panel", "thruster")


def build_rig(scene, frames, method: str, radius: float, m: int, seed: int):
    from satsplat_addon.pipeline.stages import scene_attention
    from satsplat_addon.rig import build_rig as _build
    from satsplat_addon.rig.rigs import world_radius

    ac = scene_attention(scene)
    real = [scene.cameras[i] for i in frames]
    return _build(real, ac.point, method, world_radius(radius, "distance", scene.cameras, ac.point), m, seed)


def render_views(model, cameras, cache: Path, log) -> list:
    """The 3DGS expected depth and alpha of every camera (cached as float32 .npz)."""
    import torch

    from satsplat_addon.ensemble.registration import RenderView
    from satsplat_addon.render import render

    cache.mkdir(parents=True, exist_ok=True)
    views, t0, done = [], time.perf_counter(), 0
    for cam in cameras:
        path = cache / (Path(cam.name).stem + ".npz")
        if not path.exists():
            with torch.inference_mode():
                out = render(model, cam, return_depth=True)
            tmp = path.with_suffix(".tmp.npz")
            np.savez_compressed(tmp, depth=out.expected_depth.numpy().astype(np.float32),
                                alpha=out.alpha.numpy().astype(np.float32))
            os.replace(tmp, path)
            done += 1
        with np.load(path) as z:
            views.append(RenderView(cam, z["depth"], z["alpha"]))
    if done:
        log(f"  3DGS: {done} renders with depth in {time.perf_counter() - t0:.0f} s")
    return views


def view_labels(scene_meta: dict, cameras, cache: Path, log) -> list[dict]:
    """Exact labels of every camera's view: {instance index: (class, box)} of the kept parts (cached)."""
    if cache.exists():
        data = json.loads(cache.read_text())
        if data["cameras"] == [c.name for c in cameras]:
            return [{int(k): (v[0], tuple(v[1])) for k, v in d.items()} for d in data["labels"]]
    from satsplat_addon.blender.synth.renderer import BlenderSceneRenderer
    from satsplat_addon.synth.design import SpacecraftDesign
    from satsplat_addon.synth.frame_labels import label_views
    from satsplat_addon.synth.labels import LabelRules
    from satsplat_addon.synth.render_settings import RenderSettings
    from satsplat_addon.synth.scene_spec import TargetSpec

    design = SpacecraftDesign.from_json(scene_meta["target"]["design"])
    settings = RenderSettings.from_json(scene_meta["spec"]["render"])
    rules = LabelRules(**scene_meta["label_rules"])
    t0 = time.perf_counter()
    r = BlenderSceneRenderer(TargetSpec(design=design), design, settings)
    try:
        labels = label_views(r, cameras, rules)
    finally:
        r.close()
    log(f"  Blender: {len(cameras)} views labelled in {time.perf_counter() - t0:.0f} s")
    out = [{lab.index: (lab.cls, tuple(lab.box)) for lab in labs if lab.kept} for labs in labels]
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_text(json.dumps({"cameras": [c.name for c in cameras],
                                 "labels": [{str(k): [v[0], list(v[1])] for k, v in d.items()} for d in out]}))
    return out


def real_labels(scene_meta: dict, frames) -> list[dict]:
    """The scene's own labels of the selected frames, per instance (scene.json keeps them)."""
    recs = scene_meta["frames"]
    return [{lab["index"]: (lab["cls"], tuple(lab["box"])) for lab in recs[i]["labels"] if lab["kept"]} for i in frames]


def iou(a, b) -> float:
    from satsplat_addon.boxes import box_iou

    return float(box_iou(np.asarray(a, float), np.asarray(b, float))[0, 0])


def centre(b) -> np.ndarray:
    b = np.asarray(b, float)
    return 0.5 * (b[:2] + b[2:])


def measure(rig, real_cameras, views, render_truth, frame_truth, variants, min_alpha: float) -> dict:
    """{method: {class: [IoU per (render, part) pair]}} for one rig (``real_cameras[i]``: its frame i's
    camera); also counts the boxes depth could not map."""
    from satsplat_addon.ensemble.registration import map_box

    methods = ["none", "offset"] + [f"depth[{v}]" for v in variants]
    res = {k: {c: [] for c in CLASS_ORDER} for k in methods}
    unmapped = {f"depth[{v}]": 0 for v in variants}
    for cam, parent, view, truth in zip(rig.cameras, rig.parents, views, render_truth):
        real = frame_truth[int(parent)]
        bodies_r = [b for c, b in truth.values() if c == "body"]
        bodies_f = [b for c, b in real.values() if c == "body"]
        shift = (centre(bodies_f[0]) - centre(bodies_r[0])) if len(bodies_r) == 1 and len(bodies_f) == 1 else None
        for idx, (cls, box) in truth.items():
            if idx not in real:
                continue
            target = real[idx][1]
            res["none"][cls].append(iou(box, target))
            if shift is not None:
                res["offset"][cls].append(iou(np.asarray(box) + np.r_[shift, shift], target))
            for v in variants:
                extent, q, band = v.split(":")
                mapped = map_box(box, view, real_cameras[int(parent)], min_alpha, extent, float(q), float(band))
                key = f"depth[{v}]"
                if mapped is None:
                    unmapped[key] += 1
                    mapped = np.asarray(box) + (np.r_[shift, shift] if shift is not None else 0.0)
                res[key][cls].append(iou(mapped, target))
    return {"iou": res, "unmapped": unmapped}


def summarise(values: list[float]) -> dict:
    v = np.asarray(values, float)
    if v.size == 0:
        return {"n": 0, "median_iou": None, "frac_ge_0.5": None}
    return {"n": int(v.size), "median_iou": float(np.median(v)), "frac_ge_0.5": float((v >= 0.5).mean())}


def main(argv=None) -> int:
    from satsplat_addon.ensemble import SatSplatParams

    d = SatSplatParams()
    default_variant = f"{d.depth_extent}:{d.depth_quantile:g}:{d.depth_band:g}"
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default=str(ROOT / "assets" / "default_scene"))
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--frame-shift", type=int, default=0)
    ap.add_argument("--m", type=int, default=8)
    ap.add_argument("--radii", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0])
    ap.add_argument("--rig", default="circular-equidistant")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--variants", nargs="+", default=[default_variant],
                    help="depth mapping variants EXTENT:QUANTILE:BAND (default: SatSplatParams()'s)")
    ap.add_argument("--min-alpha", type=float, default=d.depth_min_alpha)
    ap.add_argument("--cache", default=str(ROOT / "out" / "registration_bench"))
    ap.add_argument("--json", default=None, help="write the results here (e.g. results/registration.json)")
    ap.add_argument("--no-pairs", action="store_true", help="leave every pair's IoU out of the JSON (the summary only)")
    args = ap.parse_args(argv)

    from satsplat_addon.gaussians import read_ply
    from satsplat_addon.pipeline.scene import load_scene

    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    scene = load_scene(args.scene)
    meta = scene.metadata
    if not meta.get("frames") or not meta.get("target", {}).get("design"):
        raise SystemExit(f"{args.scene}: not a synthetic design scene (scene.json has no design or frame labels)")
    n = len(scene.cameras)
    frames = sorted({(i + args.frame_shift) % n for i in scene.select(args.frames)})
    model = read_ply(scene.model_path)
    frame_truth = real_labels(meta, frames)
    cache = Path(args.cache) / scene.name
    rows, raw = [], {}
    t0 = time.perf_counter()
    for r in args.radii:
        key = f"{args.rig}_r{r:g}_m{args.m}_s{args.seed}_f{'-'.join(map(str, frames))}"
        log(f"radius {r:g}: {len(frames)} frames x {args.m} renders")
        rig = build_rig(scene, frames, args.rig, r, args.m, args.seed)
        views = render_views(model, rig.cameras, cache / key / "gs", log)
        truth = view_labels(meta, rig.cameras, cache / key / "labels.json", log)
        res = measure(rig, [scene.cameras[i] for i in frames], views, truth, frame_truth, args.variants, args.min_alpha)
        raw[f"{r:g}"] = res
        for method, per_class in res["iou"].items():
            for cls in CLASS_ORDER:
                rows.append({"radius": r, "method": method, "class": cls, **summarise(per_class[cls])})
    lines = ["| class | radius | method | median IoU | IoU >= 0.5 | pairs |", "|---|---:|---|---:|---:|---:|"]
    for cls in CLASS_ORDER:
        for row in rows:
            if row["class"] != cls:
                continue
            med = "-" if row["median_iou"] is None else f"{row['median_iou']:.2f}"
            frac = "-" if row["frac_ge_0.5"] is None else f"{row['frac_ge_0.5']:.2f}"
            lines.append(f"| {cls} | {row['radius']:g} | {row['method']} | {med} | {frac} | {row['n']} |")
    print("\n".join(lines))
    unm = {r: v["unmapped"] for r, v in raw.items()}
    print(f"boxes without depth (fell back to the offset): {unm}")
    if args.json:
        record = {"bench": "bench/registration_bench.py", "argv": sys.argv[1:], "scene": str(args.scene),
                  "frames": frames, "rig": args.rig, "m": args.m, "seed": args.seed, "min_alpha": args.min_alpha,
                  "variants": args.variants, "rows": rows, "unmapped": unm,
                  "seconds": round(time.perf_counter() - t0, 1)}
        # every pair's IoU, one line per (radius, method, class)
        pairs = [json.dumps({"radius": r, "method": m, "class": c, "iou": [round(x, 4) for x in v["iou"][m][c]]})
                 for r, v in raw.items() for m in v["iou"] for c in CLASS_ORDER]
        text = json.dumps(record, indent=1) + "\n"
        if not args.no_pairs:
            text = text[:-3] + ',\n "pairs": [\n  ' + ",\n  ".join(pairs) + "\n ]\n}\n"
        json.loads(text)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
