"""A 3D part map: the detections of a whole orbit lifted into the 3DGS model (whole-orbit voting).

``collect_evidence`` gives every Gaussian its class evidence (its blending weight summed over
the pixels inside detected boxes, per class, times the box's score) and its evidence against
(the weight over pixels outside every box); ``class_probabilities`` turns that into per-Gaussian
class probabilities with a "no part" column; ``render_class_image`` renders them from any
camera, and ``boxes_from_class_image`` reads boxes off the result; ``fuse_with_frame`` adds them
to a frame's own detections where those miss a part. ``write_partmap_ply`` stores the labelled
model. ``docs/partmap.md`` describes the method.

The PLY functions need numpy only (the Blender point-cloud view imports them without torch);
the rest, which renders, is imported on first use.
"""

from .ply import read_partmap_ply, write_partmap_ply

_LAZY = {"PartEvidence": "evidence", "collect_evidence": "evidence", "class_probabilities": "labels",
         "render_class_image": "readout", "boxes_from_class_image": "readout", "partmap_detections": "readout",
         "fuse_with_frame": "readout"}

__all__ = [*_LAZY, "write_partmap_ply", "read_partmap_ply"]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
