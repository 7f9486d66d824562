"""A 3D part map: the detections of a whole orbit lifted into the 3DGS model (whole-orbit voting).

``collect_evidence`` gives every Gaussian its class evidence (its blending weight summed over
the pixels inside detected boxes, per class, times the box's score) and its evidence against
(the weight over pixels outside every box); ``class_probabilities`` turns that into per-Gaussian
class probabilities with a "no part" column; ``render_class_image`` renders them from any
camera, and ``boxes_from_class_image`` reads boxes off the result; ``fuse_with_frame`` adds them
to a frame's own detections where those miss a part. ``write_partmap_ply`` stores the labelled
model. ``docs/partmap.md`` describes the method.
"""

from .evidence import PartEvidence, collect_evidence
from .labels import class_probabilities
from .readout import boxes_from_class_image, fuse_with_frame, partmap_detections, render_class_image
from .ply import read_partmap_ply, write_partmap_ply

__all__ = ["PartEvidence", "collect_evidence", "class_probabilities", "render_class_image",
           "boxes_from_class_image", "partmap_detections", "fuse_with_frame", "write_partmap_ply", "read_partmap_ply"]
