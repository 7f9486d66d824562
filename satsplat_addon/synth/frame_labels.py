"""One rendered frame -> its labels: silhouettes of every instance, then the labeller.

:func:`label_views` labels any cameras' views of a renderer's target the same way (from the
object-index pass alone), e.g. the novel cameras of a rig around a synthetic scene's frames.
"""

from __future__ import annotations

from ..cameras import Camera
from .labels import LabelRules, PartLabel, extract_labels
from .render_api import FrameRender, Instance, MaskRender
from .silhouette import rasterize_triangles


def label_frame(frame: FrameRender | MaskRender, camera: Camera, instances, triangles: dict,
                rules: LabelRules) -> list[PartLabel]:
    """Labels of every instance in ``frame``."""
    sil = {}
    for inst in instances:
        if inst.index not in triangles:
            continue
        V, T = triangles[inst.index]
        sil[inst.index] = int(rasterize_triangles(camera, V, T).sum())
    return extract_labels(frame.index, instances, sil, rules)


def instances_from_json(items) -> tuple[Instance, ...]:
    return tuple(Instance(int(d["index"]), d["name"], d["class"], tuple(d.get("objects", ()))) for d in items)


def label_views(renderer, cameras, rules: LabelRules, progress=None) -> list[list[PartLabel]]:
    """Labels of every camera's view of ``renderer``'s target (``renderer.render_mask``: the exact
    object-index pass, no beauty render), by the same rules as a scene's frames."""
    from ..io.progress import track

    tris = renderer.triangles()
    cams = list(cameras)
    return [label_frame(renderer.render_mask(cam), cam, renderer.instances, tris, rules)
            for cam in track(cams, total=len(cams), desc="label views", callback=progress)]
