"""The run report: markdown plus pictures.

```
report/
  report.md                 metrics per (rig, method), per class, what the ensemble changed
  real_<stem>.png           the real frame: ground truth | real detections | ensembled detections
  renders_<stem>.png        contact sheet of that frame's renders with their detections
  map_vs_radius.png         mAP@0.5 of each ensemble method against the rig radius, per rig method
```
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ..detect import draw_detections, read_rgb8
from ..io.atomic import atomic_path, write_text
from ..io.images import write_image
from .run import NO_RIG, SceneRun


def _label(img: np.ndarray, text: str) -> np.ndarray:
    import cv2

    bar = np.zeros((18, img.shape[1], 3), np.uint8)
    cv2.putText(bar, text, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return np.vstack([bar, img])


def _hstack(images: list[np.ndarray], gap: int = 4) -> np.ndarray:
    h = max(i.shape[0] for i in images)
    padded = [np.pad(i, ((0, h - i.shape[0]), (0, gap), (0, 0))) for i in images]
    return np.hstack(padded)[:, :-gap]


def contact_sheet(images: list[np.ndarray], columns: int = 8, scale: float = 0.5) -> np.ndarray:
    import cv2

    tiles = [cv2.resize(i, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for i in images]
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.zeros((rows * (h + 2), columns * (w + 2), 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * (h + 2):r * (h + 2) + t.shape[0], c * (w + 2):c * (w + 2) + t.shape[1]] = t
    return sheet


def pick_frames(run: SceneRun, key: tuple[str, str], k: int) -> list[int]:
    """Frame positions to show: the ones the ensemble changed most (by count of added/removed boxes)."""
    res = run.results.get(key)
    if res is None:
        return list(np.linspace(0, len(run.frames) - 1, min(k, len(run.frames))).astype(int))
    change = [sum(o != "fused" for o in r.origin) + len(r.info.get("removed_real", [])) for r in res]
    return sorted(np.argsort(change, kind="stable")[::-1][:k].tolist())


def plot_map_vs_radius(run: SceneRun, path: Path) -> Path | None:
    """The plot, or None without rig rows or without matplotlib (Blender's Python has none)."""
    try:
        import matplotlib
    except ImportError:
        return None

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    rows = [(run.rigs[k].method, run.rigs[k].radius, m, v.map50) for (k, m), v in run.metrics.items() if k != NO_RIG]
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(6.5, 4), dpi=110)
    for (rig_method, method) in sorted({(r[0], r[2]) for r in rows}):
        pts = sorted((r[1], r[3]) for r in rows if r[0] == rig_method and r[2] == method)
        ax.plot(*zip(*pts), marker="o", ls="-" if method == "satsplat" else ":", label=f"{method}, {rig_method}")
    for (k, m), v in run.metrics.items():
        if k == NO_RIG:
            ax.axhline(v.map50, color="k" if m == "real" else "0.5", ls="--", lw=1, label=f"{m} (no rig)")
    ax.set_xlabel("rig radius (fraction of the camera distance)")
    ax.set_ylabel("mAP@0.5")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


def _fmt(v) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3f}"


def metrics_table(run: SceneRun) -> str:
    lines = ["| rig | method | P | R | mAP@0.5 | mAP@0.5:0.95 |", "|---|---|---|---|---|---|"]
    for (k, m), v in run.metrics.items():
        lines.append(f"| {k} | {m} | {_fmt(v.precision)} | {_fmt(v.recall)} | {_fmt(v.map50)} | {_fmt(v.map50_95)} |")
    return "\n".join(lines)


def class_table(run: SceneRun) -> str:
    keys = list(run.metrics)
    names = [c.name for c in run.metrics[keys[0]].classes if c.n_gt > 0]
    lines = ["| rig | method | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for k in keys:
        aps = {c.name: c.ap50 for c in run.metrics[k].classes}
        lines.append(f"| {k[0]} | {k[1]} | " + " | ".join(_fmt(aps[n]) for n in names) + " |")
    return "\n".join(lines)


def render_files(run: SceneRun, rig_key: str, pos: int) -> list[Path]:
    """The render PNGs of frame ``pos`` of the run under rig ``rig_key``, in rig order."""
    from ..rig.rigs import rig_camera_name

    name = run.names[pos]
    folder = run.out / "rigs" / rig_key / "renders"
    return [folder / f"{Path(rig_camera_name(name, j)).stem}.png" for j in range(len(run.renders[rig_key][pos]))]


def shown(dets, min_score: float):
    """The detections worth drawing: evaluation runs keep scores down to 0.001, pictures need fewer."""
    return dets if dets.scores is None else dets.subset(dets.scores >= min_score)


#: Frames drawn in a report by default (``--report-frames``, the panel's *Report frames*).
REPORT_FRAMES = 4


def write_report(run: SceneRun, out: str | Path, n_frames: int = REPORT_FRAMES, min_score: float = 0.25) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scene = run.scene
    md = [f"# SatSplat run: {scene.name}", "",
          f"- scene: `{scene.root}` ({len(scene.cameras)} frames, {len(run.frames)} used)",
          f"- model: `{scene.model_path}`",
          "- rigs: " + (", ".join(f"`{k}`" for k in run.rigs) or "none"),
          *([f"- time: {run.timings['total']:.0f} s"] if "total" in run.timings else []), ""]
    if run.metrics:
        md += ["## Metrics (all frames used)", "", metrics_table(run), "", "### AP@0.5 per class", "",
               class_table(run), ""]
        if plot_map_vs_radius(run, out / "map_vs_radius.png"):
            md += ["![mAP against radius](map_vs_radius.png)", ""]
    key = next((k for k in run.results if k[1] == "satsplat"), None)
    if key is not None:
        origins = Counter(o for r in run.results[key] for o in r.origin)
        removed = sum(len(r.info.get("removed_real", [])) for r in run.results[key])
        md += [f"## What SatSplatYOLO changed ({key[0]})", "",
               ", ".join(f"{n} {o}" for o, n in sorted(origins.items())) + f", {removed} real detections removed", ""]
    md += ["## Frames", ""]
    for pos in pick_frames(run, key or (NO_RIG, "real"), n_frames):
        name = run.names[pos]
        stem = Path(name).stem
        img = read_rgb8(scene.image_path(scene.cameras[run.frames[pos]]))
        panels = []
        if scene.ground_truth is not None:
            panels.append(_label(draw_detections(img, scene.ground_truth[name]), "ground truth"))
        panels.append(_label(draw_detections(img, shown(run.real[pos], min_score)),
                             f"real frame (score >= {min_score:g})"))
        if key is not None:
            panels.append(_label(draw_detections(img, shown(run.results[key][pos].detections, min_score)),
                                 f"SatSplatYOLO (score >= {min_score:g})"))
        write_image(out / f"real_{stem}.png", _hstack(panels))
        md += [f"### {name}", "", f"![{name}](real_{stem}.png)", ""]
        if key is not None:
            files = render_files(run, key[0], pos)
            tiles = [draw_detections(read_rgb8(f), shown(d, min_score), show_scores=False)
                     for f, d in zip(files, run.renders[key[0]][pos])]
            write_image(out / f"renders_{stem}.png", contact_sheet(tiles))
            md += [f"Its {len(tiles)} renders ({key[0]}) with their detections:", "",
                   f"![renders of {name}](renders_{stem}.png)", ""]
    path = out / "report.md"
    write_text(path, "\n".join(md) + "\n")
    return path
