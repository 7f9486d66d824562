"""The ground-truth writers of synthetic scenes and datasets: the project's label I/O.

YOLO txt and ``data.yaml`` are :mod:`satsplat_addon.labels.yolo`, COCO json is
:mod:`satsplat_addon.labels.coco` (``CocoImage`` is its ``ImageRecord``, whose ``areas`` carry
the instance masks' pixel counts), per-class counts are :mod:`satsplat_addon.labels.classes`.
Re-exported here under the names the synth modules use.
"""

from ..labels.classes import class_counts
from ..labels.coco import ImageRecord as CocoImage
from ..labels.coco import coco_gt_dict, write_coco_gt
from ..labels.yolo import format_yolo, write_data_yaml, write_yolo

__all__ = ["CocoImage", "class_counts", "coco_gt_dict", "format_yolo", "write_coco_gt", "write_data_yaml",
           "write_yolo"]
