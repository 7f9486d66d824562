"""The ensemble methods behind one interface, a registry by name, and a per-frame driver.

Every method is a callable ``method(real, renders, image=None, geometry=None) -> EnsembleResult``
for one real frame (``real``: its detections; ``renders``: one Detections per render; ``image``:
the real frame's HxWx3 uint8 RGB pixels, needed by TTA only; ``geometry``: the real camera and the
renders' cameras and depth, :class:`.registration.FrameGeometry`, needed by SatSplatYOLO with
``registration="depth"`` only):

- ``"real"``     the real frame alone (identity);
- ``"satsplat"`` SatSplatYOLO (:mod:`.satsplat_yolo`, :class:`SatSplatParams`);
- ``"wbf"``      weighted-boxes fusion over the renders (:mod:`.wbf`, :class:`WBFParams`);
- ``"tta"``      image-space TTA with a detector callable (:mod:`.tta`, :class:`TTAParams`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol, Sequence

import numpy as np

from ..detections import Detections
from ..errors import SatSplatError
from ..io.progress import ProgressCallback, track
from .params import SatSplatParams, TTAParams, WBFParams
from .registration import FrameGeometry
from .result import EnsembleResult, passthrough
from .satsplat_yolo import satsplat_yolo
from .tta import Detector, tta
from .wbf import wbf_renders


class Ensembler(Protocol):
    """One real frame's detections (+ its renders' and, for TTA, its image) -> the ensemble's."""

    def __call__(self, real: Detections, renders: Sequence[Detections], image: np.ndarray | None = None,
                 geometry: FrameGeometry | None = None) -> EnsembleResult: ...


@dataclass(frozen=True)
class RealOnly:
    """The baseline 'real frame alone': returns the real detections unchanged."""

    def __call__(self, real, renders=(), image=None, geometry=None) -> EnsembleResult:
        return passthrough(real, info={"method": "real"})


@dataclass(frozen=True)
class SatSplatYOLO:
    """SatSplatYOLO with fixed parameters."""

    params: SatSplatParams = field(default_factory=SatSplatParams)

    def __call__(self, real, renders, image=None, geometry=None) -> EnsembleResult:
        return satsplat_yolo(real, renders, self.params, geometry=geometry)


@dataclass(frozen=True)
class WBF:
    """Weighted-boxes fusion over the renders (and the real frame if ``real_weight > 0``)."""

    params: WBFParams = field(default_factory=WBFParams)

    def __call__(self, real, renders, image=None, geometry=None) -> EnsembleResult:
        return wbf_renders(real, renders, self.params)


@dataclass(frozen=True)
class TTA:
    """Image-space TTA over ``detect``; needs the real frame's image."""

    detect: Detector
    params: TTAParams = field(default_factory=TTAParams)

    def __call__(self, real, renders=(), image=None, geometry=None) -> EnsembleResult:
        if image is None:
            raise SatSplatError("the TTA baseline needs the real frame's image")
        return tta(image, self.detect, self.params, real)


METHODS: dict[str, Callable] = {"real": RealOnly, "satsplat": SatSplatYOLO, "wbf": WBF, "tta": TTA}
PARAMS_TYPE = {"real": type(None), "satsplat": SatSplatParams, "wbf": WBFParams, "tta": TTAParams}


def make_ensembler(method: str, params=None, detect: Detector | None = None) -> Ensembler:
    """The named method with ``params`` (None: its defaults); 'tta' also needs ``detect``."""
    if method not in METHODS:
        raise SatSplatError(f"unknown ensemble method {method!r}; choose one of {', '.join(METHODS)}")
    if params is not None and not isinstance(params, PARAMS_TYPE[method]):
        raise SatSplatError(f"method {method!r} takes {PARAMS_TYPE[method].__name__}, got {type(params).__name__}")
    if method == "tta":
        if detect is None:
            raise SatSplatError("the TTA baseline needs a detector callable (detect=...)")
        return TTA(detect, params or TTAParams())
    if method == "real":
        return RealOnly()
    return METHODS[method]() if params is None else METHODS[method](params)


def ensemble_frames(real_per_frame: Sequence[Detections],
                    renders_per_frame: Sequence[Sequence[Detections]] | None = None, params=None,
                    method: str = "satsplat", images: Sequence[np.ndarray] | None = None,
                    detect: Detector | None = None, progress: ProgressCallback | None = None,
                    geometry: Sequence[FrameGeometry | None] | None = None) -> list[EnsembleResult]:
    """Run one method on every frame; ``renders_per_frame[i]`` are frame i's render detections,
    ``images[i]`` its image (TTA only), ``geometry[i]`` its cameras and render depth
    (``registration="depth"`` only). Returns one :class:`EnsembleResult` per frame."""
    n = len(real_per_frame)
    renders = [()] * n if renders_per_frame is None else list(renders_per_frame)
    if len(renders) != n:
        raise SatSplatError(f"{n} real frames but render detections for {len(renders)}")
    if method in ("satsplat", "wbf") and renders_per_frame is None:
        raise SatSplatError(f"method {method!r} needs the render detections of every frame")
    if images is not None and len(images) != n:
        raise SatSplatError(f"{n} real frames but {len(images)} images")
    if geometry is not None and len(geometry) != n:
        raise SatSplatError(f"{n} real frames but the geometry of {len(geometry)}")
    if method == "tta" and images is None:
        raise SatSplatError("the TTA baseline needs the real frames' images")
    ens = make_ensembler(method, params, detect)
    imgs = [None] * n if images is None else list(images)
    geo = [None] * n if geometry is None else list(geometry)
    return [ens(real_per_frame[i], renders[i], imgs[i], geo[i])
            for i in track(range(n), total=n, desc=f"ensemble ({method})", callback=progress)]
