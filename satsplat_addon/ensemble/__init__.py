"""Ensembles of a real frame's detections with its renders' (SatSplatYOLO) and the baselines.

Pure numpy, deterministic. Entry points:

- :func:`satsplat_yolo` (one frame), :func:`ensemble_frames` (many frames, any method by name:
  'real', 'satsplat', 'wbf', 'tta'), :func:`make_ensembler`;
- parameters: :class:`SatSplatParams` (defaults = protected configuration,
  :meth:`SatSplatParams.paper` = the literal method), :class:`WBFParams`, :class:`TTAParams`;
- :func:`grid_search` (and :func:`staged_search`, every option) with :func:`split_frames` /
  :func:`split_by_group`;
- :class:`FrameGeometry` / :class:`RenderView`: a frame's cameras and render depth, for
  ``SatSplatParams(registration="depth")``;
- every method returns an :class:`EnsembleResult` (detections + per-box origin + info).
"""

from .methods import METHODS, Ensembler, ensemble_frames, make_ensembler
from .params import SatSplatParams, TTAParams, WBFParams
from .result import EnsembleResult
from .satsplat_yolo import prepare, run_prepared, satsplat_yolo
from .registration import FrameGeometry, RenderView
from .search import (DEFAULT_GRID, DEPTH_AXES, OPTION_AXES, REGISTRATION_AXIS, SearchResult, Split, default_grid,
                     grid_search, split_by_group, split_frames, staged_search)
from .tta import tta
from .wbf import wbf_renders, weighted_boxes_fusion

__all__ = ["DEFAULT_GRID", "DEPTH_AXES", "METHODS", "OPTION_AXES", "REGISTRATION_AXIS", "EnsembleResult", "Ensembler",
           "FrameGeometry", "RenderView", "SatSplatParams", "SearchResult", "Split", "TTAParams", "WBFParams",
           "default_grid", "ensemble_frames", "grid_search", "make_ensembler", "prepare", "run_prepared",
           "satsplat_yolo", "split_by_group", "split_frames", "staged_search", "tta", "wbf_renders",
           "weighted_boxes_fusion"]
