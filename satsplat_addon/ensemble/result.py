"""What every ensemble method returns: the detections plus, per output box, where it came from.

``origin`` values (one per output box):

- ``"real"``: a real-frame detection passed through (the 'real' method, or a frame the ensemble
  left alone);
- ``"fused"``: a real detection confirmed by a render group (box, score, class fused);
- ``"added"``: a render group with no real detection (a recovered false negative);
- ``"kept_confident"``: a real detection without a group kept by ``keep_real_above``;
- ``"kept_downweighted"``: a real detection without a group kept at ``score * unsupported_scale``;
- ``"kept_unfused"``: a real detection below ``fuse_min_conf``, passed through unchanged;
- ``"confirmed"`` / ``"untouched"``: a real detection of an ``untouched_real_classes`` class, passed
  through unchanged with a group of its class (used up) or without one;
- ``"wbf"``: a weighted-boxes-fusion cluster; ``"tta"``: a box that survived the TTA NMS.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..detections import Detections

@dataclass(frozen=True, eq=False)
class EnsembleResult:
    """Detections of one real frame after an ensemble method, with a per-box trace.

    ``real_index[i]`` is the index of the real detection output box ``i`` came from (-1: none);
    ``group_index[i]`` the index into ``info["groups"]`` of its render group (-1: none).
    ``info`` is JSON-serialisable and method-specific (SatSplatYOLO: groups, offset, removed real
    detections; TTA: the passes; WBF: cluster sizes).
    """

    detections: Detections
    origin: tuple[str, ...]
    real_index: np.ndarray
    group_index: np.ndarray
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.detections)
        ri = np.asarray(self.real_index, dtype=np.int64).reshape(-1)
        gi = np.asarray(self.group_index, dtype=np.int64).reshape(-1)
        if not (len(self.origin) == len(ri) == len(gi) == n):
            raise ValueError("EnsembleResult: origin, real_index and group_index need one entry per detection")
        object.__setattr__(self, "origin", tuple(self.origin))
        object.__setattr__(self, "real_index", ri)
        object.__setattr__(self, "group_index", gi)

    def __len__(self) -> int:
        return len(self.detections)

    def to_json(self) -> dict:
        """A plain-data record for the report (detections, per-box trace, method info)."""
        return {"detections": self.detections.to_json(), "origin": list(self.origin),
                "real_index": self.real_index.tolist(), "group_index": self.group_index.tolist(), "info": self.info}


def passthrough(real: Detections, origin: str = "real", info: dict | None = None) -> EnsembleResult:
    """The real detections unchanged, each traced to itself."""
    n = len(real)
    return EnsembleResult(real, (origin,) * n, np.arange(n), np.full(n, -1), dict(info or {}))


def sorted_by_score(result: EnsembleResult) -> EnsembleResult:
    """The same result with boxes in descending score order (stable for ties)."""
    det = result.detections
    if det.scores is None or len(det) < 2:
        return result
    order = np.argsort(-det.scores, kind="stable")
    return EnsembleResult(det.subset(order), tuple(result.origin[i] for i in order), result.real_index[order],
                          result.group_index[order], result.info)
