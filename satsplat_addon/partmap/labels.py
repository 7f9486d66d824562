"""Per-Gaussian class probabilities from lifted evidence.

``p_c = e_c / (sum_k e_k + outside_weight * e_out + prior)`` and
``p_none = (outside_weight * e_out + prior) / (...)``. A miss is weak evidence and a detection
strong: for a detector of recall ``r`` and per-pixel false-positive rate ``f``, one frame with
the part in a box adds ``log(r / f)`` to its log-odds and one without adds
``log((1 - r) / (1 - f))``; at ``r = 0.3, f = 0.01`` that is +3.4 against -0.35, hence the
default ``outside_weight`` of 0.1 (a part boxed in one frame of ten that see it is still a
part). ``prior`` (in weighted pixels) keeps a Gaussian seen only faintly at "no part".
Columns: the project's classes in order, then "none".
"""

from __future__ import annotations

import numpy as np

from ..errors import SatSplatError
from .evidence import PartEvidence


def class_probabilities(ev: PartEvidence, outside_weight: float = 0.1, prior: float = 0.5) -> np.ndarray:
    if not (outside_weight >= 0 and prior > 0):
        raise SatSplatError(f"outside weight must be >= 0 and prior > 0, got {outside_weight}, {prior}")
    none = outside_weight * ev.outside + prior
    total = ev.classes.sum(axis=1) + none
    return np.concatenate([ev.classes, none[:, None]], axis=1) / total[:, None]
